"""The sampled closed loop about rest at many postures: stability, modes, gain margins.

The one-sample map z+ = A_cl(q) z is :mod:`ejcosim.model.closed_loop`'s (the plant with its gear modes
discretised exactly over [t, t + Ts] with the command of the sample at t held — the master's
Gauss-Seidel ordering, trajectory → controller → plant —; the controller's law by the Jacobian of
:mod:`ejcosim.model.control_law`, the FMU's law: backward-difference velocity, FF-I-P servo, TVFB from the
observer's estimate at t, the joint-5 low-pass, the observer advanced by RK4). Only the plant and
observer blocks depend on the posture (through M_L(q) and ∂g_L/∂q); the controller's rows are
built once per gain set and the matrices of a batch of N postures assembled with batched numpy
(one mapped CasADi call for M_L, ∂g_L/∂q; a batched matrix exponential; batched eigenvalues).

The feedforward (rigid or elastic, τ_FF1, τ_FF2) depends on the reference only: about rest with a
constant reference it is a constant input and does not enter A_cl, whichever is chosen; likewise
Coulomb friction (left out: it only adds a constant torque while a motor moves, and sticks at
rest) and the saturation (inactive about rest).

Gain margins: the law is affine in k_TV and in k_PV, so with the gains of a loop scaled by α,
A_cl(α) = A_0 + α ΔA exactly; the margin is the smallest α > 1 at which the spectral radius
reaches 1 (a ladder 1.5, 2, 3, 5, 10, 20 brackets the first crossing, bisection refines it to
0.5 %; ``inf`` when still stable at 20). Loops: "TVFB" (all k_TV), "TVFB j" (k_TV[j] alone, for
each non-zero one), "servo" (all k_PV: the servo and the observer's correction, which share it),
"servo j".
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ejcosim.constants import GRAVITY
from ejcosim.model import closed_loop as clp
from ejcosim.model.closed_loop import MARGINAL, XP, Gains
from ejcosim.model.geometry import JOINT_LIMITS, NJ
from ejcosim.model.linear import linear_plant
from ejcosim.model.paramsets import PlantParameters
from ejcosim.stability import DEFAULT_SHAPE, GRID_JOINTS

#: The ladder that brackets a margin's first crossing, and the bisection's relative tolerance.
LADDER: tuple[float, ...] = (1.5, 2.0, 3.0, 5.0, 10.0, 20.0)
RTOL = 0.005
#: An eigenvalue this close to 1 is the observer's unobservable position drift (closed_loop).
DRIFT = 1e-6
#: The band (Hz) and link share of a link mode (as closed_loop.dominant_link_mode).
LINK_BAND = (2.0, 40.0)


@dataclass(frozen=True)
class Loop:
    """What the linearisation needs: the plant, the controller's model, the controller's gains."""

    plant: PlantParameters  #: the robot (plant FMU) parameters
    observer: PlantParameters  #: the controller's model (observer and TVFB's n_G)
    gains: Gains  #: the MotionController's gains and options
    observer_gravity: bool = True  #: the observer's link equation includes g_L

    def with_gains(self, **kw: object) -> Loop:
        """The same loop with some gains replaced (Gains field names)."""
        return replace(self, gains=Gains(**{**self.gains.__dict__, **kw}))


@dataclass(frozen=True)
class Maps:
    """The posture-dependent blocks of a batch of N postures: discretised plant and observer."""

    q: np.ndarray  #: postures (N × 6, rad)
    phi_p: np.ndarray  #: plant Φ (N × 24 × 24)
    gam_p: np.ndarray  #: plant Γ (N × 24 × 6, per V)
    phi_o: np.ndarray  #: observer Φ (N × 24 × 24)
    gam_o: np.ndarray  #: observer Γ (N × 24 × 6)


def discretise(loop: Loop, q: np.ndarray) -> Maps:
    """:class:`Maps` of ``loop`` at the postures ``q`` (N × 6 or 6, rad)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.shape[1] != NJ or not np.all(np.isfinite(q)):
        raise ValueError(f"postures must be finite N x {NJ} (rad), got shape {q.shape}")
    g = loop.gains
    ap, bp = linear_plant(loop.plant, q)
    ao, bo = linear_plant(loop.observer, q, gravity=GRAVITY if loop.observer_gravity else 0.0)
    phi_p, gam_p = clp.zoh(ap, np.broadcast_to(bp, (len(q), *bp.shape)), g.Ts)
    phi_o, gam_o = clp._rk4_map(ao, np.broadcast_to(bo, (len(q), *bo.shape)), g.Ts, g.observer_substeps)
    return Maps(q, phi_p, gam_p, phi_o, gam_o)


def matrices(loop: Loop, maps: Maps, gains: Gains | None = None) -> np.ndarray:
    """A_cl (N × NZ × NZ) at the postures of ``maps`` (gains: ``loop.gains`` unless given)."""
    g = loop.gains if gains is None else gains
    rows = clp.controller_rows(clp.gain_vector(g, loop.observer.array("n_G")))
    return clp.assemble(maps.phi_p, maps.gam_p, maps.phi_o, maps.gam_o, rows)[0]


def spectral_radius(a: np.ndarray) -> np.ndarray:
    """max |λ| of each matrix of a stack (N × n × n) → N."""
    return np.max(np.abs(np.linalg.eigvals(a)), axis=-1)


# ------------------------------------------------------------------------------ gain margins


@dataclass(frozen=True)
class Family:
    """A loop whose gains are scaled together: ``gain`` ("k_TV" or "k_PV") of ``joints`` (0-based)."""

    name: str
    gain: str
    joints: tuple[int, ...]

    def scaled(self, g: Gains, alpha: float) -> Gains:
        """``g`` with this loop's gains multiplied by ``alpha``."""
        k = np.array(getattr(g, self.gain), dtype=float)
        k[list(self.joints)] *= alpha
        return Gains(**{**g.__dict__, self.gain: k})


def families(g: Gains, per_joint: bool = True) -> list[Family]:
    """The loops of the module docstring (per joint only where the gain is non-zero)."""
    out = []
    if g.tvfb and np.any(g.k_TV != 0):
        out.append(Family("TVFB", "k_TV", tuple(range(NJ))))
    out.append(Family("servo", "k_PV", tuple(range(NJ))))
    if per_joint:
        out += [Family(f"TVFB {j + 1}", "k_TV", (j,)) for j in range(NJ) if g.tvfb and g.k_TV[j] != 0]
        out += [Family(f"servo {j + 1}", "k_PV", (j,)) for j in range(NJ) if g.k_PV[j] != 0]
    return out


def _stable(a0: np.ndarray, da: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    return spectral_radius(a0 + alpha[:, None, None] * da) < MARGINAL


def margins(loop: Loop, maps: Maps, fam: Family, upper: float = LADDER[-1],
            rtol: float = RTOL) -> np.ndarray:
    """Gain margin of loop ``fam`` at each posture (module docstring): 0 if unstable as it is,
    ``inf`` if still stable at ``upper``."""
    g = loop.gains
    a0 = matrices(loop, maps, fam.scaled(g, 0.0))
    da = matrices(loop, maps, g) - a0
    n = len(a0)
    lo, hi = np.ones(n), np.full(n, np.inf)
    ok = _stable(a0, da, np.ones(n))
    out = np.where(ok, np.nan, 0.0)
    active = np.nonzero(ok)[0]
    for step in (s for s in LADDER if s <= upper):  # the first unstable rung brackets the crossing
        if not len(active):
            break
        st = _stable(a0[active], da[active], np.full(len(active), step))
        lo[active[st]] = step
        hi[active[~st]] = step
        active = active[st]
    out[active] = np.inf
    todo = np.nonzero(np.isnan(out))[0]
    while len(todo):
        mid = np.sqrt(lo[todo] * hi[todo])
        st = _stable(a0[todo], da[todo], mid)
        lo[todo[st]] = mid[st]
        hi[todo[~st]] = mid[~st]
        todo = todo[hi[todo] / lo[todo] > 1.0 + rtol]
    done = np.isnan(out)
    out[done] = lo[done]
    return out


# ------------------------------------------------------------------------------------- modes


@dataclass
class Modes:
    """Per posture: spectral radius, its eigenvalue, the least-damped oscillatory mode, the
    least-damped link mode (all arrays of N)."""

    rho: np.ndarray  #: max |λ|
    lam: np.ndarray  #: the eigenvalue of largest modulus (complex)
    freq: np.ndarray  #: least-damped oscillatory mode: frequency (Hz)
    zeta: np.ndarray  #: … its damping ratio
    link_freq: np.ndarray  #: least-damped link mode (LINK_BAND, mostly link motion): frequency (Hz)
    link_zeta: np.ndarray  #: … its damping ratio (NaN if none)


def modes(a: np.ndarray, Ts: float, n_G: np.ndarray) -> Modes:
    """:class:`Modes` of a stack of one-sample maps (N × NZ × NZ)."""
    lam, vec = np.linalg.eig(a)
    k = np.argmax(np.abs(lam), axis=-1)
    rows = np.arange(len(lam))
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.log(lam) / Ts
        freq = np.abs(s) / (2 * np.pi)
        zeta = -s.real / np.abs(s)
    osc = (lam.imag > 1e-9) & (np.abs(lam - 1.0) > DRIFT)
    link = np.sum(np.abs(vec[:, XP.start + 12:XP.start + 18, :]) ** 2, axis=1)
    motor = np.sum(np.abs(vec[:, XP.start:XP.start + 6, :] * np.asarray(n_G)[None, :, None]) ** 2, axis=1)
    share = link / (link + motor + 1e-300)
    zo = np.where(osc, zeta, np.inf)
    i = np.argmin(zo, axis=-1)
    is_link = osc & (freq >= LINK_BAND[0]) & (freq <= LINK_BAND[1]) & (share > 0.5)
    zl = np.where(is_link, zeta, np.inf)
    il = np.argmin(zl, axis=-1)
    has = np.any(is_link, axis=-1)
    return Modes(np.abs(lam[rows, k]), lam[rows, k], freq[rows, i], zeta[rows, i],
                 np.where(has, freq[rows, il], np.nan), np.where(has, zeta[rows, il], np.nan))


# -------------------------------------------------------------------------------- postures


def grid_axes(shape: tuple[int, ...] = DEFAULT_SHAPE) -> list[np.ndarray]:
    """The grid's values (rad) per joint of :data:`GRID_JOINTS`: evenly over the joint limits;
    a joint whose range spans a full turn (joint 4) evenly over one turn."""
    if len(shape) != len(GRID_JOINTS) or min(shape) < 1:
        raise ValueError(f"grid shape: {len(GRID_JOINTS)} positive counts (joints 2..5), got {shape}")
    axes = []
    for j, n in zip(GRID_JOINTS, shape, strict=True):
        lo, hi = JOINT_LIMITS[j]
        if hi - lo >= 2 * np.pi:
            axes.append(-np.pi + 2 * np.pi * np.arange(n) / n)
        else:
            axes.append(np.linspace(lo, hi, n) if n > 1 else np.array([0.5 * (lo + hi)]))
    return axes


def grid_postures(shape: tuple[int, ...] = DEFAULT_SHAPE) -> np.ndarray:
    """The grid's postures (prod(shape) × 6, rad; q1 = q6 = 0), C order over :data:`GRID_JOINTS`."""
    mesh = np.meshgrid(*grid_axes(shape), indexing="ij")
    q = np.zeros((mesh[0].size, NJ))
    for j, m in zip(GRID_JOINTS, mesh, strict=True):
        q[:, j] = m.ravel()
    return q


# ------------------------------------------------------------------------------ the analysis


@dataclass
class Analysis:
    """Everything per posture of one batch."""

    q: np.ndarray  #: postures (N × 6, rad)
    modes: Modes
    margins: dict[str, np.ndarray] = field(default_factory=dict)  #: family name → N margins

    @property
    def stable(self) -> np.ndarray:
        """Stable at each posture (spectral radius below closed_loop.MARGINAL)."""
        return self.modes.rho < MARGINAL

    def worst(self, what: str) -> int:
        """Index of the worst posture by ``what``: "rho" (largest), "zeta", "link_zeta" (smallest),
        or a family name (smallest margin)."""
        if what == "rho":
            return int(np.argmax(self.modes.rho))
        v = self.margins[what] if what in self.margins else getattr(self.modes, what)
        return int(np.nanargmin(v))

    def select(self, idx: np.ndarray) -> Analysis:
        """The analysis of a subset of the postures."""
        m = Modes(*(getattr(self.modes, f)[idx] for f in Modes.__dataclass_fields__))
        return Analysis(self.q[idx], m, {k: v[idx] for k, v in self.margins.items()})


def concat(parts: list[Analysis]) -> Analysis:
    """One analysis of several batches (same families)."""
    m = Modes(*(np.concatenate([getattr(p.modes, f) for p in parts]) for f in Modes.__dataclass_fields__))
    keys = parts[0].margins.keys()
    return Analysis(np.concatenate([p.q for p in parts]), m,
                    {k: np.concatenate([p.margins[k] for p in parts]) for k in keys})


def analyse(loop: Loop, q: np.ndarray, fams: list[Family] | None = None, batch: int = 400) -> Analysis:
    """Modes and the margins of ``fams`` (default: :func:`families` of the loop's gains) at the
    postures ``q`` (N × 6, rad), in batches of ``batch`` postures (memory: ~40 kB per posture)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    fams = families(loop.gains) if fams is None else fams
    parts = []
    for k in range(0, len(q), batch):
        maps = discretise(loop, q[k:k + batch])
        md = modes(matrices(loop, maps), loop.gains.Ts, loop.observer.array("n_G"))
        parts.append(Analysis(maps.q, md, {f.name: margins(loop, maps, f) for f in fams}))
    return concat(parts)


# ---------------------------------------------------------------------------- refinement


@dataclass
class Refinement:
    """The worst case searched between grid points."""

    what: str  #: the figure refined (a family name or "link_zeta")
    grid_value: float  #: its worst value on the grid
    grid_q: np.ndarray  #: where (rad)
    value: float  #: the worst value found by the refinement
    q: np.ndarray  #: where (rad)
    evaluated: int  #: postures evaluated by the refinement
    neighbour_step: float  #: the largest change of the figure between neighbouring grid points


def neighbour_step(values: np.ndarray, shape: tuple[int, ...]) -> float:
    """The largest change of a figure between neighbouring grid points (finite values only)."""
    v = values.reshape(shape)
    best = 0.0
    for ax in range(v.ndim):
        if v.shape[ax] < 2:
            continue
        d = np.abs(np.diff(v, axis=ax))
        d = d[np.isfinite(d)]
        if d.size:
            best = max(best, float(d.max()))
    return best


def refine(loop: Loop, grid: Analysis, shape: tuple[int, ...], what: str, starts: int = 3,
           levels: int = 2) -> Refinement:
    """Search the worst of ``what`` between grid points: around each of the ``starts`` worst grid
    postures a local 3^4 grid over joints 2..5 at half the spacing, recentred on its worst point
    at half the spacing again for ``levels`` levels; at the final worst, joint 6 over a turn.
    The figure is minimised (a margin, a damping ratio)."""
    axes = grid_axes(shape)
    h0 = np.array([(a[1] - a[0]) if len(a) > 1 else 0.0 for a in axes])
    fam = [f for f in families(loop.gains) if f.name == what]

    def evaluate(q: np.ndarray) -> np.ndarray:
        an = analyse(loop, q, fam)
        return an.margins[what] if fam else getattr(an.modes, what)

    vals = grid.margins[what] if what in grid.margins else getattr(grid.modes, what)
    order = np.argsort(np.where(np.isfinite(vals), vals, np.inf))[:starts]
    best_v, best_q = float(vals[order[0]]), grid.q[order[0]].copy()
    n = 0
    offs = np.stack(np.meshgrid(*([np.array([-1.0, 0.0, 1.0])] * len(GRID_JOINTS)), indexing="ij"),
                    -1).reshape(-1, len(GRID_JOINTS))
    lim = JOINT_LIMITS[list(GRID_JOINTS)]
    for i in order:
        centre = grid.q[i].copy()
        h = h0.copy()
        for _ in range(levels):
            h = h / 2
            q = np.repeat(centre[None], len(offs), 0)
            q[:, list(GRID_JOINTS)] = np.clip(centre[list(GRID_JOINTS)] + offs * h, lim[:, 0], lim[:, 1])
            v = evaluate(q)
            n += len(q)
            k = int(np.nanargmin(np.where(np.isfinite(v), v, np.inf)))
            centre = q[k]
            if v[k] < best_v:
                best_v, best_q = float(v[k]), q[k].copy()
    q = np.repeat(best_q[None], 8, 0)
    q[:, 5] = -np.pi + 2 * np.pi * np.arange(8) / 8
    v = evaluate(q)
    n += len(q)
    k = int(np.nanargmin(np.where(np.isfinite(v), v, np.inf)))
    if v[k] < best_v:
        best_v, best_q = float(v[k]), q[k].copy()
    return Refinement(what, float(vals[order[0]]), grid.q[order[0]].copy(), best_v, best_q, n,
                      neighbour_step(vals, shape))

