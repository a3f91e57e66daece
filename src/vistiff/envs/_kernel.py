"""The Gymnasium step's action mapping and robot observation, compiled with numba.

:class:`~vistiff.envs.TaskEnv` spends most of a 20 Hz step's Python in two places: the
mapping of an action to the controller's target (clip, measured pose, rotation,
stiffness, gripper) and the robot's half of the observation. Each is one call here,
computing exactly what :meth:`TaskEnv._targets` and the robot's readers compute, bit for
bit: the same MuJoCo C functions (``mju_mat2Quat``, ``mju_axisAngle2Quat``,
``mju_mulQuat``, ``mj_objectVelocity``), called through their entry addresses as the
physics loop of ``tasks/_loop.py`` calls its own, and the same floating-point
operations in the same order (``x.dot(x)`` of a 3- or 4-vector sums its squares left to
right, as here).
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

_I64, _I32, _F64 = ir.IntType(64), ir.IntType(32), ir.DoubleType()

#: Layout of the scratch vector that :func:`apply_action` fills (start, stop).
CLIPPED, POS, MEASURED, TURN, QUAT, STIFF, ROTVEC, AXIS = (
    (0, 13), (13, 16), (16, 20), (20, 24), (24, 28), (28, 34), (34, 37), (37, 40))
SCRATCH_SIZE = 40
#: :func:`apply_action`'s results.
APPLIED, NOT_FINITE, ABOVE_MAX = 0, 1, 2


def _codegen(arg_types: list[ir.Type]):
    """Lowering of ``void f(args…)`` called at the address given as first argument (int32
    arguments arrive as int64 and are truncated)."""
    def codegen(context, builder, signature, values):
        fn = builder.inttoptr(values[0],
                              ir.FunctionType(ir.VoidType(), arg_types).as_pointer())
        builder.call(fn, [builder.trunc(v, t) if t is _I32 else v
                          for v, t in zip(values[1:], arg_types, strict=True)])
        return context.get_dummy_value()
    return codegen


@intrinsic
def _call_pp(typingctx, entry, res, mat):
    """``mju_mat2Quat(res, mat)``: pointers as int64."""
    return types.void(*(types.int64,) * 3), _codegen([_I64, _I64])


@intrinsic
def _call_ppd(typingctx, entry, res, axis, angle):
    """``mju_axisAngle2Quat(res, axis, angle)``: pointers as int64, angle float64."""
    return types.void(types.int64, types.int64, types.int64, types.float64), \
        _codegen([_I64, _I64, _F64])


@intrinsic
def _call_ppp(typingctx, entry, res, q1, q2):
    """``mju_mulQuat(res, q1, q2)``: pointers as int64."""
    return types.void(*(types.int64,) * 4), _codegen([_I64, _I64, _I64])


@intrinsic
def _call_objvel(typingctx, entry, m, d, objtype, objid, res, local):
    """``mj_objectVelocity(m, d, objtype, objid, res, flg_local)``: pointers as int64."""
    return types.void(*(types.int64,) * 7), _codegen([_I64, _I64, _I32, _I32, _I64, _I32])


@njit(cache=True)
def apply_action(entries: tuple, a, k_max, site_xpos, site_xmat, tcp: int,
                 low, high, step_m: float, step_rad: float, k_low, k_span, s, kcmd,
                 x_cmd, q_cmd, v_d, a_d, w_ff,
                 ctrl, grip_act: int, grip_open: float) -> int:
    """Map the action ``a`` and, if its stiffness is allowed, apply it.

    Parameters
    ----------
    entries : tuple of int
        :data:`vistiff._mjlib.ENV_ENTRIES`.
    a : (n,) float64
        The action, n = 12 or 13 (with the gripper value).
    k_max : (6,) float64
        The controller's ``max_stiffness``, N/m and Nm/rad.
    site_xpos, site_xmat : (nsite, 3), (nsite, 9) float64
        MjData's site positions (m) and rotation matrices; ``tcp`` is the TCP site's id.
    low, high : (3,) float64
        Workspace box the target position is kept inside, m.
    step_m, step_rad : float
        Translation (m) and rotation (rad, per rotation-vector component) that an action
        of 1 commands.
    k_low, k_span : (6,) float64
        Stiffness that −1 maps to, and the span up to what +1 maps to.
    s : (:data:`SCRATCH_SIZE`,) float64
        Receives, at the offsets named above, the clipped action, target position (m),
        measured and target orientation (w-x-y-z) and stiffness diagonal.
    kcmd, x_cmd, q_cmd, v_d, a_d, w_ff : (6, 6), (3,), (4,), (6,), (6,), (6,) float64
        The controller's commanded stiffness, target pose, desired velocity and
        acceleration, and feed-forward wrench, written when the stiffness is allowed
        (the last three zeroed).
    ctrl : (nu,) float64
        MjData's controls; ``ctrl[grip_act]`` (when ``grip_act`` ≥ 0) gets half of 0 m
        (close, ``a[12] > 0``) or ``grip_open`` m.

    Returns
    -------
    int
        :data:`APPLIED`; :data:`NOT_FINITE` (nothing computed or written); or
        :data:`ABOVE_MAX` (some stiffness above ``k_max``: ``s`` filled, nothing written).
    """
    mat2quat, axis_angle, mul_quat = entries[0], entries[1], entries[2]
    n = a.shape[0]
    for i in range(n):
        if not math.isfinite(a[i]):
            return NOT_FINITE
    for i in range(n):
        s[i] = min(max(a[i], -1.0), 1.0)
    for i in range(3):
        s[POS[0] + i] = min(max(site_xpos[tcp, i] + step_m * s[i], low[i]), high[i])
    base = s.ctypes.data
    _call_pp(mat2quat, base + 8 * MEASURED[0], site_xmat.ctypes.data + 8 * 9 * tcp)
    norm2 = 0.0
    for i in range(3):
        r = step_rad * s[3 + i]
        s[ROTVEC[0] + i] = r
        norm2 += r * r
    angle = math.sqrt(norm2)
    s[TURN[0]], s[TURN[0] + 1], s[TURN[0] + 2], s[TURN[0] + 3] = 1.0, 0.0, 0.0, 0.0
    if angle > 1e-12:
        for i in range(3):
            s[AXIS[0] + i] = s[ROTVEC[0] + i] / angle
        _call_ppd(axis_angle, base + 8 * TURN[0], base + 8 * AXIS[0], angle)
    _call_ppp(mul_quat, base + 8 * QUAT[0], base + 8 * TURN[0], base + 8 * MEASURED[0])
    norm2 = 0.0
    for i in range(4):
        norm2 += s[QUAT[0] + i] * s[QUAT[0] + i]
    norm = math.sqrt(norm2)
    for i in range(4):
        s[QUAT[0] + i] = s[QUAT[0] + i] / norm
    above = False
    for i in range(6):
        k = k_low[i] + (s[6 + i] + 1.0) / 2.0 * k_span[i]
        s[STIFF[0] + i] = k
        above = above or not (k <= k_max[i])
    if above:
        return ABOVE_MAX
    kcmd[:, :] = 0.0
    for i in range(6):
        kcmd[i, i] = s[STIFF[0] + i]
    x_cmd[:] = s[POS[0]:POS[1]]
    q_cmd[:] = s[QUAT[0]:QUAT[1]]
    v_d[:] = 0.0
    a_d[:] = 0.0
    w_ff[:] = 0.0
    if grip_act >= 0:
        ctrl[grip_act] = 0.5 * (0.0 if s[12] > 0.0 else grip_open)
    return APPLIED


@njit(cache=True)
def observe_robot(entries: tuple, model: int, data: int, out, qpos, qvel,
                  q0: int, v0: int, site_xpos, site_xmat, tcp: int, site_type: int,
                  vel, k, fingers) -> None:
    """The robot's part of :class:`~vistiff.envs.TaskEnv`'s flat observation.

    Parameters
    ----------
    entries : tuple of int
        :data:`vistiff._mjlib.ENV_ENTRIES`.
    model, data : int
        Addresses of the MjModel and MjData (:func:`vistiff._mjlib.address`).
    out : (≥ 40,) float64
        Receives joint positions (7, rad) ``qpos[q0:q0+7]`` at 0, velocities (7, rad/s)
        ``qvel[v0:v0+7]`` at 7, the TCP position (3, m) at 14 and quaternion (4,
        w-x-y-z) at 17, its twist (6, linear m/s then angular rad/s) at 21, the diagonal
        of the active stiffness ``k`` (6, 6) at 33 and the finger opening (m, the sum of
        ``qpos[fingers]``; 0 without fingers) at 39. The wrench's slots 27–32 are left
        to the caller.
    site_xpos, site_xmat : (nsite, 3), (nsite, 9) float64
        MjData's site positions and rotation matrices; ``tcp`` is the TCP site's id and
        ``site_type`` MuJoCo's ``mjOBJ_SITE``.
    vel : (6,) float64
        Scratch for ``mj_objectVelocity`` (angular first).
    """
    for i in range(7):
        out[i] = qpos[q0 + i]
        out[7 + i] = qvel[v0 + i]
    for i in range(3):
        out[14 + i] = site_xpos[tcp, i]
    _call_pp(entries[0], out.ctypes.data + 8 * 17, site_xmat.ctypes.data + 8 * 9 * tcp)
    _call_objvel(entries[3], model, data, site_type, tcp, vel.ctypes.data, 0)
    for i in range(3):
        out[21 + i] = vel[3 + i]
        out[24 + i] = vel[i]
    for i in range(6):
        out[33 + i] = k[i, i]
    width = 0.0
    for j in fingers:
        width += qpos[j]
    out[39] = width
