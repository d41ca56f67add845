"""A common quadratic Lyapunov function over the grid's closed-loop maps, as an LMI.

The full one-sample map has eigenvalues λ = 1 at every posture: the observer's unobservable
position drift (6 at the grid's postures, one per joint: a constant offset of the observer's
positions, its gravity torque held by a constant observer integral; the velocity-only correction
cannot see it). So no
strict common Lyapunov function exists for the full maps — for any gains: V(z) = zᵀPz with
AᵀPA − P ≺ 0 requires ρ(A) < 1. The drift does not reach the plant (it moves the observer's
positions, not its velocities, which are all TVFB and the correction use).

What is certified is therefore the deflated maps Ã_i = A_i − Π_i, Π_i the spectral projector
onto A_i's eigenvalue 1 (the drift moved to 0, every other eigenvalue kept): find P ≻ 0 with

    P − Ã_iᵀ P Ã_i ⪰ ε P_scale   for every grid posture i,

solved for a working set of postures (the worst by spectral radius and by TVFB margin) with SCS
(a first-order conic solver: the LMI in 68 states has 2346 unknowns per block; cvxpy's
canonicalisation of AᵀPA and an interior-point solver's dense KKT factorisation — Clarabel's —
each took longer than the time limit here, SCS's iterations cost one pass over the constraint
matrix), then checked at every grid posture by eigenvalues (a posture
that fails joins the working set, up to ``rounds`` times). A state scaling common to all postures
(scipy's matrix balancing of the mean map) conditions the LMI; it changes nothing proved.

Proved if found: every frozen grid posture's non-drift dynamics decay, and so does any sequence
of the deflated maps switching arbitrarily fast among the grid's maps and their convex hull
(zᵀPz decreases at every sample). Not proved: postures between grid points (refinement only),
the full maps' switching (their drift subspaces move with the posture), friction, saturation,
large motion (the linearisation about rest).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ejcosim.stability.analysis import DRIFT, Loop, discretise, matrices
from ejcosim.stability.workspace import Workspace


@dataclass
class Certificate:
    """The LMI's result."""

    found: bool  #: P found and checked at every grid posture
    status: str  #: the solver's status of the last round (or why not)
    working_set: int  #: postures in the LMI of the last round
    checked: int  #: grid postures the P was checked at
    failed: int  #: of those, where P − ÃᵀPÃ is not positive definite
    min_decrease: float  #: min over postures of λ_min(P − ÃᵀPÃ) / λ_max(P)
    drift: tuple[int, int]  #: (min, max) eigenvalues at 1 per posture
    seconds: float


def deflate(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A − Π for each map of a stack, number of eigenvalues at 1 per map)."""
    lam, v = np.linalg.eig(a)
    vi = np.linalg.inv(v)
    sel = np.abs(lam - 1.0) < DRIFT
    out = np.empty_like(a)
    for k in range(len(a)):
        s = sel[k]
        out[k] = a[k] - np.real(v[k][:, s] @ vi[k][s, :])
    return out, sel.sum(axis=1)


def _svec_basis(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices (i ≥ j, column by column) of SCS's PSD-cone vectorisation."""
    pairs = [(i, j) for j in range(n) for i in range(j, n)]
    return np.array([i for i, _ in pairs]), np.array([j for _, j in pairs])


def _svec(m: np.ndarray, ii: np.ndarray, jj: np.ndarray) -> np.ndarray:
    """SCS's svec of a (stack of) symmetric matrices: the lower triangle, off-diagonals × √2."""
    w = np.where(ii == jj, 1.0, np.sqrt(2.0))
    return m[..., ii, jj] * w


def _solve(a: np.ndarray, eps: float, time_limit: float) -> tuple[np.ndarray | None, str]:
    """The LMI over the maps ``a``: P ⪰ I, P − aᵢᵀ P aᵢ ⪰ ε I, min trace P, as an SCS cone program
    (variables: P's lower triangle; each constraint's matrix built with numpy)."""
    import scipy.sparse as sp
    import scs

    n = a.shape[-1]
    ii, jj = _svec_basis(n)
    nv = len(ii)
    basis = np.zeros((nv, n, n))  # E_k: P = Σ x_k E_k
    basis[np.arange(nv), ii, jj] = 1.0
    basis[np.arange(nv), jj, ii] = 1.0
    blocks, rhs = [-_svec(basis, ii, jj).T], [-_svec(np.eye(n), ii, jj)]
    for ai in a:
        lin = basis - np.swapaxes(ai, 0, 1)[None] @ basis @ ai[None]  # E_k − aᵀ E_k a
        blocks.append(-_svec(lin, ii, jj).T)
        rhs.append(-_svec(eps * np.eye(n), ii, jj))
    data = {"A": sp.csc_matrix(np.vstack(blocks)), "b": np.concatenate(rhs),
            "c": np.where(ii == jj, 1.0 / n, 0.0)}
    solver = scs.SCS(data, {"s": [n] * (1 + len(a))}, verbose=False, time_limit_secs=float(time_limit),
                     eps_abs=1e-7, eps_rel=1e-7, max_iters=200000)
    sol = solver.solve()
    status = str(sol["info"]["status"])
    if not status.startswith("solved"):
        return None, f"SCS: {status} after {sol['info']['solve_time'] / 1e3:.0f} s"
    p = np.zeros((n, n))
    p[ii, jj] = sol["x"]
    p[jj, ii] = sol["x"]
    return p, f"SCS: {status}"


def _decrease(p: np.ndarray, at: np.ndarray) -> np.ndarray:
    """λ_min(P − ÃᵢᵀPÃᵢ) / λ_max(P) for each map of a stack."""
    d = p[None] - np.swapaxes(at, 1, 2) @ p[None] @ at
    return np.linalg.eigvalsh(0.5 * (d + np.swapaxes(d, 1, 2)))[:, 0] / np.max(np.linalg.eigvalsh(p))


def common_lyapunov(loop: Loop, w: Workspace, start: int = 2, rounds: int = 1, eps: float = 1e-6,
                    time_limit: float = 60.0, say: Callable[[str], Any] | None = None) -> Certificate:
    """Search the certificate (module docstring) over the grid of ``w``: first the cheap
    candidates (each working-set posture's own Lyapunov-equation solution P = ÃᵀPÃ + I, and
    their mean), then the LMI (``time_limit`` s per round)."""
    import scipy.linalg as sla

    t0 = time.perf_counter()
    a = np.concatenate([matrices(loop, discretise(loop, w.grid.q[k:k + 400]))
                        for k in range(0, len(w.grid.q), 400)])
    at, ndrift = deflate(a)
    scale = sla.matrix_balance(np.mean(np.abs(at), axis=0), permute=False, separate=True)[1][0]
    scale = np.where(scale > 0, scale, 1.0)
    at = at / scale[None, :, None] * scale[None, None, :]  # D^-1 Ã D, one D for all postures
    order = [w.grid.worst("rho")]
    if "TVFB" in w.grid.margins:
        order += list(np.argsort(w.grid.margins["TVFB"])[:max(start - 1, 1)])
    work = sorted(set(int(k) for k in order))[:max(start, 1)]
    cands = [sla.solve_discrete_lyapunov(at[k].T, np.eye(at.shape[-1])) for k in work]
    cands.append(np.mean(cands, axis=0))
    best = max((_decrease(0.5 * (c + c.T), at) for c in cands), key=lambda ev: int(np.sum(ev > 0)))
    failed, min_dec = int(np.sum(best <= 0)), float(np.min(best))
    status = f"Lyapunov-equation candidates: best fails at {failed} of {len(a)} postures"
    if say:
        say(f"  certificate: {status}, {time.perf_counter() - t0:.0f} s")
    p = None
    for r in range(rounds if failed else 0):
        p, status = _solve(at[work], eps, time_limit)
        if say:
            say(f"  certificate round {r + 1}: {len(work)} postures in the LMI, {status}, "
                f"{time.perf_counter() - t0:.0f} s")
        if p is None:
            break
        ev = _decrease(p, at)
        bad = np.nonzero(ev <= 0)[0]
        failed, min_dec = len(bad), float(np.min(ev))
        if not len(bad):
            break
        work = sorted(set(work) | set(int(k) for k in bad[np.argsort(ev[bad])][:2]))
    return Certificate(failed == 0, status, len(work), len(a), failed, min_dec,
                       (int(ndrift.min()), int(ndrift.max())), time.perf_counter() - t0)


def certificate_lines(c: Certificate) -> list[str]:
    """The result and what it covers, as text."""
    head = (f"full maps: every grid posture has {c.drift[0]}-{c.drift[1]} eigenvalues at 1 (the observer's "
            "unobservable position drift), so no strict common quadratic Lyapunov function exists for them")
    if c.found:
        res = (f"deflated maps (drift removed): a common P found ({c.status}; {c.working_set} "
               f"postures in the LMI) and checked at all {c.checked} grid postures: min decrease of V per "
               f"sample {c.min_decrease:.2e} of max eig P. Proved: frozen grid postures, and arbitrary-rate "
               "switching "
               "among the deflated grid maps and their convex hull. Not proved: postures between grid points "
               "(refinement only), switching of the full maps, friction, saturation, large motion")
    else:
        res = (f"deflated maps (drift removed): NO common P found for these gains (LMI: "
               f"{c.status}; {c.working_set} postures in the LMI; {c.failed} of {c.checked} grid postures "
               "fail the best P). "
               "Frozen-posture stability rests on the eigenvalues alone; nothing is proved for a varying "
               "posture")
    return [head, res + f" ({c.seconds:.0f} s)"]
