"""The declared layout of the impedance controller's arrays (see :mod:`._layout`).

Four arrays, all owned by :class:`~vistiff.control.CartesianImpedance`:

- ``state`` persists between ticks (targets, filters, torque history, tank);
- ``params`` holds the configuration the tick reads (gains, filters, limits);
- ``matrices`` is a stack of (6, 6) matrices (stiffness, damping, inertia);
- ``scratch`` holds one tick's temporaries, so that a tick allocates nothing.
"""

from __future__ import annotations

from vistiff._layout import Layout

STATE = Layout("state", (
    ("x_cmd", 3, "commanded TCP position, m (world)"),
    ("q_cmd", 4, "commanded TCP orientation, quaternion w-x-y-z"),
    ("x_d", 3, "filtered target position the law tracks, m"),
    ("q_d", 4, "filtered target orientation, w-x-y-z"),
    ("v_d", 6, "target twist feed-forward, m/s and rad/s"),
    ("a_d", 6, "target acceleration (inertia shaping), m/s² and rad/s²"),
    ("w_ff", 6, "feed-forward wrench, N and Nm (world)"),
    ("tau_prev", 7, "last tick's joint torques, Nm (torque-rate limit)"),
    ("q_ns", 7, "posture the nullspace term pulls to, rad"),
    ("tank", 1, "energy left in the tank, J"),
    ("e_injected", 1, "net energy the variable spring delivered since reset, J"),
    ("e_recovered", 1, "dissipated energy returned to the tank since reset, J"),
    ("tank_open", 1, "1 while the variable spring acts, 0 while the tank is dry"),
    ("redesign", 1, "1 when the damping must be redesigned this tick"),
    ("error", 6, "last pose error x − x_d: m, then rotation vector rad"),
    ("wrench", 6, "last commanded Cartesian wrench, N and Nm (before torque limits)"),
))

PARAMS = Layout("params", (
    ("target_alpha", 1, "target filter coefficient per tick, in (0, 1]"),
    ("stiffness_alpha", 1, "stiffness filter coefficient per tick, in (0, 1]"),
    ("stiffness_step", 1, "largest stiffness change per tick, N/m (inf: none)"),
    ("zeta", 1, "damping ratio ζ of the design"),
    ("inertia_damping", 1, "1: damping designed on the arm's task-space inertia Λ"),
    ("shaping", 1, "1: inertia-shaping law, adds Λ ẍ_d"),
    ("k_ns", 1, "nullspace joint stiffness, Nm/rad"),
    ("d_ns", 1, "nullspace joint damping, Nm s/rad"),
    ("tau_step", 1, "largest torque change per tick, Nm"),
    ("tank_on", 1, "1: energy tank enabled"),
    ("tank_capacity", 1, "tank capacity T̄, J"),
    ("tank_threshold", 1, "tank level ε below which the variable spring is off, J"),
    ("dt", 1, "control period (the physics step), s"),
))

MATRICES = Layout("matrices", (
    ("k_cmd", 1, "commanded stiffness K_cmd (6, 6), N/m and Nm/rad"),
    ("k", 1, "active stiffness K after filter and rate limit (6, 6)"),
    ("damping", 1, "damping D in use (6, 6), N s/m and Nm s/rad"),
    ("k_sqrt", 1, "√K cache of the unit-mass design (6, 6)"),
    ("k_base", 1, "constant, always-passive part of K the tank never switches off (6, 6)"),
    ("work", 1, "scratch (6, 6): Λ⁻¹ in inertia-aware modes, J Jᵀ otherwise"),
    ("inertia", 1, "task-space inertia Λ = (J M⁻¹ Jᵀ)⁻¹ (6, 6), kg and kg m²"),
))

SCRATCH = Layout("scratch", (
    ("q_tcp", 4, "measured TCP orientation, w-x-y-z"),
    ("e", 6, "pose error, m and rad"),
    ("e_dot", 6, "pose error rate J q̇ − ẋ_d, m/s and rad/s"),
    ("f", 6, "Cartesian wrench, N and Nm"),
    ("tau_ns", 7, "posture torque before projection, Nm"),
    ("y", 6, "task-space part of the posture torque that the projection removes"),
    ("jt", 6, "J (or J M⁻¹) times the posture torque"),
    ("f_var", 6, "wrench of the variable spring K − K_base, N and Nm"),
))

#: Offsets of the scalar fields and (start, stop) spans of the vector fields.
ST, STS = STATE.at, STATE.spans
PRM = PARAMS.at
MAT = MATRICES.at
TMP = SCRATCH.spans
