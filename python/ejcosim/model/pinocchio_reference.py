"""An independent model of the TV800 link dynamics in pinocchio, for cross-checks.

Built from :mod:`ejcosim.model.geometry` and evaluated through pinocchio's joint-torque
regressor (``tau = Y(q, qd, qdd) · pi_std``), so it takes base parameters placed in standard
slots (:func:`ejcosim.model.parameters.base_to_standard`) without needing a mass > 0 per link.
The package's own (CasADi-generated) model is tested against this one.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ejcosim.constants import FLANGE_TCP, GRAVITY
from ejcosim.model.geometry import BASE_HEIGHT, KK_TABLE, NJ
from ejcosim.model.parameters import base_to_standard


def build_model() -> tuple[pin.Model, int]:
    """The pinocchio model of the arm (6 revolute-Z joints in KK frames) and the flange frame id.

    Gravity is ``GRAVITY`` along −z0. The floor offset ``BASE_HEIGHT`` is not part of the model
    (it changes no dynamics); :func:`tip_position` adds it.
    """
    model = pin.Model()
    parent = 0
    for j, (gamma, b, alpha, d, r) in enumerate(KK_TABLE):
        placement = (
            pin.SE3(pin.utils.rotate("z", gamma), np.zeros(3))
            * pin.SE3(np.eye(3), np.array([0.0, 0.0, b]))
            * pin.SE3(pin.utils.rotate("x", alpha), np.zeros(3))
            * pin.SE3(np.eye(3), np.array([d, 0.0, r]))
        )
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{j + 1}")
        model.appendBodyToJoint(parent, pin.Inertia.Zero(), pin.SE3.Identity())
    frame = model.addFrame(
        pin.Frame("frame6", parent, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME)
    )
    model.gravity = pin.Motion(np.array([0, 0, -GRAVITY, 0, 0, 0.0]))
    return model, frame


class PinocchioArm:
    """Link-side rigid-body dynamics and kinematics of the TV800 for base parameters ``pi``.

    ``pi``: the 36 base parameters in :data:`ejcosim.model.parameters.ALL_BASE_NAMES` order.
    """

    def __init__(self, pi: np.ndarray) -> None:
        self.model, self.frame = build_model()
        self.data = self.model.createData()
        self.pi_std = base_to_standard(pi).reshape(-1)

    def rnea(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, gravity: bool = True) -> np.ndarray:
        """Joint torques tau = M qdd + c + g (6, N m) by the regressor."""
        g0 = self.model.gravity.linear.copy()
        if not gravity:
            self.model.gravity.linear = np.zeros(3)
        try:
            y = pin.computeJointTorqueRegressor(self.model, self.data, q, qd, qdd)
        finally:
            self.model.gravity.linear = g0
        return y @ self.pi_std

    def mass(self, q: np.ndarray) -> np.ndarray:
        """Link inertia matrix M_L(q) (6×6, kg m²)."""
        z = np.zeros(NJ)
        return np.column_stack([self.rnea(q, z, e, gravity=False) for e in np.eye(NJ)])

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis and centrifugal torque c_L(qd, q) (6, N m)."""
        return self.rnea(q, qd, np.zeros(NJ), gravity=False)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque g_L(q) (6, N m)."""
        z = np.zeros(NJ)
        return self.rnea(q, z, z)

    def tip_position(self, q: np.ndarray, tcp: tuple[float, float, float] = FLANGE_TCP) -> np.ndarray:
        """Tool-centre-point position in the floor frame (3, m)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        oMf = self.data.oMf[self.frame]
        return oMf.act(np.asarray(tcp, dtype=float)) + np.array([0.0, 0.0, BASE_HEIGHT])
