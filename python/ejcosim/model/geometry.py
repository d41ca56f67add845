"""TV800 geometry in the Khalil–Kleinfinger (SYMORO) 8-parameter convention.

``T(j-1, j) = Rz(gamma) Tz(b) Rx(alpha) Tx(d) Rz(theta) Tz(r)`` for every joint j = 1…6,
all revolute, each joint's antecedent the joint before it (``docs/reference/tv800_geometry.md``).
Angles in rad, lengths in m. ``q = 0`` points the arm straight up; ``q = [0, 90, 0, 0, 0, 0]°``
holds it stretched horizontally (the identification and PTP posture).
"""

from __future__ import annotations

import math

import numpy as np

from ejcosim.constants import FLANGE_TCP

#: Number of joints.
NJ: int = 6

#: Rows (gamma, b, alpha, d, r) of the KK table, one per joint (rad, m, rad, m, m).
KK_TABLE: tuple[tuple[float, float, float, float, float], ...] = (
    (0.0, 0.0, 0.0, 0.0, 0.0),
    (0.0, 0.0, -math.pi / 2, 0.080, 0.0),
    (-math.pi / 2, 0.0, 0.0, 0.380, 0.0),
    (-math.pi / 2, 0.0, -math.pi / 2, 0.100, 0.415),
    (0.0, 0.0, math.pi / 2, 0.0, 0.0),
    (0.0, 0.0, -math.pi / 2, 0.0, 0.0),
)

#: Height of frame 0 (joint 1 axis origin) above the floor, along z0 (m).
BASE_HEIGHT: float = 0.340


#: Joint limits (rad), lower and upper, from the TV800 data sheet.
JOINT_LIMITS: np.ndarray = np.radians(
    np.array([[-170.0, 170.0], [-100.0, 150.0], [-127.0, 167.0],
              [-190.0, 190.0], [-120.0, 120.0], [-360.0, 360.0]])
)

#: Gear ratios n_G (link angle = n_G × motor angle), dimensionless.
N_G: np.ndarray = 1.0 / np.array([121.5, 120.0, 100.0, 82.1667, 59.5, 50.0])


def kk_transform(gamma: float, b: float, alpha: float, d: float, theta: float, r: float) -> np.ndarray:
    """Homogeneous transform ``Rz(gamma) Tz(b) Rx(alpha) Tx(d) Rz(theta) Tz(r)`` (4×4, m)."""

    def rz(a: float) -> np.ndarray:
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def rx(a: float) -> np.ndarray:
        c, s = math.cos(a), math.sin(a)
        return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])

    def tr(x: float, y: float, z: float) -> np.ndarray:
        t = np.eye(4)
        t[:3, 3] = (x, y, z)
        return t

    return rz(gamma) @ tr(0, 0, b) @ rx(alpha) @ tr(d, 0, 0) @ rz(theta) @ tr(0, 0, r)


def forward_kinematics(q: np.ndarray, tcp: tuple[float, float, float] = FLANGE_TCP) -> np.ndarray:
    """Tool-centre-point position in the floor frame (3, m) for joint angles ``q`` (6, rad).

    Plain numpy, for cross-checks; the FMUs use the generated model.
    """
    t = np.eye(4)
    t[2, 3] = BASE_HEIGHT
    for (gamma, b, alpha, d, r), qj in zip(KK_TABLE, q):
        t = t @ kk_transform(gamma, b, alpha, d, float(qj), r)
    return (t @ np.array([*tcp, 1.0]))[:3]
