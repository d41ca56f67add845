"""The tip as the paper measured it: the TipMonitor FMU's estimate beside the true tip.

Figures of merit (docs/tip_monitor.md): the residual vibration after each PTP move and at the end
of the CP path as the estimate reports it and as it truly is (both high-passed above the
crossover, so that the static sag, which neither sensor sees, is out of both); the estimate's
error during the moves; the noise floor with the robot at rest and the noise bound the sensor's
data-sheet figures imply. And :func:`offline_filter`, the same filter in numpy/scipy on recorded
signals, against which the FMU is checked. Units: SI inside; figures of merit in µm.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import signal
from scipy.spatial.transform import Rotation

from ejcosim.constants import ACC_BANDWIDTH, ACC_MOUNT, FLANGE_TCP, GRAVITY, STATIC_ITERATIONS
from ejcosim.formats.results import column
from ejcosim.names import EJR, TM

__all__ = ["MONITOR_OUTPUTS", "POINTS", "RESIDUAL_HP", "FilterSettings", "encoder_deflection", "highpass",
           "move_error", "move_error_bound_um", "move_error_without_deflection_model", "noise_bound_um",
           "offline_filter", "scale_error_bound_um",
           "residual_pair", "resolvable_residual_um",
           "rest_noise", "tip_metrics"]

#: The tip monitor's signals recorded beside the usual ones (and the accelerometer it reads).
MONITOR_OUTPUTS: tuple[str, ...] = (f"{TM}.p_tip_est", f"{TM}.v_tip_est", f"{TM}.p_motor_tip",
                                    f"{TM}.p_acc_est", f"{TM}.acc_bias_est", f"{EJR}.acc", f"{EJR}.p_acc")

#: Order of the zero-phase Butterworth high-pass applied to both tips before they are compared
#: (``sosfiltfilt``: the magnitude response squared).
HP_ORDER: int = 2
#: Relative agreement of the estimate's residual with the true one that "resolvable" means.
RESOLVE_TOLERANCE: float = 0.05


@dataclass(frozen=True)
class FilterSettings:
    """The TipMonitor's parameters (its variable table's defaults; SI units, rad)."""

    n_G: tuple[float, ...]  #: gear ratios (6)
    tcp: tuple[float, float, float] = FLANGE_TCP  #: tool centre point in frame 6 (m)
    acc_mount: tuple[float, float, float] = ACC_MOUNT  #: sensor origin in frame 6 (m)
    acc_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: sensor orientation in frame 6 (rad)
    acc_bandwidth: float = ACC_BANDWIDTH  #: the sensor's low-pass corner, inverted (Hz; 0: not inverted)
    gravity: float = GRAVITY  #: m/s²
    f_c: float = 0.25  #: crossover (Hz)
    filter_order: int = 3  #: 2 or 3 (3: bias estimated)
    init_at_rest: bool = True  #: bias estimate starts at the specific force minus gravity
    deflection_model: bool = True  #: the low-frequency path's posture from the model's link dynamics
    deflection_every: int = 128  #: the link dynamics' (M_L + E)⁻¹ and c_L + g_L every this many samples
    pi: tuple[float, ...] = ()  #: the 36 base parameters (robot-model order)
    k_G: tuple[float, ...] = ()  #: gear stiffnesses (N m/rad, 6)
    d_L: tuple[float, ...] = ()  #: link viscous friction (N m s/rad, 6)
    d_G: tuple[float, ...] = ()  #: gear damping (N m s/rad, 6)

    @classmethod
    def from_fmu(cls, overrides: Mapping[str, Any] | None = None, fmu_dir: Any = None) -> FilterSettings:
        """The settings of the built TipMonitor FMU (its start values), with ``overrides``."""
        from ejcosim import paths
        from ejcosim.master.fmu import parameter_defaults

        d = parameter_defaults(paths.fmu_path(TM, fmu_dir))
        over = dict(overrides or {})

        def vec(name: str, n: int) -> tuple[float, ...]:
            if name in over:
                return tuple(float(x) for x in over[name])
            return tuple(d[f"{name}[{i}]"] for i in range(1, n + 1))

        def scal(name: str) -> Any:
            return over.get(name, d[name])

        from ejcosim.model.parameters import ALL_BASE_NAMES

        return cls(vec("n_G", 6), vec("tcp", 3), vec("acc_mount", 3), vec("acc_rpy", 3),  # type: ignore[arg-type]
                   float(scal("acc_bandwidth")), float(scal("gravity")), float(scal("f_c")),
                   int(scal("filter_order")), bool(scal("init_at_rest")), bool(scal("deflection_model")),
                   int(scal("deflection_every")),
                   tuple(float(scal(name)) for name in ALL_BASE_NAMES), vec("k_G", 6), vec("d_L", 6),
                   vec("d_G", 6))




def _static_posture(qm: np.ndarray, s: FilterSettings) -> np.ndarray:
    """The deflection model's static link posture at the motor posture qm (6) rad: q = qm −
    K_G⁻¹ g_L(q), :data:`ejcosim.constants.STATIC_ITERATIONS` fixed-point iterations from qm
    (model.c, static_posture)."""
    from ejcosim.model import symbolic

    gravity = symbolic.functions()["gravity"]
    q = qm.copy()
    for _ in range(STATIC_ITERATIONS):
        q = qm - np.asarray(gravity(q, np.asarray(s.pi), s.gravity)).ravel() / np.asarray(s.k_G)
    return q


def _link_dynamics(qm: np.ndarray, h: float, s: FilterSettings) -> np.ndarray:
    """The TipMonitor's deflection model (model.c, link_step) on the virtual motor angles qm (N, 6)
    rad sampled every h s: the link posture (N, 6) rad at every sample. The link side of eq. 2 with
    the gear torque K_G (qm − q) + D_G (qm' − q'), trapezoidal with qm linear over each sample,
    (M_L + E) dv = h (K_G (qm_mid − q − h/2 v) + D_G qm' − (D_G + D_L) v − c_L − g_L),
    E = h/2 (D_G + D_L) + h²/4 K_G, q += h (v + dv/2), v += dv; (M_L + E)⁻¹ and c_L + g_L are
    evaluated every ``deflection_every`` samples at the state before the step, held between; the
    link starts at its static posture, at rest."""
    from ejcosim.model import symbolic

    dynamics = symbolic.functions()["dynamics"]
    pi, k_g, d_l, d_g = (np.asarray(x) for x in (s.pi, s.k_G, s.d_L, s.d_G))
    d = d_g + d_l
    e = 0.5 * h * d + 0.25 * h * h * k_g
    ca, cb, cv = 0.5 * k_g + d_g / h, 0.5 * k_g - d_g / h, 0.5 * h * k_g + d
    out = np.empty_like(qm)
    q, v = _static_posture(qm[0], s), np.zeros(6)
    out[0] = q
    for k in range(len(qm)):
        if k % s.deflection_every == 0:
            m, hb = dynamics(q, v, pi, s.gravity)
            b = np.linalg.solve(np.asarray(m) + np.diag(e), h * np.eye(6))
            hb = np.asarray(hb).ravel()
        if k:
            r = ca * qm[k] + cb * qm[k - 1] - k_g * q - cv * v - hb
            dv = b @ r
            q = q + (h * v + 0.5 * h * dv)
            v = v + dv
            out[k] = q
    return out


def _alternate(exact_even: np.ndarray, exact_odd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """model.c's alternating_kinematics on per-sample arrays (N, ...): the first evaluated at even
    samples (and 0), the second at odd ones (and 0), each linear in its last two evaluations at the
    other samples, X_k = (3 X_k−1 − X_k−3) / 2 (at k = 1, 2 the one last evaluated)."""
    a, b = exact_even.copy(), exact_odd.copy()
    n = len(a)
    for k in range(1, n):
        if k % 2:
            prev1, prev3 = a[k - 1], a[k - 3] if k >= 3 else a[0]
            a[k] = 1.5 * prev1 - 0.5 * prev3
        else:
            prev1, prev3 = b[k - 1], b[k - 3] if k >= 4 else b[1]
            b[k] = 1.5 * prev1 - 0.5 * prev3
    return a, b


def offline_filter(theta_M: np.ndarray, acc: np.ndarray, h: float,
                   s: FilterSettings) -> dict[str, np.ndarray]:
    """The TipMonitor's complementary filter (fmu_src/TipMonitor/model.c, the same equations) on
    recorded signals, in numpy/scipy with the model's kinematics and dynamics from CasADi.

    ``theta_M`` (N, 6) rad and ``acc`` (N, 3) m/s²: the inputs at the communication points t_k;
    ``h``: the step (s). Returns ``p_tip_est``, ``v_tip_est``, ``p_motor_tip``, ``p_acc_est``,
    ``acc_bias_est`` (N, 3 each) at the same points, row k as the FMU outputs them at t_k (row 0
    from the inputs at t_0, row k + 1 after the sample of row k).
    """
    from ejcosim.model import symbolic

    frame6 = symbolic.functions()["frame6"]
    theta_M, acc = np.asarray(theta_M, float), np.asarray(acc, float)
    n = len(theta_M)
    qm = theta_M * np.asarray(s.n_G)
    tcp, mount = np.asarray(s.tcp), np.asarray(s.acc_mount)
    r6s = Rotation.from_euler("xyz", s.acc_rpy).as_matrix()

    def poses(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        o, r = frame6.map(len(q))(q.T)
        return np.asarray(o).T, np.asarray(r).reshape(3, len(q), 3).transpose(1, 0, 2)

    def link_kin(q: np.ndarray) -> np.ndarray:  # (y, R, l) as rows of 15, as model.c's link_kinematics
        o, r = poses(q)
        return np.hstack([o + r @ mount, (r @ r6s).reshape(len(q), 9), r @ (tcp - mount)])

    def motor_tip(q: np.ndarray) -> np.ndarray:
        o, r = poses(q)
        return o + r @ tcp

    pm_now = motor_tip(qm[:1])[0]
    if s.deflection_model:
        ql = _link_dynamics(qm[:-1], h, s) if n > 1 else qm[:0]
        kin, pm = _alternate(link_kin(ql), motor_tip(qm[:-1])) if n > 1 else (np.zeros((0, 15)), qm[:0, :3])
        kin_now = link_kin(_static_posture(qm[0], s)[None])[0]
    else:
        kin, pm = link_kin(qm[:-1]), motor_tip(qm[:-1])
        kin_now = link_kin(qm[:1])[0]
    y, rs, lever = kin[:, :3], kin[:, 3:12].reshape(-1, 3, 3), kin[:, 12:]  # sample k = 0 … n − 2
    g_vec = np.array([0.0, 0.0, -s.gravity])
    rs_now = kin_now[3:12].reshape(3, 3)
    rest_pre = (acc[0] - rs_now[2, :] * s.gravity) if s.init_at_rest else np.zeros(3)
    sv = -np.expm1(-2.0 * np.pi * s.f_c * h)
    if s.filter_order == 3:
        k1, k2, g3 = sv * (3.0 - 3.0 * sv + sv * sv), (3.0 * sv * sv - 1.5 * sv**3) / h, sv**3 / (h * h)
    else:
        k1, k2, g3 = sv * (2.0 - sv), sv * sv / h, 0.0
    c_p, c_v = h * h / 6.0, h / 2.0
    names = ("p_tip_est", "v_tip_est", "p_motor_tip", "p_acc_est", "acc_bias_est")
    out = {k: np.empty((n, 3)) for k in names}
    out["p_tip_est"][0], out["v_tip_est"][0], out["p_motor_tip"][0] = kin_now[:3] + kin_now[12:], 0.0, pm_now
    out["p_acc_est"][0] = kin_now[:3]
    out["acc_bias_est"][0] = rest_pre
    if n < 2:
        return out
    rest = (acc[0] - rs[0, 2, :] * s.gravity) if s.init_at_rest else np.zeros(3)
    alpha = -np.expm1(-2.0 * np.pi * s.acc_bandwidth * h)
    f = acc.copy()  # the sensor's low-pass inverted
    if alpha > 0:
        f[1:] = acc[:-1] + (acc[1:] - acc[:-1]) * (1.0 / alpha)
    p, v, b = y[0].copy(), np.zeros(3), rest.copy()
    for k in range(n - 1):
        e = y[k] - p
        p = p + k1 * e
        v = v + k2 * e
        b = b - g3 * (rs[k].T @ e)
        j = max(k - 1, 0)
        a = rs[k] @ (f[k] - b) + g_vec
        a1 = rs[j] @ (f[j] - b) + g_vec
        p = p + h * v + c_p * (4.0 * a - a1)
        v = v + c_v * (3.0 * a - a1)
        l0, l1, l2 = lever[k], lever[max(k - 1, 0)], lever[max(k - 2, 0)]
        m0, m1, m2 = pm[k], pm[max(k - 1, 0)], pm[max(k - 2, 0)]
        out["p_acc_est"][k + 1] = p
        out["p_tip_est"][k + 1] = p + (3.0 * l0 - 3.0 * l1 + l2)
        out["v_tip_est"][k + 1] = v + (5.0 * l0 - 8.0 * l1 + 3.0 * l2) / (2.0 * h)
        out["p_motor_tip"][k + 1] = 3.0 * m0 - 3.0 * m1 + m2
        out["acc_bias_est"][k + 1] = b
    return out


def highpass(x: np.ndarray, f_hp: float, h: float) -> np.ndarray:
    """Zero-phase Butterworth high-pass (order :data:`HP_ORDER`, corner ``f_hp`` Hz, applied
    forward and backward) of x (N, ...) sampled every h s, along axis 0."""
    sos = signal.butter(HP_ORDER, f_hp, "highpass", fs=1.0 / h, output="sos")
    return signal.sosfiltfilt(sos, x, axis=0)


def _rms_um(x: np.ndarray) -> float:
    """RMS of the length of the rows of x (m) in µm."""
    return float(np.sqrt(np.mean(np.sum(np.atleast_2d(x.T).T ** 2, axis=-1))) * 1e6)


#: Corner (Hz) of the high-pass applied to both tips before their residual vibrations and their
#: difference are compared: above the crossover (so that the filter's slow convergence after each
#: change of the unseen sag is out), below the arm's first mode (8.6 Hz keeps 98.5 % of its power).
RESIDUAL_HP: float = 3.0

#: The two points compared: the sensor's own (what the filter estimates) and the tool centre point
#: (the sensor's estimate plus the lever arm by the encoder kinematics): (true signal, estimate).
POINTS: dict[str, tuple[str, str]] = {"acc": (f"{EJR}.p_acc", f"{TM}.p_acc_est"),
                                      "tip": (f"{EJR}.p_tip", f"{TM}.p_tip_est")}


def residual_pair(result: np.ndarray, windows: Sequence[tuple[float, float]], point: str = "acc",
                  f_hp: float = RESIDUAL_HP) -> list[dict[str, float]]:
    """Residual vibration in each (start, end) window (s) at ``point`` (:data:`POINTS`): the
    deviation from the window's final value, high-passed within the window, RMS of its length
    (µm) for the true point (``true_um``) and the estimate (``est_um``), their ratio and the RMS of
    their difference (``error_um``)."""
    t = result["time"]
    h = float(t[1] - t[0])
    true_name, est_name = POINTS[point]
    true, est = column(result, true_name), column(result, est_name)
    out = []
    for a, b in windows:
        sel = (t >= a) & (t <= b + 1e-9)
        tr = highpass(true[sel] - true[sel][-1], f_hp, h)
        es = highpass(est[sel] - est[sel][-1], f_hp, h)
        r_t, r_e = _rms_um(tr), _rms_um(es)
        out.append({"true_um": r_t, "est_um": r_e, "ratio": r_e / r_t if r_t > 0 else float("nan"),
                    "error_um": _rms_um(es - tr)})
    return out


def move_error(result: np.ndarray, windows: Sequence[tuple[float, float]], point: str = "acc",
               f_hp: float = RESIDUAL_HP) -> dict[str, float]:
    """The estimate's error against the true ``point`` during the moves, high-passed (the static sag
    out; the same as high-passing both): RMS and maximum of its length (µm) over the windows."""
    true_name, est_name = POINTS[point]
    return _move_error(result["time"], column(result, est_name), column(result, true_name), windows, f_hp)


def _move_error(t: np.ndarray, est: np.ndarray, true: np.ndarray, windows: Sequence[tuple[float, float]],
                f_hp: float) -> dict[str, float]:
    """:func:`move_error` of an estimate (N, 3) m against the truth (N, 3) m at the times t (s)."""
    h = float(t[1] - t[0])
    err = highpass(est - true, f_hp, h)
    sel = np.zeros_like(t, dtype=bool)
    for a, b in windows:
        sel |= (t >= a) & (t <= b + 1e-9)
    en = np.linalg.norm(err[sel], axis=1)
    return {"rms_um": float(np.sqrt(np.mean(en**2)) * 1e6), "max_um": float(en.max() * 1e6)}


def encoder_deflection(result: np.ndarray, windows: Sequence[tuple[float, float]],
                       f_hp: float = RESIDUAL_HP) -> float:
    """RMS (µm) over the windows of the high-passed difference of the virtual motor tip and the true
    tip: the dynamic deflection the encoders do not see, which the filter's low-frequency path L
    lets through with |L| ≈ n f_c / f above the crossover (docs/tip_monitor.md)."""
    t = result["time"]
    h = float(t[1] - t[0])
    d = highpass(column(result, f"{EJR}.p_motor_tip") - column(result, f"{EJR}.p_tip"), f_hp, h)
    sel = np.zeros_like(t, dtype=bool)
    for a, b in windows:
        sel |= (t >= a) & (t <= b + 1e-9)
    return _rms_um(d[sel])


def move_error_without_deflection_model(result: np.ndarray, moves: Sequence[tuple[float, float]],
                                        f_hp: float = RESIDUAL_HP) -> float:
    """The move error RMS (µm) at the sensor point that the same filter reports without its
    deflection model (the virtual motor posture n_G θ_M in the low-frequency path): the offline
    filter (:func:`offline_filter`, the FMU's defaults, ``deflection_model`` off) on the run's
    recorded encoder and accelerometer signals."""
    t = result["time"]
    s = dataclasses.replace(FilterSettings.from_fmu(), deflection_model=False)
    off = offline_filter(column(result, f"{EJR}.theta_M"), column(result, f"{EJR}.acc"),
                         float(t[1] - t[0]), s)
    return _move_error(t, off["p_acc_est"], column(result, f"{EJR}.p_acc"), moves, f_hp)["rms_um"]


def tip_metrics(result: np.ndarray, moves: Sequence[tuple[float, float]],
                dwells: Sequence[tuple[float, float]]) -> dict[str, float]:
    """The measured-tip figures of merit of one run (µm): per dwell k (1, 2, ...) and point p (acc,
    tip) ``{p}_true_um_k``, ``{p}_est_um_k``, ``{p}_ratio_k``; the move errors ``{p}_move_rms_um``,
    ``{p}_move_max_um``; the same filter's move error at the sensor without its deflection model
    ``acc_move_rms_um_no_model`` (if the encoders and accelerometer are recorded); the encoders'
    unseen deflection ``deflection_um``."""
    out: dict[str, float] = {}
    for point in POINTS:
        for k, r in enumerate(residual_pair(result, dwells, point), start=1):
            out.update({f"{point}_true_um_{k}": r["true_um"], f"{point}_est_um_{k}": r["est_um"],
                        f"{point}_ratio_{k}": r["ratio"]})
        me = move_error(result, moves, point)
        out[f"{point}_move_rms_um"], out[f"{point}_move_max_um"] = me["rms_um"], me["max_um"]
    out["deflection_um"] = encoder_deflection(result, moves)
    names = result.dtype.names or ()
    if f"{EJR}.theta_M[1]" in names and f"{EJR}.acc[1]" in names:
        out["acc_move_rms_um_no_model"] = move_error_without_deflection_model(result, moves)
    return out


def rest_noise(result: np.ndarray, t_from: float, f_hp: float = RESIDUAL_HP) -> dict[str, float]:
    """Noise floor of a run at rest from ``t_from`` (s): RMS (µm, 3-D) of the estimate minus its
    mean (``raw_um``), of the high-passed estimate (``hp_um``) and of the high-passed true point
    (``true_hp_um``, the arm's own motion), at the sensor point."""
    t = result["time"]
    h = float(t[1] - t[0])
    sel = t >= t_from
    est = column(result, f"{TM}.p_acc_est")[sel]
    true = column(result, f"{EJR}.p_acc")[sel]
    return {"raw_um": _rms_um(est - est.mean(axis=0)), "hp_um": _rms_um(highpass(est - est[-1], f_hp, h)),
            "true_hp_um": _rms_um(highpass(true - true[-1], f_hp, h))}


def noise_bound_um(noise_psd: float, f_c: float, order: int, h: float, f_hp: float = RESIDUAL_HP,
                   bandwidth: float = np.inf) -> float:
    """RMS (µm, 3-D: three axes of equal noise) of the estimate's noise, high-passed as the figures
    are: white specific-force noise of PSD ``noise_psd`` (m²/s³, one-sided) through the sensor's
    low-pass (``bandwidth`` Hz), twice integrated and weighted by the filter's high-frequency path
    H(s) = s^n / (s + w_c)^n (n = ``order``), then by the zero-phase high-pass |HP|²:
    σ² = 3 ∫ S |H|² |LP|² |HP|⁴ / (2 π f)⁴ df up to the Nyquist frequency 1/(2h)."""
    f = np.geomspace(1e-4, 0.5 / h, 200001)
    w, wc = 2 * np.pi * f, 2 * np.pi * f_c
    hh = (w**2 / (w**2 + wc**2)) ** order
    lp = 1.0 / (1.0 + (f / bandwidth) ** 2)
    _, hp = signal.freqs(*signal.butter(HP_ORDER, 2 * np.pi * f_hp, "highpass", analog=True), worN=w)
    integrand = noise_psd * hh * lp * np.abs(hp) ** 4 / w**4
    return float(np.sqrt(3 * np.trapezoid(integrand, f)) * 1e6)


def scale_error_bound_um(result: np.ndarray, windows: Sequence[tuple[float, float]], scale_error: float,
                         f_hp: float = RESIDUAL_HP) -> float:
    """The move error (µm RMS over the windows, at the sensor point, high-passed as the figures are)
    that a scale error of the accelerometer implies. The filter takes the motion above the crossover
    from the accelerometer: (1 + ε) f for the specific force f = R^T (a − g_vec). Rotated into the
    floor frame, ε f = ε (a − g_vec) for an isotropic ε: its acceleration part double-integrates to ε
    times the sensor point's motion, and H ≈ 1 above the crossover; the gravity part is constant in
    the floor frame and slow in the sensor's, where the bias state takes it. So e ≈ |ε| HP(p_acc),
    with ``scale_error`` the largest |ε_i| of the three axes (docs/tip_monitor.md)."""
    t = result["time"]
    h = float(t[1] - t[0])
    p = column(result, f"{EJR}.p_acc")
    hp = highpass(p - p[-1], f_hp, h)
    sel = np.zeros_like(t, dtype=bool)
    for a, b in windows:
        sel |= (t >= a) & (t <= b + 1e-9)
    return abs(scale_error) * _rms_um(hp[sel])


def move_error_bound_um(scale_um: float, noise_um: float) -> float:
    """The move error (µm RMS) the sensor's error budget implies: its scale error's share
    (:func:`scale_error_bound_um`) and its noise's (:func:`noise_bound_um`), independent, in
    quadrature. The bias is estimated (order 3) and quantisation is far below the noise."""
    return float(np.hypot(scale_um, noise_um))


def resolvable_residual_um(noise_um: float, tolerance: float = RESOLVE_TOLERANCE) -> float:
    """Smallest residual (µm RMS) the estimate reports within ``tolerance`` when noise of RMS
    ``noise_um``, uncorrelated with it, adds to it: sqrt(r² + σ²) ≤ (1 + tol) r, so
    r ≥ σ / sqrt((1 + tol)² − 1) (3.1 σ at 5 %)."""
    return float(noise_um / np.sqrt((1 + tolerance) ** 2 - 1))


def _pct(ratio: float) -> str:
    """A ratio estimate / true as a signed percentage (as a factor beyond 10: the floor, not the
    residual, is measured there)."""
    return f"{ratio:.0f}× (floor)" if ratio > 10 else f"{100 * (ratio - 1):+.1f} %"


def _table(lines: list[str], title: str, runs: Mapping[str, Mapping[str, float]], dwells: int) -> None:
    """One group of runs: residuals at the sensor and the tool centre point, true vs estimate."""
    lines.extend([f"### {title}", "",
                  "| case | residual at the sensor: true / estimate (µm) | estimate − true | "
                  "at the tool centre point: true / estimate (µm) | move error sensor / tcp RMS (µm) | "
                  "move error at the sensor without the deflection model (µm) | "
                  "encoders' unseen deflection (µm) |", "|---|---|---|---|---|---|---|"])
    for label, m in runs.items():
        ks = range(1, dwells + 1)
        acc = "; ".join(f"{m[f'acc_true_um_{k}']:.3g} / {m[f'acc_est_um_{k}']:.3g}" for k in ks)
        pct = "; ".join(_pct(m[f"acc_ratio_{k}"]) for k in ks)
        tip = "; ".join(f"{m[f'tip_true_um_{k}']:.3g} / {m[f'tip_est_um_{k}']:.3g}" for k in ks)
        no_model = f"{m['acc_move_rms_um_no_model']:.1f}" if "acc_move_rms_um_no_model" in m else "–"
        lines.append(f"| {label} | {acc} | {pct} | {tip} | {m['acc_move_rms_um']:.1f} / "
                     f"{m['tip_move_rms_um']:.1f} | {no_model} | {m['deflection_um']:.0f} |")
    lines.append("")


def tip_markdown(s: Mapping[str, Any]) -> list[str]:
    """The measured-tip section of summary.md from the experiments' summary (the monitored runs'
    metrics under ``ptp``, ``cp``, ``elastic_ptp``, ``elastic_cp`` and the noise floor
    ``tip_noise``); empty if none of them was run with the monitor."""
    groups = [(k, t, n) for k, t, n in (
        ("ptp", "PTP, rigid FF, Table 2 gains (residual after move 1; move 2)", 2),
        ("elastic_ptp", "PTP, rigid and elastic FF, 17-bit encoder (after move 1; move 2)", 2),
        ("cp", "CP square, rigid FF (residual at P1 after the path)", 1),
        ("elastic_cp", "CP square, rigid and elastic FF (residual at P1)", 1))
        if k in s and any("acc_true_um_1" in m for m in s[k].values())]
    if not groups and "tip_noise" not in s:
        return []
    lines = ["## The measured tip: encoders + accelerometer, complementary filter (TipMonitor)", "",
             f"Residual vibration as the estimate reports it beside the true one: RMS over each dwell of "
             f"the deviation from the dwell's final value, high-passed at {RESIDUAL_HP:g} Hz (order "
             f"{HP_ORDER}, zero phase) in both; at the sensor's own point (what the filter measures) "
             "and at the tool centre point (the estimate plus the lever arm by the link kinematics: "
             "the link's vibration times the 59 mm lever is seen by neither sensor). Move error: "
             "RMS of the high-passed estimate minus the high-passed truth during the moves, with the "
             "filter's model-based gear deflection in its low-frequency path and (the offline filter on "
             "the same signals) without it. Default "
             "sensor (ADXL355: noise, bias, scale error, 1 kHz low-pass, 20-bit ADC) and filter "
             "(docs/tip_monitor.md).", ""]
    for key, title, n in groups:
        _table(lines, title, s[key], n)
    if "ptp" in s and all(f"acc_ratio_{k}" in s["ptp"].get(c, {}) for c in ("FF + TVFB", "FF only")
                          for k in (1, 2)):
        worst = max(abs(s["ptp"][c][f"acc_ratio_{k}"] - 1) for c in ("FF + TVFB", "FF only") for k in (1, 2))
        lines.extend([f"Rigid FF with and without TVFB: the estimate's residual is within "
                      f"{100 * worst:.1f} % of the true one at the sensor (acceptance: 5 %).", ""])
    quiet = s.get("elastic_ptp", {}).get("elastic FF + TVFB", {})
    if "acc_est_um_1" in quiet:
        floor = [quiet[f"acc_est_um_{k}"] for k in (1, 2)]
        lines.extend([f"Measurement floor after a move: with the elastic FF (true residual "
                      f"{quiet['acc_true_um_1']:.2g} / {quiet['acc_true_um_2']:.2g} µm) the estimate reports "
                      f"{floor[0]:.1f} / {floor[1]:.1f} µm after move 1 / 2: the filter's return after the "
                      "change of the deflection, what its model does not see of it, and noise "
                      "(docs/tip_monitor.md: with the link angles in its place, 2 µm). So the "
                      "smallest residual resolved to 5 % right after a move is "
                      f"{resolvable_residual_um(floor[0]):.0f} / {resolvable_residual_um(floor[1]):.0f} µm "
                      "RMS; a 0.025 µm residual is three orders of magnitude below what this "
                      "instrument can see.", ""])
    if "tip_noise" in s:
        z = s["tip_noise"]
        lines.extend([f"At rest (servo on, reference still; crossover {z['f_c']:g} Hz): the estimate's "
                      f"RMS is {z['raw_um']:.1f} µm, {z['hp_um']:.2f} µm high-passed at {z['f_hp']:g} Hz "
                      f"(the arm itself: {z['true_hp_um']:.2g} µm); the bound the data-sheet noise "
                      f"implies for the latter is {z['bound_um']:.2f} µm "
                      "(σ² = 3 ∫ S |H|² |LP|² |HP|⁴ / (2πf)⁴ df, docs/tip_monitor.md). The smallest "
                      f"residual the default sensor resolves to 5 %: {z['resolvable_um']:.1f} µm RMS "
                      "(σ / √(1.05² − 1)).", ""])
    return lines
