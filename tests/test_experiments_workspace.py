"""The elastic FF in every master ordering and from every rest (ejcosim.experiments.workspace): the timing the
controller finds from the stamps, its refusals of bad stamps, the seeded move generators, and the
tip error on a sample of the workspace's moves."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import fmu_path
from ejcosim.experiments import workspace as ws
from ejcosim.master.fmu import FMU
from ejcosim.model.geometry import JOINT_LIMITS
from ejcosim.names import EJR, MC
from ejcosim.system.paper import default_system

TS = 0.00025
Q_A = np.radians([0.0, 90.0, 0.0, 0.0, 0.0, 0.0])
N_G = 1.0 / np.array([121.5, 120.0, 100.0, 82.1667, 59.5, 50.0])

#: The controller's lead of the references over the measurement and the delay of its command, in
#: control intervals, that each master ordering's data flow implies.
EXPECTED_TIMING = {
    "Gauss–Seidel, trajectory → controller → plant": (1.0, 0.0),
    "Gauss–Seidel, controller → plant → trajectory": (0.0, 0.0),
    "Gauss–Seidel, plant → controller → trajectory": (-1.0, 0.0),
    "Jacobi": (0.0, 1.0),
}


@pytest.mark.parametrize("master", list(ws.MASTERS))
def test_the_controller_finds_the_master_timing_from_the_stamps(master: str) -> None:
    """From the second sample on, the controller's ref_lead_used / u_delay_used are the ordering's
    lead and delay, whatever ref_lead and u_delay say; its u_stamp is the plant's measurement time."""
    algorithm, order = ws.MASTERS[master]
    outs = (f"{MC}.ref_lead_used", f"{MC}.u_delay_used", f"{MC}.u_stamp", f"{EJR}.t_meas")
    r = default_system(algorithm=algorithm, order=order).run(
        0.01, {MC: {"ff_model": 1, "ref_lead": 5.0, "u_delay": 7.0}}, outs)
    lead, delay = EXPECTED_TIMING[master]
    assert np.all(r[f"{MC}.ref_lead_used"][3:] == lead)
    assert np.all(r[f"{MC}.u_delay_used"][3:] == delay)
    assert np.all(np.abs(r[f"{MC}.u_stamp"][3:] - r["time"][3:]) <= TS * 1.0001)


def test_without_stamps_the_parameters_are_used_and_said_once() -> None:
    """Stamps not connected: ref_lead and u_delay are the timing, and the controller logs once
    per stamp that it falls back to them (a warning with the elastic FF)."""
    with FMU(fmu_path("MotionController"), logging=True) as f:
        f.set({"ff_model": 1, "ref_lead": 2.0, "u_delay": 1.0})
        f.initialize()
        for _ in range(5):
            f.step(TS)
        assert f.get("ref_lead_used") == 2.0 and f.get("u_delay_used") == 1.0
        said = [m for _, m in f.messages if "is not connected" in m]
    assert len(said) == 3, said
    assert any("t_ref" in m and "ref_lead" in m for m in said)
    assert any("u_stamp_applied" in m and "u_delay" in m for m in said)


@pytest.mark.parametrize(
    "stamps, ignored",
    [
        ({"t_ref": 1.0}, "t_ref"),  # 4000 control intervals ahead: absurd, never extrapolated
        ({"t_ref": 0.0001}, "t_ref"),  # 0.4 of an interval: off the grid
        ({"t_meas": -0.5}, "t_meas"),
        ({"u_stamp_applied": 0.01}, "u_stamp_applied"),  # a command from the future
        ({"t_ref": 1e9, "t_meas": -1e9 + 1, "u_stamp_applied": 1e9}, "t_ref"),
    ],
)
def test_bad_stamps_are_ignored_with_a_message(stamps: dict, ignored: str) -> None:
    """A stamp that is absurd, off the grid or from the future is not used: the controller keeps
    the parameters' timing, says why once, and its outputs stay finite."""
    with FMU(fmu_path("MotionController"), logging=True) as f:
        f.set({"ff_model": 1})
        f.initialize()
        for _ in range(3):
            f.step(TS)
        f.set(stamps)
        for _ in range(3):
            f.step(TS)
        assert f.get("ref_lead_used") == 1.0 and f.get("u_delay_used") == 0.0
        assert np.all(np.isfinite(f.get("u")))
        said = [m for _, m in f.messages if "is ignored" in m and ignored in m]
    assert len(said) == 1, f.messages


def test_a_stamp_going_back_is_ignored() -> None:
    """t_ref that moves back in time (a restored trajectory generator beside a controller that was
    not restored) is ignored, not used to extrapolate backwards."""
    with FMU(fmu_path("MotionController"), logging=True) as f:
        f.set({"ff_model": 1})
        f.initialize()
        for k in range(1, 6):
            f.set({"t_ref": (k + 1) * TS, "t_meas": k * TS})
            f.step(TS)
        assert f.get("ref_lead_used") == 1.0
        f.set({"t_ref": 2 * TS, "t_meas": 6 * TS})
        f.step(TS)
        assert any("went back" in m for _, m in f.messages)
        assert f.get("ref_lead_used") == 1.0  # the parameter, not the stamp's -4


def test_random_moves_are_seeded_and_within_the_limits() -> None:
    a, b = ws.random_ptp_moves(6, seed=7), ws.random_ptp_moves(6, seed=7)
    assert a == b and a != ws.random_ptp_moves(6, seed=8)
    model = ws._model()
    for m in a:
        qa, qb = np.array(m.q_A), np.array(m.q_B)
        assert np.all(qa >= JOINT_LIMITS[:, 0]) and np.all(qb <= JOINT_LIMITS[:, 1])
        assert np.abs(qb - qa).max() <= 1.0 + 1e-12 and 0.3 <= m.T_move <= 0.8
        assert ws.ptp_within_limits(qa, qb, m.T_move, model)
    # the limits are real: the default move made ten times larger in a tenth of the time is not
    assert not ws.ptp_within_limits(Q_A, Q_A + 10 * np.radians(5.0), 0.03, model)


def test_random_squares_are_seeded_and_accepted() -> None:
    a = ws.random_cp_squares(2, seed=3)
    assert a == ws.random_cp_squares(2, seed=3)
    for s in a:
        assert 0.05 <= s.side <= 0.25 and s.v_path * s.T_acc <= s.side
    # out of reach: refused
    far = ws.CPSquare((2.5, 0.0, 0.4), 0.2, 0.0, 0.0, 0.3, 0.1)
    assert not ws.cp_within_limits(far, ws._model())


@pytest.mark.parametrize("master", list(ws.MASTERS))
def test_elastic_ff_on_random_moves_in_every_ordering(master: str) -> None:
    """With only ff_model = 1 set: 3 random workspace moves and one random square, from the
    deflected rest (<= 5 um during the motion) and from a friction-stuck rest after a 0.5 s hold
    (<= 10 um); residual <= 1 um RMS over the dwells."""
    moves, square = ws.random_ptp_moves(3, seed=11), ws.random_cp_squares(1, seed=11)[0]
    for start, limit in (("deflected", 5.0), ("stuck", 10.0)):
        figs = [ws.ptp_error(m, start, master)[0] for m in moves] + [ws.cp_error(square, start, master)]
        worst = max(f["move_max_um"] for f in figs)
        assert worst <= limit, f"{master}, {start} rest: {worst:.2f} um"
        assert max(f["residual_um"] for f in figs) <= 1.0


def test_the_stuck_rest_before_and_after() -> None:
    """The first move from a stuck rest: the controller without the stamps, the soft start and the
    windup release misses by about 100 um; with them, by about 1 um (the figure of make)."""
    first = next(iter(ws.MASTERS))
    before, _ = ws.ptp_error(ws.DEFAULT_MOVE, "stuck", first, {"soft_start": 0.0, "release_windup": False},
                             stamps=False)
    after, _ = ws.ptp_error(ws.DEFAULT_MOVE, "stuck", first)
    assert before["move_max_um"] > 50.0
    assert after["move_max_um"] <= 10.0
