"""franky-sim's MuJoCo Franka server, plus a known external force at the TCP.

Run by ``tests/test_franky_sim.py`` as a subprocess (``python tests/franky_sim_server.py
HOST [HOST ...]``): it binds the libfranka protocol (TCP port 1337, gripper 1338) on the
first free loopback address among the HOSTs, prints ``READY <host>`` and then serves at
1 kHz, like the ``franky-sim -s mujoco`` console script. Unlike the script, it reads
lines on stdin:

``force FX FY FZ``
    apply the force (N, base frame) at the TCP point (the Franka Hand's finger-tip
    centre, 0.1034 m along the hand's z axis), from the next 1 ms step on, until the
    next ``force`` line; ``force 0 0 0`` removes it.

The force goes into MuJoCo's ``xfrc_applied`` of the hand body, with the torque that
moves its point of action from the hand's centre of mass to the TCP, so that it acts
as a pure force at the TCP. End of stdin (the test finished) stops the server.
"""

from __future__ import annotations

import sys
import threading

import mujoco
import numpy as np
from franky_sim import SimulationServer
from franky_sim.mujoco_simulator import MujocoSimulator

#: Distance from the hand frame's origin (the flange) to the TCP along its z axis, m.
TCP_OFFSET = 0.1034


def main(hosts: list[str]) -> None:
    """Serve one simulated robot on the first free host of ``hosts`` until stdin closes."""
    force = np.zeros(3)
    stop = threading.Event()
    with MujocoSimulator() as sim:
        sim.add_robot()
        with SimulationServer(sim, hostname_candidates=hosts) as server:
            model, data = sim.model, sim.data
            hand = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "robot0_hand")

            def apply_force(_sim: MujocoSimulator) -> None:
                tcp = data.xpos[hand] + data.xmat[hand].reshape(3, 3)[:, 2] * TCP_OFFSET
                data.xfrc_applied[hand, :3] = force
                data.xfrc_applied[hand, 3:] = np.cross(tcp - data.xipos[hand], force)

            sim.register_pre_step_callback(apply_force)
            threading.Thread(target=_read_commands, args=(force, stop), daemon=True).start()
            print("READY", server.robot_servers[0].hostname, flush=True)
            while not stop.is_set():
                server.run_once()


def _read_commands(force: np.ndarray, stop: threading.Event) -> None:
    """Read ``force FX FY FZ`` lines from stdin into ``force`` (3,); set ``stop`` at EOF."""
    for line in sys.stdin:
        words = line.split()
        if len(words) == 4 and words[0] == "force":
            force[:] = [float(w) for w in words[1:]]
            print("FORCE", *force, flush=True)
    stop.set()


if __name__ == "__main__":
    main(sys.argv[1:] or ["127.0.0.1"])
