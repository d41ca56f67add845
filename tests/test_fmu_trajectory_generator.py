"""The TrajectoryGenerator FMU (SPEC section 5): PTP end points, rest-to-rest and derivative
consistency; the CP square through forward kinematics independent of the FMU's C code (numpy and
pinocchio), tool orientation, straightness, corners; refusals; velocity step and excitation within
the joint limits; time from the communication point."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from conftest import fmu_path
from ejcosim.constants import FLANGE_TCP
from ejcosim.master.fmu import FMU, FMUError
from ejcosim.model.geometry import JOINT_LIMITS, N_G, forward_kinematics
from ejcosim.model.pinocchio_reference import build_model
from ejcosim.model.trajectory import BETA, frames, inverse_kinematics, square_corners, tool_down_rotation

H = 0.00025
NJ = 6
DERIVS = ("q_ref", "qd_ref", "qdd_ref", "qddd_ref", "qdddd_ref")
OUTPUTS = (*DERIVS, "p_ref", "v_ref", "a_ref")
Q_A = np.radians([0, 90, 0, 0, 0, 0])  # the defaults (compared bit-exactly with the FMU's)
Q_B = np.radians([5, 95, 5, 5, 5, 5])


def simulate(t_end: float, h: float = H, start_time: float = 0.0, **start) -> dict[str, np.ndarray]:
    """Outputs at every communication point t0 + k h, k = 0 … round(t_end / h) (arrays (n, dim)),
    with the parameters q_A, q_B, exc_a, exc_b, n_G as the FMU holds them."""
    with FMU(fmu_path("TrajectoryGenerator")) as f:
        f.initialize(start_time=start_time, **start)
        params = {n: f.get(n) for n in ("q_A", "q_B", "exc_a", "exc_b", "n_G")}
        vrs = f.vrs(OUTPUTS)
        seg_vr = f.vrs("segment")
        n = int(round(t_end / h))
        y = np.empty((n + 1, len(vrs)))
        seg = np.empty(n + 1, dtype=int)
        for k in range(n + 1):
            if k:
                f.step(h)
            y[k] = f.slave.getReal(vrs)
            seg[k] = f.slave.getInteger(seg_vr)[0]
    out, col = {}, 0
    for name in OUTPUTS:
        dim = 3 if name in ("p_ref", "v_ref", "a_ref") else NJ
        out[name] = y[:, col:col + dim]
        col += dim
    out["segment"] = seg
    out["t"] = start_time + h * np.arange(n + 1)
    out.update(params)
    return out


def fd_error(x: np.ndarray, xd: np.ndarray, h: float, keep: np.ndarray | None = None) -> float:
    """Largest |4th-order central difference of x - xd| (where keep), relative to max |xd|.

    (x[k-2] - 8 x[k-1] + 8 x[k+1] - x[k+2]) / (12 h) = x'(t_k) - h^4/30 x^(5) + ...: about 1e-9 of the
    peak at h = 0.25 ms for these profiles, so the check resolves errors in the analytic derivatives far
    below the 1e-5 that a plain central difference would. Samples next to a profile junction (where a
    higher derivative jumps) must be left out through `keep`.
    """
    d = (x[:-4] - 8 * x[1:-3] + 8 * x[3:-1] - x[4:]) / (12 * h) - xd[2:-2]
    if keep is not None:
        d = d[keep[2:-2]]
    return float(np.max(np.abs(d)) / max(np.max(np.abs(xd)), 1e-300))


def away_from(t: np.ndarray, junctions, h: float) -> np.ndarray:
    """True where t is more than 3.5 h from every junction time (no 5-point stencil straddles one)."""
    j = np.asarray(list(junctions), dtype=float)
    return np.min(np.abs(t[:, None] - j[None, :]), axis=1) > 3.5 * h


# ---------------------------------------------------------------------------------------- PTP


@pytest.fixture(scope="module", params=[7, 9])
def ptp(request: pytest.FixtureRequest) -> tuple[int, dict[str, np.ndarray]]:
    """One PTP cycle and a bit (default parameters) for each polynomial order."""
    return request.param, simulate(2.3, ptp_order=request.param)


def test_ptp_end_points_exact_and_rest_to_rest(ptp) -> None:
    order, r = ptp
    q, seg = r["q_ref"], r["segment"]
    assert np.array_equal(r["q_A"], Q_A) and np.array_equal(r["q_B"], Q_B)
    assert list(np.unique(seg)) == [0, 1, 2, 3, 4]
    # moves start at 0.1 s and 1.1 s, end at 0.4 s and 1.4 s; dwell 0.7 s at each end
    for k_end, target in ((1600, Q_B), (5600, Q_A)):
        assert np.array_equal(q[k_end], target)  # even if t + h rounds to just before the end
        assert all(np.all(np.abs(r[d][k_end]) < 1e-9) for d in DERIVS[1:4])
        for k in (k_end + 1, k_end + 2000):  # in the dwell: exactly at rest
            assert np.array_equal(q[k], target)
            assert all(np.all(r[d][k] == 0) for d in DERIVS[1:])
    for k_start, origin in ((400, Q_A), (4400, Q_B)):  # at each move start (t + h may round past it)
        assert np.array_equal(q[k_start - 1], origin) and np.allclose(q[k_start], origin, rtol=0, atol=1e-15)
        assert all(np.all(r[d][k_start - 1] == 0) for d in DERIVS[1:])
        assert all(np.all(np.abs(r[d][k_start]) < 1e-9) for d in DERIVS[1:4])
    # all joints synchronised: the same normalised profile
    move = (seg == 1) & (r["t"] < 2.0)
    s = (q[move] - Q_A) / (Q_B - Q_A)
    assert np.max(np.abs(s - s[:, :1])) < 1e-12
    assert np.all(np.diff(s[:, 0]) > 0)  # monotonic
    # periodic: the next cycle (period 2 s) repeats the first
    assert np.max(np.abs(q[400:1200] - q[8400:9200])) < 1e-13


def test_ptp_derivatives_consistent_and_continuous(ptp) -> None:
    order, r = ptp
    seg = r["segment"]
    idx = np.flatnonzero(np.diff(seg)) + 1  # first samples of the segments
    keep = away_from(r["t"], (0.1, 0.4, 1.1, 1.4, 2.1), H)  # the move starts and ends
    for lo, hi in zip(DERIVS[:-1], DERIVS[1:]):
        err = fd_error(r[lo], r[hi], H, keep)
        assert err < 1e-8, (hi, err)
    # continuity at move starts and ends: neighbouring samples differ by O(h) up to the jerk (order 7)
    # or the snap (order 9)
    top = 4 if order == 9 else 3
    for j in range(top + 1):
        x, xd = r[DERIVS[j]], r[DERIVS[j + 1]] if j < 4 else None
        for i in idx:
            jump = np.abs(x[i] - x[i - 1])
            # (for the snap of order 9, whose next derivative is not output: h q^(5) is 2 % of its peak)
            bound = 1.01 * H * np.max(np.abs(xd)) if xd is not None else 0.05 * np.max(np.abs(x))
            assert np.all(jump <= bound), (DERIVS[j], i, jump, bound)
    if order == 7:  # the documented snap step: s''''(0) = 840 at the start of a move
        i = idx[0]
        assert np.allclose(r["qdddd_ref"][i], 840 * (Q_B - Q_A) / 0.3**4, rtol=1e-2)


def test_ptp_tip_is_forward_kinematics(ptp) -> None:
    _, r = ptp
    for k in range(0, len(r["t"]), 250):
        assert np.allclose(r["p_ref"][k], forward_kinematics(r["q_ref"][k]), rtol=0, atol=1e-12)
    keep = away_from(r["t"], (0.1, 0.4, 1.1, 1.4, 2.1), H)
    assert fd_error(r["p_ref"], r["v_ref"], H, keep) < 1e-8
    assert fd_error(r["v_ref"], r["a_ref"], H, keep) < 1e-8


# ---------------------------------------------------------------------------------------- CP

T_START = 0.1
#: CP cases: the default square, and a rotated one with another tool, the wrist flipped, corner
#: dwells and two laps. Each: start values, centre, side, angle, yaw, tcp, v_path, T_acc, T_corner, laps.
CP_CASES = {
    "default": ({}, (0.65, 0.0, 0.40), 0.2, 0.0, 0.0, FLANGE_TCP, 0.5, 0.15, 0.0, 1),
    "flipped-rotated-tool": (
        {"ik_wrist_flip": True, "square_angle": 0.4, "tool_yaw": 1.0, "tcp": [0.02, -0.03, 0.15],
         "square_centre": [0.6, 0.1, 0.3], "square_side": 0.15, "v_path": 0.8, "T_acc": 0.1,
         "T_corner": 0.05, "n_laps": 2},
        (0.6, 0.1, 0.3), 0.15, 0.4, 1.0, (0.02, -0.03, 0.15), 0.8, 0.1, 0.05, 2),
}


@pytest.fixture(scope="module", params=list(CP_CASES))
def cp(request: pytest.FixtureRequest) -> dict:
    """The laps of a CP square (mode 2) and 0.1 s of the final hold, with the case's geometry."""
    start, centre, side, angle, yaw, tcp, v, t_acc, t_corner, laps = CP_CASES[request.param]
    t_edge = t_acc + side / v
    r = simulate(T_START + laps * 4 * (t_edge + t_corner) + 0.1, mode=2, **start)
    r.update(name=request.param, corners=square_corners(np.array(centre), side, angle), side=side, yaw=yaw,
             tcp=np.array(tcp), v_path=v, t_edge=t_edge, t_leg=t_edge + t_corner, t_corner=t_corner,
             laps=laps, flip=bool(start.get("ik_wrist_flip", False)))
    return r


def test_python_reference_ik_inverts_forward_kinematics() -> None:
    """The Python IK (the reference the FMU is compared with) recovers random postures in their
    own configuration, through the numpy forward kinematics of ejcosim.model.geometry."""
    rng = np.random.default_rng(800)
    for q in rng.uniform(JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1], (300, NJ)):
        f = frames(q)
        w = f[3][:3, 3]
        back = w[0] * math.cos(q[0]) + w[1] * math.sin(q[0]) < 0
        elbow_down = (q[2] - BETA) % (2 * math.pi) > math.pi
        qi = inverse_kinematics(forward_kinematics(q), f[5][:3, :3], back=bool(back),
                                elbow_down=bool(elbow_down), wrist_flip=bool(math.sin(q[4]) < 0))
        assert np.max(np.abs((qi - q + math.pi) % (2 * math.pi) - math.pi)) < 1e-9


@pytest.fixture(scope="module")
def arm() -> tuple[pin.Model, pin.Data, int]:
    """The independent pinocchio model of the TV800 kinematics (frame 6 = flange frame)."""
    model, frame = build_model()
    return model, model.createData(), frame


def _tip_and_rotation(arm, q: np.ndarray, tcp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool-centre-point position (floor frame) and the rotation R06 by pinocchio."""
    model, data, frame = arm
    pin.framesForwardKinematics(model, data, q)
    o = data.oMf[frame]
    return o.act(tcp) + np.array([0.0, 0.0, 0.340]), o.rotation


def test_cp_corners_orientation_straightness(cp, arm) -> None:
    corners, seg, q, side, tcp = cp["corners"], cp["segment"], cp["q_ref"], cp["side"], cp["tcp"]
    assert list(np.unique(seg)) == [0, 1, 2, 3, 4, 5]
    # corners: P1 at the start, then corner e at the end of edge e and through its dwell
    worst_corner = 0.0
    for e in range(4 * cp["laps"] + 1):
        t_arrive = T_START + e * cp["t_leg"] - (cp["t_corner"] if e else 0.0)
        for t in (t_arrive, t_arrive + 0.5 * cp["t_corner"]) if e else (t_arrive,):
            k = int(round(t / H))
            p, _ = _tip_and_rotation(arm, q[k], tcp)
            worst_corner = max(worst_corner, np.linalg.norm(p - corners[e % 4]))
            assert all(np.all(np.abs(cp[d][k]) < 1e-9) for d in DERIVS[1:])  # at rest at the corner
    assert worst_corner < 1e-6
    # ends at P1, at rest
    p_end, _ = _tip_and_rotation(arm, q[-1], tcp)
    assert np.linalg.norm(p_end - corners[0]) < 1e-6 and seg[-1] == 5
    assert all(np.all(cp[d][-1] == 0) for d in DERIVS[1:])
    # along the path: tool vertical-down (x6 along the yaw), on the straight edge, within the square
    x6 = np.array([math.cos(cp["yaw"]), math.sin(cp["yaw"]), 0.0])
    worst_dist, worst_rot = 0.0, 0.0
    for k in range(0, len(q), 20):
        p, rot = _tip_and_rotation(arm, q[k], tcp)
        worst_rot = max(worst_rot, np.linalg.norm(rot[:, 2] - [0.0, 0.0, -1.0]),
                        np.linalg.norm(rot[:, 0] - x6))
        if seg[k] in (1, 2, 3, 4):
            a, b = corners[seg[k] - 1], corners[seg[k] % 4]
            u = (b - a) / side
            lam = (p - a) @ u
            assert -1e-9 <= lam <= side + 1e-9
            worst_dist = max(worst_dist, np.linalg.norm(p - a - lam * u))
        assert np.allclose(p, cp["p_ref"][k], rtol=0, atol=1e-12)  # p_ref is FK of q_ref
    print(f"\nCP {cp['name']}: corners within {worst_corner:.1e} m, distance to the ideal edge <= "
          f"{worst_dist:.1e} m, orientation error <= {worst_rot:.1e}")
    assert worst_dist < 1e-6
    assert worst_rot < 1e-9


def test_cp_start_posture_matches_python_ik(cp) -> None:
    q_ref = inverse_kinematics(cp["corners"][0], tool_down_rotation(cp["yaw"]), tuple(cp["tcp"]),
                               wrist_flip=cp["flip"])
    d = (cp["q_ref"][0] - q_ref + math.pi) % (2 * math.pi) - math.pi  # q4 may sit at +-pi
    assert np.max(np.abs(d)) < 1e-12
    # elbow up (q3 > beta), the wrist as asked, within the joint limits, continuous
    q = cp["q_ref"]
    assert np.all(q[:, 2] > math.atan2(0.1, 0.415))
    assert np.all(q[:, 4] < 0) if cp["flip"] else np.all(q[:, 4] > 0)
    assert np.all(q >= JOINT_LIMITS[:, 0]) and np.all(q <= JOINT_LIMITS[:, 1])
    assert np.max(np.abs(np.diff(q, axis=0))) < 1e-2


def test_cp_derivatives_consistent(cp) -> None:
    # junctions of the edge profile: edge start, end of the speed ramp, start of the braking ramp, edge end
    t_acc = cp["t_edge"] - cp["side"] / cp["v_path"]
    junctions = [T_START + i * cp["t_leg"] + u for i in range(4 * cp["laps"])
                 for u in (0.0, t_acc, cp["t_edge"] - t_acc, cp["t_edge"])]
    keep = away_from(cp["t"], junctions, H)
    errs = {hi: fd_error(cp[lo], cp[hi], H, keep) for lo, hi in zip(DERIVS[:-1], DERIVS[1:])}
    print(f"\nCP {cp['name']}: 4th-order difference mismatch relative to the peak:",
          {k: f"{v:.1e}" for k, v in errs.items()})
    assert max(errs.values()) < 2e-7
    # the tip speed is v_path during the cruise and never above it; the velocity is along the edge
    speed = np.linalg.norm(cp["v_ref"], axis=1)
    assert abs(speed.max() - cp["v_path"]) < 1e-9
    k_mid = int(round((T_START + 0.5 * cp["t_edge"]) / H))  # middle of edge P1 -> P2
    u = (cp["corners"][1] - cp["corners"][0]) / cp["side"]
    assert np.allclose(cp["v_ref"][k_mid], cp["v_path"] * u, rtol=0, atol=1e-9)
    assert fd_error(cp["p_ref"], cp["v_ref"], H, keep) < 1e-8


@pytest.mark.parametrize(
    "start, message",
    [
        ({"square_centre": [1.2, 0.0, 0.4]},
         r"corner P1 = \(1\.1, -0\.1, 0\.4\) m is out of reach: its wrist centre is 1\.035 m"),
        ({"square_centre": [0.15, 0.0, 0.7]},
         r"edge P4->P1 at 0\.014 m from P4 is refused: its wrist centre is 0\.0995 m from the joint-1 "
         r"axis \(shoulder singularity"),
        ({"square_centre": [0.0, 0.0, 0.7]}, r"joint 1 jumps .* winds around the joint-1 axis"),
        ({"square_centre": [0.65, 0.0, -0.05]},
         r"corner P1 = \(0\.55, -0\.1, -0\.05\) m is refused: \|sin q5\| = 0\.0343 < "
         r"singularity_margin = 0\.1 \(wrist singularity"),
        ({"square_centre": [0.75, 0.0, 0.6]},
         r"edge P1->P2 at 0\.153 m from P1 is refused: \|sin\(q3 - beta\)\| = 0\.0423 .* "
         r"\(elbow singularity"),
        ({"ik_back": True},
         r"corner P1 = .*: joint 2 reaches -115\.4 deg, outside its limits \[-100, 150\] deg"),
        ({"v_path": 2.0}, r"v_path \* T_acc = 0\.3 m exceeds square_side"),
        ({"square_side": 0.0}, r"square_side = 0 refused: outside its legal range \[0.0001, 10\] m"),
    ],
)
def test_cp_bad_square_refused(start: dict, message: str) -> None:
    with FMU(fmu_path("TrajectoryGenerator")) as f:
        with pytest.raises(FMUError, match=message):
            f.initialize(mode=2, **start)


# ---------------------------------------------------------------------------------------- modes 3, 4


def test_velocity_step() -> None:
    r = simulate(0.6, mode=3, step_joint=2, step_velocity=50.0)
    v = N_G[1] * 50.0
    qd, seg = r["qd_ref"], r["segment"]
    during = seg == 1
    assert list(np.unique(seg)) == [0, 1, 2]
    assert np.allclose(qd[during, 1], v, rtol=0, atol=1e-15) and np.all(qd[~during] == 0)
    assert np.all(np.delete(qd, 1, axis=1) == 0)
    assert np.allclose(r["q_ref"][-1], Q_A + np.eye(NJ)[1] * v * 0.3, rtol=0, atol=1e-12)
    assert np.all(r["q_ref"] >= JOINT_LIMITS[:, 0]) and np.all(r["q_ref"] <= JOINT_LIMITS[:, 1])
    assert fd_error(r["q_ref"], qd, H, away_from(r["t"], (0.1, 0.4), H)) < 1e-9
    with FMU(fmu_path("TrajectoryGenerator")) as f:  # a step that leaves the joint range
        with pytest.raises(FMUError, match=r"velocity step .* joint 2 reaches .* outside its limits"):
            f.initialize(mode=3, step_joint=2, step_velocity=500.0, step_duration=10.0)


def test_excitation_within_limits_and_consistent() -> None:
    h = 0.001
    r = simulate(4.3, h=h, mode=4)
    q, seg = r["q_ref"], r["segment"]
    assert list(np.unique(seg)) == [0, 1, 2]
    assert np.all(q >= JOINT_LIMITS[:, 0]) and np.all(q <= JOINT_LIMITS[:, 1])
    a, b = r["exc_a"].reshape(NJ, 5), r["exc_b"].reshape(NJ, 5)
    bound = np.abs(a).sum(1) + np.abs(b).sum(1)
    assert np.all(np.abs(q - Q_A) <= bound + 1e-15)
    assert np.max(np.abs(q - Q_A)) > 0.05  # it moves
    # starts from rest (continuously) and is periodic (period 2 s) after the fade-in
    assert all(np.all(r[d][seg == 0] == (Q_A if d == "q_ref" else 0)) for d in DERIVS)
    keep = away_from(r["t"], (0.1, 1.1), h)  # fade-in start and end
    for lo, hi in zip(DERIVS[:-1], DERIVS[1:]):
        assert fd_error(r[lo], r[hi], h, keep) < 1e-6, hi  # O((h w)^4) with h = 1 ms, w up to 2 pi 2.5 Hz
    k1 = int(round(1.2 / h))
    assert np.max(np.abs(q[k1:k1 + 1000] - q[k1 + 2000:k1 + 3000])) < 1e-12
    with FMU(fmu_path("TrajectoryGenerator")) as f:  # amplitudes beyond the joint range
        with pytest.raises(FMUError, match=r"excitation .* joint 5 reaches"):
            f.initialize(mode=4, **{"exc_a[21]": 2.5})


# ---------------------------------------------------------------------------------------- FMI details


def test_time_from_communication_point_and_start_time() -> None:
    """Outputs depend on t - t0 only: another step size or a start time of 5 s gives the same values."""
    a = simulate(0.5, h=H)
    b = simulate(0.5, h=4 * H)
    c = simulate(0.5, h=H, start_time=5.0)
    # (the snap of the default 7th-order profile jumps at the move start and end, t = 0.1 s and 0.4 s:
    # a sample there may fall on either side of the jump, so those are left out)
    def off_edges(t: np.ndarray) -> np.ndarray:
        return (np.abs(t - 0.1) > 1e-9) & (np.abs(t - 0.4) > 1e-9)

    for name in DERIVS:
        scale = np.max(np.abs(a[name]))
        assert np.max(np.abs(a[name][::4] - b[name])[off_edges(b["t"])]) <= 1e-12 * scale, name
        assert np.max(np.abs(a[name] - c[name])[off_edges(a["t"])]) <= 1e-9 * scale, name


@pytest.mark.parametrize(
    "start, message",
    [
        ({"T_move": 0.0}, r"T_move = 0 refused: outside its legal range \[0.001, 10000\] s"),
        ({"ptp_order": 8}, r"ptp_order = 8: must be 7 or 9"),
        ({"q_B[2]": math.radians(160.0)},
         r"q_B: joint 2 reaches 160 deg, outside its limits \[-100, 150\] deg"),
        ({"t_start": float("nan")}, r"t_start = nan refused: not a finite number"),
        ({"mode": 5}, r"mode = 5 refused: outside its legal range \[1, 4\]"),
        ({"step_joint": 7}, r"step_joint = 7 refused: outside its legal range \[1, 6\]"),
    ],
)
def test_bad_parameters_refused_with_message(start: dict, message: str) -> None:
    with FMU(fmu_path("TrajectoryGenerator")) as f:
        with pytest.raises(FMUError, match=message):
            f.initialize(**start)


def test_p_ref_is_the_plants_tip_point() -> None:
    """p_ref at q_A is the plant's virtual-motor tip with q0 = q_A (same tcp, same frame)."""
    with FMU(fmu_path("TrajectoryGenerator")) as tg, FMU(fmu_path("ElasticJointRobot")) as plant:
        tg.initialize()
        plant.initialize(q0=tg.get("q_ref"))
        assert np.allclose(tg.get("p_ref"), plant.get("p_motor_tip"), rtol=0, atol=1e-12)
