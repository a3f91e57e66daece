"""franky-sim serving a vistiff task's scene: a plant vistiff did not build, for the
transfer test of learned policies (``bench/franky_transfer.py``).

franky-sim (PyPI ``franky-sim``) serves the libfranka protocol from its own MuJoCo model
of the FR3, with its own meshes, inertias, joint friction and gripper server. This module
adds a vistiff task's table and objects to that scene, copied from the task's own MJCF
(``Task.spec.to_xml()``): same sizes, masses, frictions and layout. Each episode's
placement is the vistiff task's randomisation for the seed.

Run it as a process, one robot per process, as :class:`SceneProcess` does::

    python -m vistiff.backends.franky_scene lift --port 9870 --latency 0.02 \\
        --noise 0.001 --angle-noise 0.01 --hosts 127.0.0.2 127.0.0.3

It prints ``READY <host>`` and serves at 1 kHz of wall clock. Lines on stdin drive it:

``reset SEED``
    Put the arm at the task's start joints and the objects where the vistiff task places
    them for ``SEED``, all at rest. It answers ``RESET SEED`` and restarts the force
    records.
``truth``
    One JSON line: ``success`` (the vistiff task's own test on the served objects'
    exact state), ``objects`` (positions, m), ``object_force_peak`` and
    ``object_force_mean`` (N, robot on the tracked objects), ``unintended_force_peak``
    (N, robot on anything else: table, frame).

It acts as a tracker too. Every ``--period`` s it publishes the tracked objects' poses as
UDP datagrams to ``127.0.0.1:PORT``, in the format of :mod:`vistiff.signals.poses`, each
``--latency`` s late, with Gaussian noise ``--noise`` (m) and ``--angle-noise`` (rad).
"""

from __future__ import annotations

import argparse
import json
import queue
import socket
import sys
import threading
import xml.etree.ElementTree as ET
from collections import deque

import mujoco
import numpy as np

#: franky-sim names the first robot's bodies with this prefix.
ROBOT_PREFIX = "robot0_"


def scene_elements(task) -> tuple[list[ET.Element], list[ET.Element]]:
    """The table and the objects of ``task`` as MJCF elements, and its equality
    constraints on them: what :func:`build_scene` adds to franky-sim's scene.

    Returns
    -------
    bodies : list of Element
        The ``table`` geom and every top-level body of ``task`` that is not the robot.
    equalities : list of Element
        The task's equality constraints that do not involve the robot (e.g. door's latch).
    """
    root = ET.fromstring(task.spec.to_xml())
    world = root.find("worldbody")
    assert world is not None, "every MJCF that MjSpec writes has a worldbody"
    robot_root = task.model.body(int(task.robot.base_id)).name
    bodies = [e for e in world if e.tag == "geom" and e.get("name") == "table"]
    bodies += [e for e in world if e.tag == "body" and e.get("name") != robot_root]
    robot_joints = {task.model.joint(j).name for j in range(task.model.njnt)
                    if task.robot.owns_body(int(task.model.jnt_bodyid[j]))}
    eq = root.find("equality")
    equalities = [] if eq is None else [
        e for e in eq if e.get("joint1") not in robot_joints
        and e.get("joint2") not in robot_joints]
    return bodies, equalities


def build_scene(sim, task) -> None:
    """Add ``task``'s table and objects to a franky-sim ``MujocoSimulator`` before start;
    franky-sim's ground plane goes (the table top is at z = 0, the robot base too)."""
    world = sim.worldbody
    for ground in [g for g in world if g.get("name") == "ground"]:
        world.remove(ground)
    bodies, equalities = scene_elements(task)
    for e in bodies:
        world.append(e)
    if equalities:
        eq = sim.scene.find("equality")
        for e in equalities:
            eq.append(e)


class _Served:
    """The served scene's bookkeeping, run inside franky-sim's step (one thread)."""

    def __init__(self, sim, task, args: argparse.Namespace) -> None:
        self.sim, self.task, self.args = sim, task, args
        m = sim.model
        self.robot_bodies = {b for b in range(m.nbody)
                             if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)
                             .startswith(ROBOT_PREFIX)}
        self.tracked = {n: m.body(b).id for n, b in task.tracked.items()}
        self.object_bodies = _subtree_bodies(m, set(self.tracked.values()))
        self._maps = _state_maps(task, m)
        from vistiff.tasks.base import Task

        self._has_logic = type(task).on_logic_tick is not Task.on_logic_tick
        self.commands: queue.Queue[str] = queue.Queue()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.rng = np.random.default_rng(args.tracker_seed)
        self.pending: deque[tuple[float, bytes]] = deque()
        self.steps = 0
        self.next_capture = 0.0
        self.forces_reset()

    def forces_reset(self) -> None:
        self.peak = self.sum = self.unintended = 0.0
        self.samples = 0

    # --------------------------------------------------------------- per step
    def __call__(self, _sim) -> None:
        while not self.commands.empty():
            self._handle(self.commands.get())
        self.steps += 1
        if self.steps % self.task.logic_every == 0:
            self._forces()
            if self._has_logic:
                self._logic()
        t = float(self.sim.data.time)
        if t >= self.next_capture:
            self.next_capture = t + self.args.period
            self.pending.append((t + self.args.latency, self._capture(t)))
        while self.pending and self.pending[0][0] <= t:
            self.sock.sendto(self.pending.popleft()[1], ("127.0.0.1", self.args.port))

    def _logic(self) -> None:
        """The task's own logic (door: its latch) on the served scene: the scene's joints
        and switches into the task, its rule, and back."""
        td, d = self.task.data, self.sim.data
        joints, eqs = self._maps
        for src, dst, n in joints:
            td.qpos[src:src + n] = d.qpos[dst:dst + n]
        for src, dst in eqs:
            td.eq_active[src] = d.eq_active[dst]
        self.task.on_logic_tick()
        for src, dst, n in joints:
            d.qpos[dst:dst + n] = td.qpos[src:src + n]
        for src, dst in eqs:
            d.eq_active[dst] = td.eq_active[src]

    def _capture(self, t: float) -> bytes:
        from vistiff.backends.objects import _perturbed
        from vistiff.signals.poses import message

        d = self.sim.data
        poses = {}
        for name, b in self.tracked.items():
            p = d.xpos[b] + self.rng.normal(0.0, self.args.noise, 3)
            poses[name] = (p, _perturbed(d.xquat[b], self.rng, self.args.angle_noise))
        return message(t, poses)

    def _forces(self) -> None:
        m, d = self.sim.model, self.sim.data
        on_object = elsewhere = 0.0
        f6 = np.empty(6)
        for i in range(d.ncon):
            c = d.contact[i]
            b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            r1, r2 = b1 in self.robot_bodies, b2 in self.robot_bodies
            if r1 == r2:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            other = b2 if r1 else b1
            if other in self.object_bodies:
                on_object += float(np.linalg.norm(f6[:3]))
            else:
                elsewhere += float(np.linalg.norm(f6[:3]))
        self.peak = max(self.peak, on_object)
        self.unintended = max(self.unintended, elsewhere)
        self.sum += on_object
        self.samples += 1

    # --------------------------------------------------------------- commands
    def _handle(self, line: str) -> None:
        words = line.split()
        if len(words) == 2 and words[0] == "reset":
            self._place(int(words[1]))
            print("RESET", words[1], flush=True)
        elif words == ["truth"]:
            print(json.dumps(self._truth()), flush=True)
        else:
            print("ERROR unknown command", repr(line), flush=True)

    def _place(self, seed: int) -> None:
        """The arm at its start joints, the objects where the vistiff task puts them for
        ``seed``, all at rest."""
        from vistiff.backends.mirror import copy_objects

        m, d = self.sim.model, self.sim.data
        # A simulator's reset puts the arm back at its start joints, as vistiff's does: a
        # Cartesian move home cannot unwind a wrist that an episode turned far.
        for i, q in enumerate(self.task.home):
            joint = m.joint(f"{ROBOT_PREFIX}fr3_joint{i + 1}")
            d.qpos[joint.qposadr[0]], d.qvel[joint.dofadr[0]] = q, 0.0
        self.task.reset(seed=seed)
        copy_objects(self.task, m, d)
        self.forces_reset()

    def _truth(self) -> dict:
        """The vistiff task's success test on the served objects' exact state."""
        from vistiff.signals.poses import ObjectPose

        task, d = self.task, self.sim.data
        poses, velocities = {}, {}
        for name, b in self.tracked.items():
            poses[name] = ObjectPose(d.xpos[b].copy(), d.xquat[b].copy(), float(d.time))
            velocities[name] = _linear_velocity(self.sim.model, d, b)
        task.place_tracked(poses, velocities)
        mujoco.mj_forward(task.model, task.data)
        return {"success": bool(task.success()),
                "objects": {n: p.position.tolist() for n, p in poses.items()},
                "metrics": task.task_metrics(),
                "object_force_peak": self.peak,
                "object_force_mean": self.sum / max(self.samples, 1),
                "unintended_force_peak": self.unintended, "time": float(d.time)}


def _state_maps(task, model: mujoco.MjModel) -> tuple[list[tuple[int, int, int]],
                                                      list[tuple[int, int]]]:
    """(task qpos address, served qpos address, size) of every scene joint that is not a
    free body's, and (task, served) ids of the named equality constraints."""
    tm = task.model
    joints = [(int(tm.jnt_qposadr[j]), int(model.joint(tm.joint(j).name).qposadr[0]), 1)
              for j in range(tm.njnt) if not task.robot.owns_body(int(tm.jnt_bodyid[j]))
              and int(tm.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE),
                                          int(mujoco.mjtJoint.mjJNT_SLIDE))]
    eqs = [(e, int(model.eq(tm.eq(e).name).id)) for e in range(tm.neq) if tm.eq(e).name]
    return joints, eqs


def _subtree_bodies(model: mujoco.MjModel, roots: set[int]) -> set[int]:
    """Ids of every body in the top-level trees that hold ``roots`` (MuJoCo's
    ``body_rootid``: a door's panel and lever with its frame)."""
    tops = {int(model.body_rootid[b]) for b in roots}
    return {b for b in range(1, model.nbody) if int(model.body_rootid[b]) in tops}


def _linear_velocity(model: mujoco.MjModel, data: mujoco.MjData, body: int) -> np.ndarray:
    """World-frame linear velocity (3,) m/s of ``body``'s origin."""
    v = np.empty(6)
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, body, v, 0)
    return v[3:].copy()


def _read_stdin(served: _Served, stop: threading.Event) -> None:
    # readline, not iteration: iterating a pipe reads ahead and holds lines back.
    for line in iter(sys.stdin.readline, ""):
        served.commands.put(line.strip())
    stop.set()


def main(argv: list[str] | None = None) -> None:
    """Serve the scene until stdin closes (see the module doc for the arguments)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("task")
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--period", type=float, default=0.01)
    parser.add_argument("--latency", type=float, default=0.02)
    parser.add_argument("--noise", type=float, default=0.001)
    parser.add_argument("--angle-noise", type=float, default=0.01)
    parser.add_argument("--tracker-seed", type=int, default=0)
    parser.add_argument("--hosts", nargs="+", default=["127.0.0.1"])
    args = parser.parse_args(argv)
    from franky_sim import SimulationServer
    from franky_sim.mujoco_simulator import MujocoSimulator

    from vistiff.rl.spec import make_task

    task = make_task(args.task)
    stop = threading.Event()
    with MujocoSimulator() as sim:
        sim.add_robot(initial_q=tuple(float(q) for q in task.home))
        build_scene(sim, task)
        with SimulationServer(sim, hostname_candidates=args.hosts) as server:
            served = _Served(sim, task, args)
            sim.register_pre_step_callback(served)
            threading.Thread(target=_read_stdin, args=(served, stop), daemon=True).start()
            print("READY", server.robot_servers[0].hostname, flush=True)
            while not stop.is_set():
                server.run_once()


if __name__ == "__main__":
    main()


class SceneProcess:
    """A :func:`main` process serving ``task``'s scene; the robot at :attr:`host`, the
    tracker's datagrams to ``port`` (see the module doc for the other arguments).

    Use it as a context manager; :meth:`reset` and :meth:`truth` wait for the answer
    (the scene steps only while a client is connected).
    """

    def __init__(self, task: str, port: int, hosts: list[str], latency: float = 0.02,
                 noise: float = 0.001, angle_noise: float = 0.01, period: float = 0.01,
                 tracker_seed: int = 0, timeout: float = 30.0) -> None:
        import subprocess

        cmd = [sys.executable, "-m", "vistiff.backends.franky_scene", task, "--port", str(port),
               "--latency", str(latency), "--noise", str(noise), "--angle-noise",
               str(angle_noise), "--period", str(period), "--tracker-seed", str(tracker_seed),
               "--hosts", *hosts]
        self.timeout = timeout
        self._proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      text=True, bufsize=1)
        words = self._line().split()
        if len(words) != 2 or words[0] != "READY":
            self.close()
            raise RuntimeError(f"franky-sim scene did not start: {' '.join(words)!r}")
        self.host = words[1]

    def _line(self) -> str:
        import select

        assert self._proc.stdout is not None
        ready, _, _ = select.select([self._proc.stdout], [], [], self.timeout)
        if not ready:
            raise TimeoutError(f"the franky-sim scene said nothing for {self.timeout:g} s")
        line = self._proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the franky-sim scene exited (code {self._proc.poll()})")
        return line.strip()

    def _ask(self, line: str) -> str:
        assert self._proc.stdin is not None
        self._proc.stdin.write(line + "\n")
        self._proc.stdin.flush()
        return self._line()

    def reset(self, seed: int) -> None:
        """Place the objects for ``seed`` (as the vistiff task would), at rest."""
        answer = self._ask(f"reset {int(seed)}")
        if answer != f"RESET {int(seed)}":
            raise RuntimeError(f"franky-sim scene answered {answer!r} to a reset")

    def truth(self) -> dict:
        """The served scene's exact state and its success (see the module doc)."""
        return json.loads(self._ask("truth"))

    def close(self) -> None:
        """End the process (closing its stdin stops it)."""
        if self._proc.stdin is not None and not self._proc.stdin.closed:
            self._proc.stdin.close()
        try:
            self._proc.wait(10)
        except Exception:
            self._proc.kill()
            self._proc.wait()

    def __enter__(self) -> SceneProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
