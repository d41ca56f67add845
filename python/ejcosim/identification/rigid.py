"""Step 2: the rigid-joint model's base inertial and friction parameters by linear least squares.

Model (SPEC eq. 3–5, link side, θ_L ≈ n_G θ_M below the resonances)::

    τ = n_G⁻¹ e u = M_L(q) q̈ + c_L + g_L + diag(IA) q̈ + FV q̇ + FS sgn(q̇) = W(q, q̇, q̈) θ

with the parameter vector θ (:data:`RIGID_NAMES`, 52):

* the 36 link-side base parameters of the package's model (21 Table names + 15 products of
  inertia), ZZR1 and ZZR2 *including* the motor inertias IA1, IA2 (their regressor columns are the
  same, q̈_1 and q̈_2 in rows 1 and 2: only the sums are identifiable, as in Table 1);
* IA3…IA6 = m_M/n_G² (kg m²), FV1…6 = d_L + d_M/n_G² (N m s/rad), FS1…6 = f_M/n_G (N m).

The paper's 37 parameters (:data:`PAPER_NAMES`: Table 1's 25 inertial + 12 friction) are the
same without the 15 products; :func:`identify_rigid` takes either set (leaving the products out
biases the others by whatever the products contribute: the nominal plant's XYR3 = 0.044 kg m²
is not negligible, see the report).

The regressor W is the Jacobian of the package's CasADi RNEA (:func:`ejcosim.model.symbolic.rnea`,
the expressions the FMUs' C code is generated from) with respect to the base parameters — exact,
RNEA being linear in them — and is cross-checked against pinocchio's joint-torque regressor
(:func:`pinocchio_regressor`).

Data processing (:func:`process`): q = n_G θ_M and τ = e u / n_G at the control period, both
through the same zero-phase Butterworth low-pass (``q_cutoff``, below the first resonance); q̇,
q̈ by central differences of the filtered q; the regressor of the filtered q and the filtered τ
decimated to 1 ms, both through the same second low-pass (``cutoff``), then resampled every
``resample`` s (25 ms) after dropping ``trim`` s at both ends (filter transients).
Estimation: ordinary least squares, then weighted by the residual standard deviation of each
joint (Gautier's WLS), with the parameters' standard deviations from the weighted covariance.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np
import pinocchio as pin
import scipy.signal as sig

from ejcosim.constants import GRAVITY
from ejcosim.identification.data import Log
from ejcosim.model import symbolic
from ejcosim.model.geometry import NJ
from ejcosim.model.parameters import ALL_BASE_NAMES, BASE_NAMES, PRODUCT_NAMES, standard_slot
from ejcosim.model.paramsets import PlantParameters
from ejcosim.model.pinocchio_reference import build_model

#: The 52 rigid-model parameters: 36 link base parameters (ZZR1, ZZR2 with IA1, IA2), IA3..IA6,
#: FV1..FV6, FS1..FS6.
RIGID_NAMES: tuple[str, ...] = (
    ALL_BASE_NAMES
    + tuple(f"IA{i}" for i in range(3, 7))
    + tuple(f"FV{i}" for i in range(1, 7))
    + tuple(f"FS{i}" for i in range(1, 7))
)
#: The paper's 37 (Table 1): without the products of inertia.
PAPER_NAMES: tuple[str, ...] = tuple(n for n in RIGID_NAMES if n not in PRODUCT_NAMES)
#: Units of the rigid-model parameters (for tables).
_NPI = len(ALL_BASE_NAMES)
#: Low-pass (Hz) of the deflection estimate τ_G / k_G: its slow part (gravity sag, inertia torques
#: of the excitation) matters; its fast part (stiction at the reversals) is mostly estimation error.
DEFLECTION_CUTOFF = 2.0
#: Joints (0-based) whose motor inertia IA is inside a link base parameter (ZZR1, ZZR2).
MERGED_IA = [0, 1]
#: Columns of FV1…FV6 in :data:`RIGID_NAMES`.
_FV = slice(RIGID_NAMES.index("FV1"), RIGID_NAMES.index(f"FV{NJ}") + 1)


def unit(name: str) -> str:
    if name.startswith("FV"):
        return "N m s/rad"
    if name.startswith("FS"):
        return "N m"
    if name.startswith("M"):
        return "kg m"
    return "kg m²"


@lru_cache(maxsize=2)
def regressor_function(smooth: float = 0.0) -> ca.Function:
    """CasADi ``Y(q, qd, qdd) -> W`` (6 × 52) in :data:`RIGID_NAMES` order; ``smooth`` > 0 replaces
    sgn(q̇) by tanh(q̇/smooth) (for the excitation design's gradients)."""
    x = symbolic.symbols()
    tau = symbolic.rnea(x.q, x.qd, x.qdd, x.pi, GRAVITY)
    y_link = ca.jacobian(tau, x.pi)  # exact: tau is linear in pi
    cols = [y_link]
    e = ca.SX.eye(NJ)
    ia = ca.horzcat(*[e[:, i] * x.qdd[i] for i in range(2, NJ)])
    fv = ca.horzcat(*[e[:, i] * x.qd[i] for i in range(NJ)])
    sg = (lambda v: ca.tanh(v / smooth)) if smooth > 0 else ca.sign
    fs = ca.horzcat(*[e[:, i] * sg(x.qd[i]) for i in range(NJ)])
    w = ca.densify(ca.horzcat(*cols, ia, fv, fs))
    # y_link does not depend on pi: substitute zeros so the Function has (q, qd, qdd) only
    w = ca.substitute(w, x.pi, ca.SX.zeros(_NPI))
    return ca.Function(
        "rigid_regressor", [x.q, x.qd, x.qdd], [ca.cse(w)], ["q", "qd", "qdd"], ["W"], {"cse": True}
    )


#: Samples per call of the mapped regressor (:func:`_mapped`; the last call is padded).
_CHUNK = 1024


@lru_cache(maxsize=2)
def _mapped(smooth: float) -> tuple:
    """The regressor mapped over :data:`_CHUNK` samples, as a CasADi buffer and its call: arrays
    in and out without converting DMs (which costs 3 s for a 26000-sample log), and one map
    built per process instead of one per length."""
    f = regressor_function(smooth).map(_CHUNK)
    buf, call = f.buffer()
    return buf, call


def regressor(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, names: tuple[str, ...] = RIGID_NAMES, smooth: float = 0.0
) -> np.ndarray:
    """Stacked regressor (6 N × len(names)) at N samples (arrays N × 6), rows joint-major per
    sample (sample k: rows 6k … 6k+5)."""
    n = len(q)
    nc = -(-n // _CHUNK) * _CHUNK  # padded to whole chunks (the padding's rows are dropped)
    x = np.zeros((3, nc, NJ))
    x[0, :n], x[1, :n], x[2, :n] = q, qd, qdd
    out = np.empty((nc // _CHUNK, _CHUNK * len(RIGID_NAMES), NJ))
    buf, call = _mapped(smooth)
    for c in range(nc // _CHUNK):
        args = [np.ascontiguousarray(x[i, c * _CHUNK:(c + 1) * _CHUNK]) for i in range(3)]
        for i, a in enumerate(args):  # row-major N × 6 = column-major 6 × N
            buf.set_arg(i, memoryview(a.reshape(-1)))
        buf.set_res(0, memoryview(out[c].reshape(-1)))
        call()
    # out[c] is column-major 6 × (52 chunk): sample k's 6 × 52 block at columns 52k … 52k+51
    w = out.reshape(nc, len(RIGID_NAMES), NJ)[:n].transpose(0, 2, 1).reshape(n * NJ, -1)
    idx = [RIGID_NAMES.index(nm) for nm in names]
    return w[:, idx]


def pinocchio_regressor(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, names: tuple[str, ...] = RIGID_NAMES
) -> np.ndarray:
    """The same regressor from pinocchio's joint-torque regressor (independent cross-check): the
    columns of the standard parameters in whose slots the base parameters sit, plus the motor
    inertia and friction columns."""
    model, _ = build_model()
    data = model.createData()
    rows = []
    for qk, qdk, qddk in zip(q, qd, qdd):
        y = pin.computeJointTorqueRegressor(model, data, qk, qdk, qddk)
        link = np.column_stack([y[:, 10 * lk + k] for lk, k in map(standard_slot, ALL_BASE_NAMES)])
        extra = np.zeros((NJ, len(RIGID_NAMES) - _NPI))
        for i in range(2, NJ):
            extra[i, i - 2] = qddk[i]
        for i in range(NJ):
            extra[i, 4 + i] = qdk[i]
            extra[i, 10 + i] = np.sign(qdk[i])
        rows.append(np.hstack([link, extra]))
    w = np.vstack(rows)
    return w[:, [RIGID_NAMES.index(nm) for nm in names]]


def truth(p: PlantParameters) -> dict[str, float]:
    """The rigid-model parameters a plant parameter set implies (for comparisons only)."""
    n, m = p.array("n_G"), p.array("m_M")
    out = dict(p.pi)
    out["ZZR1"] += m[0] / n[0] ** 2
    out["ZZR2"] += m[1] / n[1] ** 2
    for i in range(2, NJ):
        out[f"IA{i + 1}"] = m[i] / n[i] ** 2
    fv = p.array("d_L") + p.array("d_M") / n**2
    fs = p.array("f_M") / n
    for i in range(NJ):
        out[f"FV{i + 1}"] = fv[i]
        out[f"FS{i + 1}"] = fs[i]
    return {k: float(out[k]) for k in RIGID_NAMES}


@dataclass
class Samples:
    """Resampled rigid-model data at times t (s): link angles, velocities, accelerations (N × 6,
    rad, rad/s, rad/s²) as filtered for the regressor, link-side torques (N × 6, N m) and the
    regressor (6 N × 52, :data:`RIGID_NAMES` columns), both through the same decimation filter."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    w: np.ndarray


@dataclass(frozen=True)
class Deflection:
    """What the deflection correction of :func:`process` needs (all link side, per joint):
    gear stiffness k_G (N m/rad), motor inertia IA = m_M/n_G² (kg m²), motor viscous friction
    d_M/n_G² (N m s/rad) and Coulomb friction FS (N m) — estimates from steps 2 and 3."""

    k_G: np.ndarray
    IA: np.ndarray
    DM: np.ndarray
    FS: np.ndarray


def process(
    log: Log,
    cutoff: float = 5.0,
    resample: float = 0.025,
    trim: float = 0.5,
    t_from: float | None = None,
    q_cutoff: float = 8.0,
    inner: float = 0.001,
    order: int = 4,
    deflection: Deflection | None = None,
) -> Samples:
    """Filter, differentiate and resample an excitation log.

    q = n_G θ_M and the torque τ = e u / n_G through the same zero-phase Butterworth low-pass at
    ``q_cutoff`` Hz (below the first resonance), q differentiated by central differences; the
    regressor W(q, q̇, q̈) and τ at ``inner`` s, both through the same zero-phase decimation
    low-pass at ``cutoff`` Hz (filtering W, not q, keeps the sgn(q̇) columns consistent with the
    smoothed Coulomb steps in τ), then sampled every ``resample`` s from ``t_from`` (default: the
    end of the fade-in) to the end, ``trim`` s of filter transients dropped at both ends.

    τ passes the ``q_cutoff`` low-pass before the decimation, as q does: the command holds the
    servo's response to the gear modes and to the encoder steps up to the control rate's Nyquist
    frequency, which decimating to ``inner`` would fold into the band; and the inertia columns
    then see the same filter as the torque they explain.

    ``deflection`` (an extension of the paper's step 2, used in a second pass once step 3 has
    estimated k_G): the link angles are taken as θ_L = n_G θ_M − τ_G / k_G with the gear torque
    τ_G = τ − IA q̈ − (d_M/n_G²) q̇ − FS sgn(q̇) from the motor equation (1); the link base
    parameters' columns are evaluated at θ_L, the motor ones (IA, FV, FS) at n_G θ_M. ZZR1 and
    ZZR2 contain the motor inertias IA1, IA2, whose torque IA q̈ = IA (θ̈_L + δ̈) with δ = n_G θ_M
    − θ_L: their IA δ̈ is taken off τ in rows 1 and 2, with step 3's IA. Without the correction
    the gear deflection under the gravity and inertia torques (~1–2 mrad) biases the inertial
    parameters of joints 2 and 3 by a few per cent; without the IA δ̈ term, a soft joint 2 (a
    variant with k_G2 at 0.65 of the nominal) biases MX2 by 6 %."""
    n_g = np.asarray(log.meta["n_G"], float)
    e = np.asarray(log.meta["e"], float)
    dt = log.Ts
    q = log["theta_M"] * n_g
    tau = log["u"] * e / n_g
    b, a = sig.butter(order, q_cutoff, fs=1 / dt)
    qf = sig.filtfilt(b, a, q, axis=0)
    qd = np.gradient(qf, dt, axis=0)
    qdd = np.gradient(qd, dt, axis=0)
    m = max(int(round(inner / dt)), 1)
    k1 = np.arange(0, len(q), m)
    w = regressor(qf[k1], qd[k1], qdd[k1]).reshape(len(k1), NJ, len(RIGID_NAMES))
    tq = sig.filtfilt(b, a, tau, axis=0)
    if deflection is not None:
        d = deflection
        tau_g = tq - d.IA * qdd - d.DM * qd - d.FS * np.tanh(qd / 1e-3)
        bd, ad = sig.butter(order, DEFLECTION_CUTOFF, fs=1 / dt)
        defl = sig.filtfilt(bd, ad, tau_g, axis=0) / d.k_G
        ddefl = np.gradient(defl, dt, axis=0)
        dddefl = np.gradient(ddefl, dt, axis=0)
        ql, qld, qldd = qf - defl, qd - ddefl, qdd - dddefl
        wl = regressor(ql[k1], qld[k1], qldd[k1]).reshape(len(k1), NJ, len(RIGID_NAMES))
        w[:, :, :_NPI] = wl[:, :, :_NPI]
        # ZZR1 and ZZR2 hold the motor inertias IA1, IA2 (same columns), which the link columns
        # now apply to θ̈_L: the motors' torque IA q̈ = IA θ̈_L + IA δ̈ needs the IA δ̈ part back.
        tq[:, MERGED_IA] -= d.IA[MERGED_IA] * dddefl[:, MERGED_IA]
        # FV = d_L + d_M/n_G²: d_L acts on θ̇_L, d_M on q̇ = θ̇_L + δ̇. FV's columns at θ̇_L, and the
        # motors' (d_M/n_G²) δ̇ off τ.
        w[:, :, _FV] = wl[:, :, _FV]
        tq -= d.DM * ddefl
    b, a = sig.butter(order, cutoff, fs=1 / (m * dt))
    wf = sig.filtfilt(b, a, w, axis=0)
    tf = sig.filtfilt(b, a, tq[k1], axis=0)
    t = log.t[k1]
    if t_from is None:
        t_from = float(log.meta.get("t_start", 0.0)) + float(log.meta.get("ramp", 0.0))
    start = max(t_from, trim)
    step = max(int(round(resample / (m * dt))), 1)
    k = np.arange(int(np.ceil(start / (m * dt))), len(t) - int(round(trim / (m * dt))), step)
    return Samples(t[k], qf[k1][k], qd[k1][k], qdd[k1][k], tf[k], wf[k].reshape(len(k) * NJ, -1))


@dataclass
class RigidResult:
    """Step 2's estimate: values and standard deviations by name, and diagnostics."""

    names: tuple[str, ...]
    value: dict[str, float]
    std: dict[str, float]  #: standard deviations (from the weighted covariance)
    cond: float  #: condition number of the regressor, columns scaled to unit norm
    cond_raw: float  #: condition number of the unscaled regressor (SI units)
    residual_rms: np.ndarray  #: RMS torque residual per joint (N m)
    tau_rms: np.ndarray  #: RMS measured torque per joint (N m)
    n_samples: int
    crosscheck: float  #: max |W_casadi - W_pinocchio| / max |W| on the data
    samples: Samples | None = field(default=None, repr=False)
    predicted: np.ndarray | None = field(default=None, repr=False)  #: W θ (N × 6, N m)

    def rel_std(self, name: str) -> float:
        """Relative standard deviation |σ/θ| of a parameter."""
        v = self.value[name]
        return abs(self.std[name] / v) if v != 0 else float("inf")


def condition_number(w: np.ndarray) -> tuple[float, float]:
    """(cond of the column-normalised W, cond of W)."""
    s = np.linalg.svd(w / np.linalg.norm(w, axis=0), compute_uv=False)
    s0 = np.linalg.svd(w, compute_uv=False)
    return float(s[0] / s[-1]), float(s0[0] / s0[-1])


def identify_rigid(
    samples: Samples, names: tuple[str, ...] = RIGID_NAMES, crosscheck: bool = True, v_min: float = 0.15
) -> RigidResult:
    """Weighted linear least squares of ``names`` on the resampled data.

    ``v_min``: the equation of joint i at a sample is left out where |q̇_i| is below ``v_min``
    times its largest value (around the velocity reversals, where the Coulomb term's smoothed
    step and the motors' stiction make the sgn model wrong)."""
    w_all = samples.w[:, [RIGID_NAMES.index(nm) for nm in names]]
    y_all = samples.tau.reshape(-1)
    n = len(samples.t)
    keep = (np.abs(samples.qd) >= v_min * np.max(np.abs(samples.qd), axis=0)).reshape(-1)
    joint = np.tile(np.arange(NJ), n)[keep]
    w, y = w_all[keep], y_all[keep]
    scale = np.linalg.norm(w, axis=0)
    scale[scale == 0] = 1.0
    theta, *_ = np.linalg.lstsq(w / scale, y, rcond=None)
    theta /= scale
    res = y - w @ theta
    sigma = np.array(
        [np.sqrt(np.mean(res[joint == i] ** 2)) if np.any(joint == i) else 1.0 for i in range(NJ)]
    )
    sigma[sigma == 0] = 1.0
    wt = 1.0 / sigma[joint]
    ww = w * wt[:, None]
    yw = y * wt
    theta, *_ = np.linalg.lstsq(ww / scale, yw, rcond=None)
    theta /= scale
    rw = yw - ww @ theta
    s2 = float(rw @ rw) / max(len(yw) - len(names), 1)
    wn = ww / scale
    cov = s2 * np.linalg.inv(wn.T @ wn) / np.outer(scale, scale)
    std = np.sqrt(np.diag(cov))
    pred = (w_all @ theta).reshape(n, NJ)
    res = samples.tau - pred
    cc = float("nan")
    if crosscheck:
        k = np.linspace(0, n - 1, min(n, 60)).astype(int)
        wc = regressor(samples.q[k], samples.qd[k], samples.qdd[k], names)
        wp = pinocchio_regressor(samples.q[k], samples.qd[k], samples.qdd[k], names)
        cc = float(np.max(np.abs(wc - wp)) / np.max(np.abs(wc)))
    cond, cond_raw = condition_number(w_all)
    return RigidResult(
        names=names,
        value=dict(zip(names, map(float, theta))),
        std=dict(zip(names, map(float, std))),
        cond=cond,
        cond_raw=cond_raw,
        residual_rms=np.sqrt(np.mean(res**2, axis=0)),
        tau_rms=np.sqrt(np.mean(samples.tau**2, axis=0)),
        n_samples=n,
        crosscheck=cc,
        samples=samples,
        predicted=pred,
    )


def link_parameters(res: RigidResult) -> dict[str, float]:
    """The link base parameters (36) of the estimate (ZZR1, ZZR2 still including IA1, IA2;
    products absent from the estimate set to 0)."""
    return {n: res.value.get(n, 0.0) for n in ALL_BASE_NAMES}


__all__ = [
    "RIGID_NAMES",
    "PAPER_NAMES",
    "BASE_NAMES",
    "Samples",
    "RigidResult",
    "regressor",
    "pinocchio_regressor",
    "process",
    "identify_rigid",
    "truth",
    "condition_number",
]
