"""Step 1: resonances from a PRBS test, by a SISO ARX model of high order (paper §3.1, SPEC 6).

From a :class:`~.data.Log` of kind ``prbs`` (joint i driven, the others braked, at the log's own
posture ``q0``):

1. input ``u_i`` minus its holding current, output ``θ̇_Mi`` (backward difference of the encoder
   angle, as the drive computes it), both mean-free;
2. decimated by ``decimate`` (both filtered by the same zero-phase anti-alias low-pass, which
   leaves their relation unchanged) — 1 kHz by default, the band of interest being 5–200 Hz;
3. ARX ``A(q) y = B(q) u + e`` with ``na = nb = order`` (60 by default) and one sample of delay,
   by linear least squares (normal equations of the column-scaled regressor, refined once);
4. FRF ``H(e^{jωT}) = B / A`` on a fine logarithmic grid; the notches (local minima of |H|) and the
   peaks, both with a prominence of at least ``prominence_db`` on the log magnitude, between
   ``f_min`` and ``f_max`` (default a quarter of the sample rate: 250 Hz), detect the
   anti-resonances f_Z and the resonances f_P;
5. each detected frequency f is read as the natural frequency of the ARX zero (notch) or pole
   (peak) at it, in the ARX model sampled at the lowest rate of ``rates`` that still has
   ``samples_per_period`` (10) samples per period of f: the equation error of an ARX fit weighs
   the whole band up to the Nyquist frequency, so at 1 kHz the order is spent on the empty band
   above the modes and the lowest zeros come out 2–4 % low (measured on the perturbed robots);
   at 10–20 samples per period they are within 1 %. The same zero-phase decimation is used for
   every rate; a frequency whose own-rate model shows no extremum near it keeps the 1 kHz value.

Units: Hz, V, rad/s; the FRF in (rad/s)/V.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.signal as sig

from ejcosim.identification.data import IdentificationError, Log


@dataclass
class ARX:
    """An ARX model y(k) + Σ a_i y(k-i) = Σ b_i u(k-nk+1-i) … sampled at ``dt`` (s)."""

    a: np.ndarray  #: [1, a_1 … a_na]
    b: np.ndarray  #: [b_0 … b_(nb-1)] applied to u(k-nk), u(k-nk-1), …
    nk: int  #: input delay (samples)
    dt: float  #: sample time (s)
    residual_rms: float  #: RMS of the equation error
    fit: float  #: 1 - |e| / |y| (one-step-ahead)

    def roots(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous-time equivalents s = ln(z)/dt (1/s) of the zeros and poles with Im s > 0."""
        out = []
        for c in (self.b, self.a):
            z = np.roots(c).astype(complex)
            z = z[np.abs(z) > 1e-12]
            s = np.log(z) / self.dt
            out.append(s[s.imag > 0])
        return out[0], out[1]

    def frf(self, f: np.ndarray) -> np.ndarray:
        """Complex FRF at frequencies ``f`` (Hz)."""
        z = np.exp(-2j * np.pi * np.asarray(f) * self.dt)
        num = np.polyval(self.b[::-1], z) * z**self.nk
        den = np.polyval(self.a[::-1], z)
        return num / den


def _arx_rows(y: np.ndarray, u: np.ndarray, na: int, nb: int, nk: int) -> tuple[np.ndarray, np.ndarray]:
    n0 = max(na, nb + nk - 1)
    rows = len(y) - n0
    phi = np.empty((max(rows, 0), na + nb))
    for i in range(1, na + 1):
        phi[:, i - 1] = -y[n0 - i : len(y) - i]
    for i in range(nb):
        d = nk + i
        phi[:, na + i] = u[n0 - d : len(u) - d]
    return phi, y[n0:]


def _lagged_gram(a: np.ndarray, la: int, na: int, b: np.ndarray, lb: int, nb: int, n0: int) -> np.ndarray:
    """G[p, q] = Σ_{k=n0}^{N-1} a[k - la - p] b[k - lb - q] (p < na, q < nb): the Gram block of two
    sets of consecutive lags. The first row and column by dot products, the rest by the exact
    recursion along the diagonals G[p+1, q+1] = G[p, q] + a[n0-1-la-p] b[n0-1-lb-q]
    - a[N-1-la-p] b[N-1-lb-q]: O(N (na + nb)) instead of O(N na nb), and no multithreaded BLAS
    product (which a busy machine slows 10-50x)."""
    n = len(a)
    g = np.empty((na, nb))
    wa = a[n0 - la : n - la]
    g[0] = [wa @ b[n0 - lb - q : n - lb - q] for q in range(nb)]
    wb = b[n0 - lb : n - lb]
    g[:, 0] = [a[n0 - la - p : n - la - p] @ wb for p in range(na)]
    pa, qb = la + np.arange(na), lb + np.arange(nb)
    d = np.outer(a[n0 - 1 - pa], b[n0 - 1 - qb]) - np.outer(a[n - 1 - pa], b[n - 1 - qb])
    for p in range(1, na):
        g[p, 1:] = g[p - 1, :-1] + d[p - 1, :-1]
    return g


def _normal_equations(y: np.ndarray, u: np.ndarray, na: int, nb: int,
                      nk: int) -> tuple[np.ndarray, np.ndarray]:
    """Φᵀ Φ and Φᵀ y of one record's ARX regressor (:func:`_arx_rows`; columns -y(k-1) … -y(k-na),
    u(k-nk) … u(k-nk-nb+1))."""
    n0 = max(na, nb + nk - 1)
    yy = _lagged_gram(y, 1, na, y, 1, na, n0)
    yu = -_lagged_gram(y, 1, na, u, nk, nb, n0)
    uu = _lagged_gram(u, nk, nb, u, nk, nb, n0)
    gram = np.block([[yy, yu], [yu.T, uu]])
    rhs = np.concatenate([-_lagged_gram(y, 0, 1, y, 1, na, n0)[0], _lagged_gram(y, 0, 1, u, nk, nb, n0)[0]])
    return gram, rhs


def arx_fit(
    y: np.ndarray | list[np.ndarray], u: np.ndarray | list[np.ndarray], na: int, nb: int, nk: int, dt: float
) -> ARX:
    """Least-squares ARX(na, nb, nk) of output y on input u (1-D arrays of equal length, or lists
    of such records: the regressor rows of each record are stacked).

    By the normal equations of the column-scaled regressor (condition number 2e3–1e4 on the
    PRBS logs, so 1e7–1e8 squared: well within double precision) with one step of iterative
    refinement; Φᵀ Φ from the lag structure (:func:`_lagged_gram`)."""
    ys = [np.asarray(v, float) for v in (y if isinstance(y, list) else [y])]
    us = [np.asarray(v, float) for v in (u if isinstance(u, list) else [u])]
    parts = [_arx_rows(a, b, na, nb, nk) for a, b in zip(ys, us, strict=True)]
    phi = np.vstack([p[0] for p in parts])
    target = np.concatenate([p[1] for p in parts])
    if len(target) < 4 * (na + nb):
        raise IdentificationError(f"ARX({na}, {nb}): {len(target)} equations are too few")
    normal = [_normal_equations(a, b, na, nb, nk) for a, b in zip(ys, us, strict=True)]
    gram = sum(g for g, _ in normal)
    rhs = sum(r for _, r in normal)
    scale = np.sqrt(np.diag(gram))
    scale[scale == 0] = 1.0
    cho = sla.cho_factor(gram / np.outer(scale, scale))
    theta = sla.cho_solve(cho, rhs / scale) / scale
    theta += sla.cho_solve(cho, (phi.T @ (target - phi @ theta)) / scale) / scale
    e = target - phi @ theta
    return ARX(
        np.concatenate([[1.0], theta[:na]]),
        theta[na:],
        nk,
        dt,
        float(np.sqrt(np.mean(e**2))),
        float(1 - np.linalg.norm(e) / np.linalg.norm(target)),
    )


@dataclass
class FRFResult:
    """Step 1 for one joint: the ARX model, its FRF on a grid, and the frequencies read off."""

    joint: int  #: 1-based joint
    model: ARX
    freq: np.ndarray  #: grid (Hz)
    frf: np.ndarray  #: complex FRF (rad/s per V)
    f_Z: list[float] = field(default_factory=list)  #: anti-resonances (Hz, ascending)
    f_P: list[float] = field(default_factory=list)  #: resonances (Hz, ascending)
    notch: list[float] = field(default_factory=list)  #: |FRF| minima (Hz) the f_Z belong to
    peak: list[float] = field(default_factory=list)  #: |FRF| maxima (Hz) the f_P belong to
    zeta_Z: list[float] = field(default_factory=list)  #: damping ratios of the ARX zeros
    zeta_P: list[float] = field(default_factory=list)  #: damping ratios of the ARX poles
    depth_Z: list[float] = field(default_factory=list)  #: notch prominences (dB)
    height_P: list[float] = field(default_factory=list)  #: peak prominences (dB)
    coherence: tuple[np.ndarray, np.ndarray] | None = None  #: (f, γ²) of the raw data (Welch)
    q: np.ndarray | None = None  #: motor posture of the test (rad, link side n_G θ_M; the log's q0)
    rate_Z: list[float] = field(default_factory=list)  #: sample rate (Hz) each f_Z was read at
    rate_P: list[float] = field(default_factory=list)  #: sample rate (Hz) each f_P was read at


def _refine(f: np.ndarray, mag: np.ndarray, k: int) -> float:
    if 0 < k < len(f) - 1:
        a, b, c = mag[k - 1], mag[k], mag[k + 1]
        den = a - 2 * b + c
        if den != 0:
            d = 0.5 * (a - c) / den
            # log-spaced grid: interpolate in log f
            lf = np.log(f[k - 1 : k + 2])
            return float(np.exp(lf[1] + d * (lf[2] - lf[0]) / 2))
    return float(f[k])


def read_extrema(
    freq: np.ndarray, frf: np.ndarray, prominence_db: float = 3.0, f_min: float = 3.0, f_max: float = 250.0
) -> tuple[list, list, list, list]:
    """Notches and peaks of |frf| on the grid ``freq`` (Hz): (f_Z, f_P, depths dB, heights dB)."""
    db = 20 * np.log10(np.abs(frf))
    sel = (freq >= f_min) & (freq <= f_max)
    f, m = freq[sel], db[sel]
    pk, pp = sig.find_peaks(m, prominence=prominence_db)
    nt, pn = sig.find_peaks(-m, prominence=prominence_db)
    f_p = [_refine(f, m, k) for k in pk]
    f_z = [_refine(f, -m, k) for k in nt]
    return f_z, f_p, list(pn["prominences"]), list(pp["prominences"])


def modal_frequency(
    roots: np.ndarray, f_ext: float, window: float = 0.15, zeta_max: float = 0.5
) -> tuple[float, float]:
    """Natural frequency |s|/2π (Hz) and damping ratio of the lightly damped root nearest (in log
    frequency, within ±``window``) to the FRF extremum at ``f_ext``; (f_ext, NaN) if there is none."""
    f = np.abs(roots) / (2 * np.pi)
    zeta = -roots.real / np.abs(roots)
    ok = (np.abs(np.log(f / f_ext)) < np.log1p(window)) & (np.abs(zeta) < zeta_max)
    if not ok.any():
        return f_ext, float("nan")
    k = np.flatnonzero(ok)[np.argmin(np.abs(np.log(f[ok] / f_ext)))]
    return float(f[k]), float(zeta[k])


def _records(log: Log, decimate: int) -> tuple[list[np.ndarray], list[np.ndarray], float]:
    """Input (V) and output (rad/s) records of a PRBS log, decimated by ``decimate``, mean-free;
    and their sample time (s)."""
    j = int(log.meta["joint"]) - 1
    u = log["u"][:, j] - float(np.asarray(log.meta.get("u_hold", [0.0] * 6))[j])
    y = log.omega_M()[:, j]
    bounds = list(log.meta.get("segments", [0])) + [len(u)]
    us, ys = [], []
    for a, b in zip(bounds[:-1], bounds[1:]):
        uu, yy = u[a + 1 : b], y[a + 1 : b]  # a record's first velocity has no backward difference
        if decimate > 1:
            # the same zero-phase FIR anti-alias filter on both: the u -> y relation is unchanged
            uu = sig.decimate(uu, decimate, ftype="fir", zero_phase=True)
            yy = sig.decimate(yy, decimate, ftype="fir", zero_phase=True)
        us.append(uu - uu.mean())
        ys.append(yy - yy.mean())
    return us, ys, log.Ts * max(decimate, 1)


def _read_at_rate(model: ARX, f_det: list[float], notch: bool, prominence_db: float,
                  window: float = 0.1, n_grid: int = 3000) -> list[float | None]:
    """The natural frequency (Hz) of ``model``'s zero (``notch``) or pole at its FRF extremum
    nearest each detected frequency of ``f_det`` (within ±``window``); None where it has none."""
    nyq = 0.5 / model.dt
    freq = np.geomspace(1.0, 0.9 * nyq, n_grid)
    fz, fp, _, _ = read_extrema(freq, model.frf(freq), prominence_db, 1.0, 0.9 * nyq)
    ext = fz if notch else fp
    zeros, poles = model.roots()
    out: list[float | None] = []
    for f in f_det:
        near = [x for x in ext if abs(np.log(x / f)) < np.log1p(window)]
        if not near:
            out.append(None)
            continue
        x = min(near, key=lambda v: abs(np.log(v / f)))
        fm, zeta = modal_frequency(zeros if notch else poles, x)
        out.append(fm if np.isfinite(zeta) else None)
    return out


def identify_frf(
    log: Log,
    order: int = 60,
    decimate: int = 4,
    prominence_db: float = 3.0,
    f_min: float = 3.0,
    f_max: float | None = None,
    n_grid: int = 6000,
    rates: tuple[int, ...] = (8, 16),
    samples_per_period: float = 10.0,
) -> FRFResult:
    """Step 1 on one PRBS log: ARX(order, order, 1) from u_i to θ̇_Mi and the frequencies (see the
    module docstring). ``rates``: the further decimations a detected frequency may be read at
    (each ARX(order) too); () reads every frequency at ``decimate``."""
    if log.kind != "prbs":
        raise IdentificationError(f"expected a PRBS log, got kind {log.kind!r}")
    j = int(log.meta["joint"]) - 1
    us, ys, dt = _records(log, decimate)
    model = arx_fit(ys, us, order, order, 1, dt)
    nyq = 0.5 / dt
    f_grid = min(0.4 / dt, 0.9 * nyq)
    # detection up to a quarter of the sample rate (250 Hz at 1 kHz): towards 0.4 f_s the
    # decimation's anti-alias filter leaves u and θ̇_M both near zero and their ratio is noise
    # (a 397 Hz "notch" in joint 6's FRF of perturbed robot seed 2)
    f_hi = min(f_max or 0.25 / dt, f_grid)
    freq = np.geomspace(1.0, f_grid, n_grid)
    h = model.frf(freq)
    notch, peak, dz, hp = read_extrema(freq, h, prominence_db, f_min, f_hi)
    zeros, poles = model.roots()
    f_z = [modal_frequency(zeros, f) for f in notch]
    f_p = [modal_frequency(poles, f) for f in peak]
    rate_z = [1 / dt] * len(f_z)
    rate_p = [1 / dt] * len(f_p)
    # each frequency at the lowest rate with samples_per_period samples per period (module docstring)
    for d in sorted((r for r in rates if r > decimate), reverse=False):
        fs = 1 / (log.Ts * d)
        todo_z = [k for k, (fr, _) in enumerate(f_z) if fr <= fs / samples_per_period]
        todo_p = [k for k, (fr, _) in enumerate(f_p) if fr <= fs / samples_per_period]
        if not todo_z and not todo_p:
            continue
        ud, yd, dtd = _records(log, d)
        md = arx_fit(yd, ud, order, order, 1, dtd)
        for todo, found, rate, is_notch in ((todo_z, f_z, rate_z, True), (todo_p, f_p, rate_p, False)):
            # read at the extremum the detection rate found, so that the same mode is read
            got = _read_at_rate(md, [(notch if is_notch else peak)[k] for k in todo], is_notch, prominence_db)
            for k, g in zip(todo, got):
                if g is not None:
                    found[k] = (g, found[k][1])
                    rate[k] = fs
    fc, coh = sig.coherence(us[0], ys[0], fs=1 / dt, nperseg=min(len(us[0]), 1024))
    q0 = log.meta.get("q0")
    return FRFResult(
        j + 1,
        model,
        freq,
        h,
        f_Z=[m[0] for m in f_z],
        f_P=[m[0] for m in f_p],
        notch=notch,
        peak=peak,
        zeta_Z=[m[1] for m in f_z],
        zeta_P=[m[1] for m in f_p],
        depth_Z=dz,
        height_P=hp,
        coherence=(fc, coh),
        q=None if q0 is None else np.asarray(q0, float),
        rate_Z=rate_z,
        rate_P=rate_p,
    )


def nearest(found: list[float], target: float) -> float:
    """The frequency of ``found`` nearest to ``target`` (NaN if none)."""
    if not found:
        return float("nan")
    return float(min(found, key=lambda f: abs(np.log(f / target))))
