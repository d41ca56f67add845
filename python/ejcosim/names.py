"""The component names of the closed loop — the FMUs' modelIdentifiers, which are also their
instance names in the master and their component names in the SSP (SPEC 7). The one home of
these strings in Python: import them from here."""

from __future__ import annotations

__all__ = ["COMPONENTS", "EJR", "MC", "TG"]

#: The trajectory generator FMU (references q_ref … qdddd_ref, p_ref).
TG: str = "TrajectoryGenerator"
#: The motion controller FMU (servo, observer, TVFB, feedforward; output u).
MC: str = "MotionController"
#: The elastic-joint robot plant FMU (eqs. 1-2).
EJR: str = "ElasticJointRobot"
#: The closed loop's components in the Gauss–Seidel step order: trajectory, controller, plant.
COMPONENTS: tuple[str, str, str] = (TG, MC, EJR)
