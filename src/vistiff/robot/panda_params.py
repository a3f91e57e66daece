"""Published Franka Emika Panda parameters.

Kinematics: modified (Craig) Denavit-Hartenberg parameters from the Franka
Control Interface documentation ("Robot and interface specifications").
Link masses, centres of mass and inertia tensors (in each link's DH frame):
C. Gaz, M. Cognetti, A. Oliva, P. Robuffo Giordano, A. De Luca, "Dynamic
Identification of the Franka Emika Panda Robot With Retrieval of Feasible
Parameters Using Penalty-Based Optimization", IEEE RA-L 4(4), 2019, as shipped
in franka_ros' ``franka_description`` inertial files. Joint position, velocity
and torque limits: Franka Control Interface documentation. The hand's mass and
geometry: Franka Hand datasheet (0.73 kg, 0.08 m stroke, 70 N continuous force).
"""

from __future__ import annotations

import numpy as np

#: Modified DH parameters per joint i = 1..7 and the flange: (a_{i-1}, d_i, alpha_{i-1}).
DH = np.array(
    [
        [0.0, 0.333, 0.0],
        [0.0, 0.0, -np.pi / 2],
        [0.0, 0.316, np.pi / 2],
        [0.0825, 0.0, np.pi / 2],
        [-0.0825, 0.384, -np.pi / 2],
        [0.0, 0.0, np.pi / 2],
        [0.088, 0.0, np.pi / 2],
        [0.0, 0.107, 0.0],  # flange
    ]
)

#: Link masses (kg), links 1..7 (Gaz et al. 2019).
MASS = np.array([4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522])

#: Centres of mass in each link frame (m).
COM = np.array(
    [
        [3.875e-03, 2.081e-03, -0.1750],
        [-3.141e-03, -2.872e-02, 3.495e-03],
        [2.7518e-02, 3.9252e-02, -6.6502e-02],
        [-5.317e-02, 1.04419e-01, 2.7454e-02],
        [-1.1953e-02, 4.1065e-02, -3.8437e-02],
        [6.0149e-02, -1.4117e-02, -1.0517e-02],
        [1.0517e-02, -4.252e-03, 6.1597e-02],
    ]
)

#: Inertia tensors about the COM in each link frame, (ixx, iyy, izz, ixy, ixz, iyz), kg m².
INERTIA = np.array(
    [
        [7.0337e-01, 7.0661e-01, 9.1170e-03, -1.3900e-04, 6.7720e-03, 1.9169e-02],
        [7.9620e-03, 2.8110e-02, 2.5995e-02, -3.9250e-03, 1.0254e-02, 7.0400e-04],
        [3.7242e-02, 3.6155e-02, 1.0830e-02, -4.7610e-03, -1.1396e-02, -1.2805e-02],
        [2.5853e-02, 1.9552e-02, 2.8323e-02, 7.7960e-03, -1.3320e-03, 8.6410e-03],
        [3.5549e-02, 2.9474e-02, 8.6270e-03, -2.1170e-03, -4.0370e-03, 2.2900e-04],
        [1.9640e-03, 4.3540e-03, 5.4330e-03, 1.0900e-04, -1.1580e-03, 3.4100e-04],
        [1.2516e-02, 1.0027e-02, 4.8150e-03, -4.2800e-04, -1.1960e-03, -7.4100e-04],
    ]
)

#: Joint position limits (rad).
Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
#: Joint velocity limits (rad/s).
QD_MAX = np.array([2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100])
#: Joint torque limits (Nm).
TAU_MAX = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
#: Joint torque-rate limit (Nm/s).
TAU_RATE_MAX = 1000.0

#: Reflected rotor inertia (kg m²) and viscous joint damping (Nm s/rad). Franka does not
#: publish these; values of the order identified by Gaz et al.'s friction model and used
#: by MuJoCo Menagerie's Panda, which also keep the 1 kHz integration well conditioned.
ARMATURE = np.array([0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05])
JOINT_DAMPING = np.array([1.0, 1.0, 1.0, 1.0, 0.5, 0.5, 0.5])

#: The "ready" posture of franka_ros / libfranka examples (rad).
Q_READY = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])

#: Franka Hand: mass (kg), centre of mass in the hand frame (m), finger stroke per finger (m),
#: distance from the flange to the finger-tip centre point (m), continuous grasp force (N).
HAND_MASS = 0.73
HAND_COM = np.array([-0.01, 0.0, 0.03])
FINGER_STROKE = 0.04
HAND_TCP_OFFSET = 0.1034
HAND_FORCE = 70.0
