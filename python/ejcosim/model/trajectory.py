"""Python reference of the TrajectoryGenerator FMU's kinematics: the analytic inverse kinematics of
the TV800's spherical-wrist arm and the CP square, for cross-checks and for masters that need the
posture of a Cartesian point before they start the FMUs.

Frames are the Khalil–Kleinfinger frames of :mod:`ejcosim.model.geometry`. Written independently
of the C code in ``fmu_src/TrajectoryGenerator/kinematics.c`` (same equations, numpy).

Closed form (derived from the KK table; ``beta = atan2(a3, r4)``, ``l = hypot(a3, r4)``):

* the wrist centre (origin of frames 4, 5, 6) is ``w = p - R06 tcp`` (``p`` the tool centre point in
  the floor frame minus the base height); in frame 1 it lies in the x1–z1 plane at
  ``x = d2 + d3 sin q2 + l sin(q2 + q3 - beta)``, ``z = d3 cos q2 + l cos(q2 + q3 - beta)``;
* ``q1 = atan2(wy, wx)`` (front, ``x > 0``) or ``atan2(-wy, -wx)`` (back, ``x < 0``);
* with ``phi = q3 - beta``: ``cos phi = (x'^2 + z^2 - d3^2 - l^2) / (2 d3 l)``, ``x' = x - d2``;
  ``phi > 0`` is elbow up (front configuration); ``q2 = atan2(x', z) - atan2(l sin phi, d3 + l cos phi)``;
* ``R36 = Rz(-pi/2) Rx(-pi/2) Rz(q4) Ry(-q5) Rz(q6)``, a ZYZ Euler set: with ``W = C^T R03^T R06``,
  ``q5 = atan2(+-sqrt(W13^2 + W23^2), W33)`` (``q5 > 0`` unless the wrist is flipped),
  ``q4 = atan2(-W23 / s5, -W13 / s5)``, ``q6 = atan2(W32 / (-s5), W31 / s5)``.
"""

from __future__ import annotations

import math

import numpy as np

from ejcosim.constants import FLANGE_TCP
from ejcosim.errors import EjcosimError
from ejcosim.model.geometry import BASE_HEIGHT, KK_TABLE, kk_transform

__all__ = ["IKError", "tool_down_rotation", "inverse_kinematics", "frames", "square_corners"]

#: Link lengths (m): shoulder offset d2, upper arm d3, forearm offset a3 = d4, forearm r4.
D2, D3, A3, R4 = KK_TABLE[1][3], KK_TABLE[2][3], KK_TABLE[3][3], KK_TABLE[3][4]
#: Forearm length from the elbow to the wrist centre (m) and its angle against the r4 axis (rad).
L_FOREARM = math.hypot(A3, R4)
BETA = math.atan2(A3, R4)


class IKError(EjcosimError, ValueError):
    """The target cannot be reached (or only at a singularity) in the requested configuration."""


def frames(q: np.ndarray) -> list[np.ndarray]:
    """Homogeneous transforms of frames 1…6 in the floor frame (4×4 each, m) for joints ``q`` (rad)."""
    t = np.eye(4)
    t[2, 3] = BASE_HEIGHT
    out = []
    for (gamma, b, alpha, d, r), qj in zip(KK_TABLE, q):
        t = t @ kk_transform(gamma, b, alpha, d, float(qj), r)
        out.append(t.copy())
    return out


def tool_down_rotation(yaw: float) -> np.ndarray:
    """Tool orientation R06 (3×3) pointing vertically down: z6 = −z0, x6 = (cos yaw, sin yaw, 0)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


#: Constant rotation of frame 4 against frame 3 at q4 = 0, before Rz(q4): Rz(-pi/2) Rx(-pi/2).
_C34 = kk_transform(-math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0, 0.0)[:3, :3]


def inverse_kinematics(p: np.ndarray, rot: np.ndarray, tcp: tuple[float, float, float] = FLANGE_TCP,
                       back: bool = False, elbow_down: bool = False, wrist_flip: bool = False,
                       margin: float = 1e-9) -> np.ndarray:
    """Joint angles (6, rad) putting the tool centre point at ``p`` (floor frame, m) with
    orientation ``rot`` (R06, 3×3).

    Configuration: ``back`` (wrist centre behind joint 1), ``elbow_down``, ``wrist_flip`` (q5 < 0).
    Angles are principal values in (−π, π]. Raises :class:`IKError` if the wrist centre is out of
    reach or within ``margin`` of a singularity (on the joint-1 axis, arm stretched or folded,
    q5 = 0).
    """
    rot = np.asarray(rot, dtype=float)
    w = np.asarray(p, dtype=float) - np.array([0.0, 0.0, BASE_HEIGHT]) - rot @ np.asarray(tcp, dtype=float)
    r = math.hypot(w[0], w[1])
    if r < margin:
        raise IKError("the wrist centre is on the joint-1 axis (shoulder singularity)")
    q1 = math.atan2(-w[1], -w[0]) if back else math.atan2(w[1], w[0])
    x = (-r if back else r) - D2
    z = w[2]
    c = (x * x + z * z - D3 * D3 - L_FOREARM * L_FOREARM) / (2.0 * D3 * L_FOREARM)
    if not abs(c) < 1.0 - margin:
        raise IKError(f"the wrist centre is out of reach (cos(q3 - beta) = {c:.6g})")
    phi = math.atan2((-1.0 if elbow_down else 1.0) * math.sqrt(1.0 - c * c), c)
    q3 = phi + BETA
    q2 = math.atan2(x, z) - math.atan2(L_FOREARM * math.sin(phi), D3 + L_FOREARM * math.cos(phi))
    q2 = math.atan2(math.sin(q2), math.cos(q2))
    r03 = frames(np.array([q1, q2, q3, 0.0, 0.0, 0.0]))[2][:3, :3]
    wm = _C34.T @ r03.T @ rot
    sgn = -1.0 if wrist_flip else 1.0
    s5 = sgn * math.hypot(wm[0, 2], wm[1, 2])
    if abs(s5) < margin:
        raise IKError("q5 = 0 (wrist singularity)")
    q5 = math.atan2(s5, wm[2, 2])
    q4 = math.atan2(-wm[1, 2] / s5, -wm[0, 2] / s5)
    q6 = math.atan2(-wm[2, 1] / s5, wm[2, 0] / s5)
    return np.array([q1, q2, q3, q4, q5, q6])


def square_corners(centre: np.ndarray, side: float, angle: float = 0.0) -> np.ndarray:
    """Corners P1…P4 (4×3, m) of the CP square: horizontal, centred at ``centre``, counter-clockwise
    seen from above, P1→P2 along ``(cos angle, sin angle, 0)``; P1 = centre + R(angle)(−s/2, −s/2)."""
    h = side / 2.0
    local = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
    rot = _rz(angle)[:2, :2]
    xy = local @ rot.T + np.asarray(centre[:2], dtype=float)
    return np.column_stack([xy, np.full(4, float(centre[2]))])
