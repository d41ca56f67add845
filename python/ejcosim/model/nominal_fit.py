"""Derivation of the physically consistent nominal TV800 parameter set (SPEC 3.2).

Run ``python -m ejcosim.model.nominal_fit`` from the checkout (about 10 s, the fit itself about
1 s; needs CasADi's IPOPT). It writes, deterministically:

* ``ssp/parameters/TV800_nominal.ssv`` — the nominal set (the plant FMU's defaults);
* ``ssp/parameters/Table1_rigid.ssv``, ``Table3_before.ssv``, ``Table3_after.ssv`` — the
  paper's own sets (:mod:`ejcosim.model.paramsets`);
* ``ssp/parameters/TV800_nominal.md`` — the report: standard parameters per link, deviations
  from the paper, frequencies, workspace checks, and why things deviate;
* ``fmu_src/robot_model/nominal_parameters_gen.h`` — C99 initialiser macros generated from
  the ``.ssv`` alone by :mod:`ejcosim.model.nominal_header` (``make generate`` runs only that,
  no fit).

The work is split in four modules: :mod:`~ejcosim.model.nominal_bodies` (the base-parameter
map, consistent bodies, the payload, the link bounds), this module (the NLP and the command),
:mod:`~ejcosim.model.nominal_workspace` (checks over the workspace) and
:mod:`~ejcosim.model.nominal_report` (the Markdown report and the ``.ssv`` notes).

Method
------
1. **Base-parameter map.** Pinocchio's joint-torque regressor ``Y(q, qd, qdd)`` (6×60: the 60
   standard parameters ``[M, MX, MY, MZ, XX, XY, YY, XZ, YZ, ZZ]`` of the 6 links, first and
   second moments about the link-frame origins) is evaluated on random states. The columns of
   the 36 base parameters in their standard slots, ``Y_b``, have rank 36, and ``K`` (36×60)
   solves ``Y = Y_b K`` by least squares, verified to 1e-10 on fresh states. ``pi = K phi``
   maps standard to base parameters (SYMORO's regrouping, derived, not typed in).
2. **Physically consistent bodies.** Each link's 4×4 pseudo-inertia
   ``J = [[Σ, m c], [m cᵀ, m]]`` (``Σ = ∫ x xᵀ dm`` about the frame origin) is parameterised by
   10 log-Cholesky numbers (Rucker & Wensing 2022): ``m = e^{2α}``, COM ``c = t``, mass
   covariance ``C = R Rᵀ + r_min² 1`` with ``R`` upper triangular, diagonal ``e^{d_i}``. Every
   value is a realisable body with margin: J positive definite, the central inertia's triangle
   inequalities hold with margin ``2 m r_min²``. A constraint ``tr C <= rms_max²`` keeps each
   body's size plausible (:data:`LINKS`). Link 6 is its own body plus the 2.5 kg payload: a
   uniform sphere of radius 42 mm (a 2.5 kg steel ball) centred on the z6 axis beyond the
   85 mm flange, its position ``z_p`` a fit variable.
3. **Frequencies.** At the identification posture the six targets are eigen-frequencies of
   the undamped linearisation (:mod:`ejcosim.model.resonances`): f_Z1, f_Z2, f_Z3, f_Z5 of the
   link system with all motors braked, f_P1 (f_P2) of the system with motor 1 (2) free. In the
   NLP each is an eigenpair ``(r, v)`` of decision variables, ``r = (f/f_paper)²``, with
   ``(K/λ_paper − r M) v = 0`` and ``vᵀ M v = 1``, started from the numerical eigenpairs; the
   independent numpy analysis (:func:`~ejcosim.model.resonances.paper_frequencies`) then
   confirms that the tracked modes are the ones the paper reads off its FRFs.
4. **Fit** (CasADi + IPOPT, two passes: base parameters only, then with the frequencies).
   Cost: squared deviations of the 21 named base parameters from Table 3 "after opt.",
   relative to their size ``max(|after|, |before|)`` (floor 0.005); first moments (the
   gravity torques, the best identified numbers) weighted 10, the six ZZ terms the paper's
   optimisation moved freely and the unattainable XXR5 weighted 0.1; the 15 products of
   inertia weakly pulled to the paper's 0; ``100 Σ (f/f_paper − 1)²``; ``log(k_G/k_G,T3)²``
   and ``log(m_M/m_M,T3)²``; a weak log-det divergence to a prior body per link (it only
   decides what the dynamics cannot see, e.g. link 1's mass). Constraints: frequencies within
   ±2.5 %, k_G and m_M within ±30 % of Table 3 "after opt.", mass, COM and size bounds.
   d_M, d_L, d_G, f_M are Table 3 "after opt.", n_G and e Table 2.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np
import scipy.linalg as sla

from ejcosim import paths
from ejcosim.model.geometry import NJ
from ejcosim.model.nominal_bodies import (
    FITTED_MOTORS,
    FREQ_BAND,
    KG_BAND,
    LINKS,
    MM_BAND,
    OPTIMISED_NAMES,
    PAYLOAD_Z,
    UNATTAINABLE_NAMES,
    FitResult,
    FitWeights,
    base_map,
    log_cholesky_body,
    payload_standard,
    posture_tensors,
    standard_from_moments,
    theta_from_body,
)
from ejcosim.model.nominal_header import nominal_ssv_path, write_header
from ejcosim.model.parameters import ALL_BASE_NAMES, BASE_NAMES, PRODUCT_NAMES
from ejcosim.model.paramsets import PlantParameters, load_paper_tables, table1_rigid, table3, write_ssv
from ejcosim.model.resonances import ID_POSTURE, PAPER_FREQUENCIES, paper_frequencies, system_matrices

# --- the fit ---------------------------------------------------------------------------------


def _targets() -> list[tuple[str, str, int]]:
    """(key, system, joint) of the six targets: system "locked" or "free" (motor ``joint``)."""
    return [("f_Z1", "locked", 0), ("f_P1", "free", 1), ("f_Z2", "locked", 0),
            ("f_P2", "free", 2), ("f_Z3", "locked", 0), ("f_Z5", "locked", 0)]


def _plant(tables: dict, pi: np.ndarray, k_g: np.ndarray, m_m: np.ndarray,
           description: str = "", notes: dict[str, str] | None = None) -> PlantParameters:
    """The nominal set: fitted pi, k_G, m_M; the rest Table 3 "after opt." and Table 2."""
    after = table3(tables, "after")
    return PlantParameters(
        name="TV800_nominal",
        pi={n: float(v) for n, v in zip(ALL_BASE_NAMES, pi)},
        n_G=after.n_G, e=after.e, m_M=tuple(float(x) for x in m_m),
        k_G=tuple(float(x) for x in k_g),
        d_M=after.d_M, d_L=after.d_L, d_G=after.d_G, f_M=after.f_M,
        description=description,
        author="ejcosim (python -m ejcosim.model.nominal_fit)",
        fileversion="1.0",
        notes=notes or {},
    )


def _eigenpair(params: PlantParameters, key: str) -> tuple[float, np.ndarray]:
    """Numerical eigenpair (ω² in 1/s², M-normalised v) of target ``key``, to start the NLP."""
    f = paper_frequencies(params)[key]
    system, joint = next((s, j) for k, s, j in _targets() if k == key)
    free = () if system == "locked" else (joint - 1,)
    mm, kk = system_matrices(params, ID_POSTURE, free)
    lam, v = sla.eigh(kk, mm)
    i = int(np.argmin(np.abs(np.sqrt(np.abs(lam)) / (2 * math.pi) - f)))
    return float(lam[i]), v[:, i]


@dataclass
class _Problem:
    """The NLP's symbolic pieces (CasADi SX), shared by both passes."""

    x: ca.SX  #: decision variables: 6 bodies (10 each), payload z_p, log k_G scales, log m_M scales
    pi: ca.SX  #: the 36 base parameters
    phi: ca.SX  #: the 60 standard parameters (payload in link 6)
    k_g: ca.SX  #: gear stiffnesses (N m/rad)
    m_mot: ca.SX  #: motor inertias (kg m²)
    bodies: ca.SX  #: (10, 6) standard parameters of the link bodies alone
    spread: ca.SX  #: size constraints tr C / rms_max² (≤ 1 each)
    terms: dict[str, ca.SX]  #: cost terms (frequencies added by pass 2)
    m_l: ca.SX  #: M_L at the identification posture
    k_link: ca.SX  #: diag(k_G) + sym(dg/dq) at the identification posture
    n_g: np.ndarray  #: gear ratios

    def system(self, kind: str, joint: int) -> tuple[ca.SX, ca.SX]:
        """(M, K) of the undamped system: ``"locked"`` (all motors braked) or ``"free"`` with
        motor ``joint`` (1-based) free, its inertia referred to the link side."""
        if kind == "locked":
            return self.m_l, self.k_link
        jj = joint - 1
        mm = ca.SX.zeros(NJ + 1, NJ + 1)
        kk = ca.SX.zeros(NJ + 1, NJ + 1)
        mm[1:, 1:] = self.m_l
        kk[1:, 1:] = self.k_link
        mm[0, 0] = self.m_mot[jj] / self.n_g[jj] ** 2
        kk[0, 0] = self.k_g[jj]
        kk[0, 1 + jj] = -self.k_g[jj]
        kk[1 + jj, 0] = -self.k_g[jj]
        return mm, kk


def _cost_terms(pi: ca.SX, tables: dict, weights: FitWeights) -> tuple[ca.SX, ca.SX]:
    """(named, products): the base-parameter deviations from Table 3 "after opt." and the pull
    of the products of inertia to 0, weighted as the module docstring says."""
    pi_ref = table3(tables, "after").pi_vector()
    pi_before = table3(tables, "before").pi_vector()
    e_named = 0
    for name in BASE_NAMES:
        i = ALL_BASE_NAMES.index(name)
        weak = name in OPTIMISED_NAMES or name in UNATTAINABLE_NAMES
        w = weights.optimised if weak else weights.named
        if name.startswith("M"):
            w = weights.first_moments
        size = max(abs(pi_ref[i]), abs(pi_before[i]), weights.floor)
        e_named += w * ((pi[i] - pi_ref[i]) / size) ** 2
    e_prod = 0
    for name in PRODUCT_NAMES:
        i = ALL_BASE_NAMES.index(name)
        e_prod += (pi[i] / weights.product_scale[int(name[-1]) - 2]) ** 2
    return e_named, e_prod


def _problem(tables: dict, weights: FitWeights) -> _Problem:
    """Decision variables, the parameters they give, the linearisation and the cost."""
    after = table3(tables, "after")
    k_ref, mm_ref = after.array("k_G"), after.array("m_M")
    kmap = base_map()
    a_t, b_t = posture_tensors(ID_POSTURE)
    theta = ca.SX.sym("theta", 10, NJ)
    z_p = ca.SX.sym("z_p")
    lk = ca.SX.sym("log_k_scale", NJ)
    # only m_M1, m_M2 enter the targets (the other motors are braked in every FRF)
    lm = ca.SX.sym("log_m_scale", len(FITTED_MOTORS))
    bodies, spread, e_prior = [], [], 0
    for j, spec in enumerate(LINKS):
        m, c, cov, sigma = log_cholesky_body(theta[:, j], spec.r_min)
        bodies.append(standard_from_moments(m, c, sigma))
        spread.append(ca.trace(cov) / spec.rms_max**2)
        m0, c0, s0 = spec.prior_mass, np.array(spec.prior_com), spec.prior_sigma
        j0 = np.block([[m0 * (s0**2 * np.eye(3) + np.outer(c0, c0)), m0 * c0[:, None]],
                       [m0 * c0[None, :], np.array([[m0]])]])
        jp = ca.vertcat(ca.horzcat(sigma, m * c), ca.horzcat((m * c).T, m))
        logdet_j = 8 * theta[0, j] + ca.log(ca.det(cov))
        e_prior += (ca.trace(ca.mtimes(ca.DM(np.linalg.inv(j0)), jp)) - logdet_j
                    + math.log(np.linalg.det(j0)) - 4)
    phi = ca.vertcat(*bodies[:-1], bodies[-1] + payload_standard(z_p))
    pi = ca.mtimes(ca.DM(kmap), phi)
    k_g = ca.DM(k_ref) * ca.exp(lk)
    m_mot = ca.vertcat(*[mm_ref[j] * (ca.exp(lm[FITTED_MOTORS.index(j)])
                                      if j in FITTED_MOTORS else 1) for j in range(NJ)])
    # linearisation at the identification posture
    m_l = ca.horzcat(*[ca.mtimes(ca.DM(a_t[j]), phi) for j in range(NJ)])
    dg = ca.horzcat(*[ca.mtimes(ca.DM(b_t[j]), phi) for j in range(NJ)])
    e_named, e_prod = _cost_terms(pi, tables, weights)
    terms = {"named": e_named, "products": weights.products * e_prod,
             "prior": weights.prior * e_prior, "k_G": weights.k_G * ca.sumsqr(lk),
             "m_M": weights.m_M * ca.sumsqr(lm)}
    return _Problem(x=ca.vertcat(ca.vec(theta), z_p, lk, lm), pi=pi, phi=phi, k_g=k_g, m_mot=m_mot,
                    bodies=ca.horzcat(*bodies), spread=ca.vertcat(*spread), terms=terms,
                    m_l=0.5 * (m_l + m_l.T), k_link=ca.diag(k_g) + 0.5 * (dg + dg.T),
                    n_g=after.array("n_G"))


def _bounds() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of the decision variables: masses, sizes, COM boxes, payload
    position, the k_G and m_M bands."""
    lo_t, hi_t = np.zeros((NJ, 10)), np.zeros((NJ, 10))
    for j, spec in enumerate(LINKS):
        lo_t[j, 0], hi_t[j, 0] = (0.5 * math.log(b) for b in spec.mass)
        lo_t[j, 1:4], hi_t[j, 1:4] = math.log(1e-4), math.log(0.6)
        lo_t[j, 4:7], hi_t[j, 4:7] = -0.6, 0.6
        lo_t[j, 7:10], hi_t[j, 7:10] = spec.com_lo, spec.com_hi
    band_k = (math.log(1 - KG_BAND), math.log(1 + KG_BAND))
    band_m = (math.log(1 - MM_BAND), math.log(1 + MM_BAND))
    nm = len(FITTED_MOTORS)
    lbx = np.concatenate([lo_t.reshape(-1), [PAYLOAD_Z[0]], [band_k[0]] * NJ, [band_m[0]] * nm])
    ubx = np.concatenate([hi_t.reshape(-1), [PAYLOAD_Z[1]], [band_k[1]] * NJ, [band_m[1]] * nm])
    return lbx, ubx


def _ipopt_options(verbose: bool) -> dict:
    """IPOPT settings of both passes."""
    return {"ipopt.print_level": 5 if verbose else 0, "print_time": False,
            "ipopt.tol": 1e-9, "ipopt.acceptable_tol": 1e-7, "ipopt.acceptable_iter": 10,
            "ipopt.max_iter": 3000, "ipopt.sb": "yes", "ipopt.mu_strategy": "adaptive"}


@dataclass
class _Eigen:
    """Pass 2's eigenpair variables of the six targets, with their equations and start."""

    x: list = field(default_factory=list)  #: (r, v) per target
    g: list = field(default_factory=list)  #: (K/λ_ref − r M) v = 0 and vᵀ M v = 1
    x0: list = field(default_factory=list)  #: numerical eigenpairs of the pass-1 set
    lb: list = field(default_factory=list)  #: bounds of x: r within the frequency band
    ub: list = field(default_factory=list)
    e_freq: ca.SX | int = 0  #: Σ (f/f_paper − 1)²
    f: dict = field(default_factory=dict)  #: key → f (Hz) as an expression of the variables


def _eigen_variables(prob: _Problem, start: PlantParameters) -> _Eigen:
    """The six frequencies as eigenpair variables, started from ``start``'s eigenpairs."""
    e = _Eigen()
    for key, kind, joint in _targets():
        mm, kk = prob.system(kind, joint)
        # r = (f/f_ref)² is the variable: the eigen-equation is then bilinear in (r, v)
        f_ref = PAPER_FREQUENCIES[key]
        lam_ref = (2 * math.pi * f_ref) ** 2
        r = ca.SX.sym(key)
        v = ca.SX.sym(f"v_{key}", mm.shape[0])
        e.x += [r, v]
        e.g += [ca.mtimes(kk / lam_ref - r * mm, v), ca.mtimes([v.T, mm, v]) - 1]
        lam0, v0 = _eigenpair(start, key)
        e.x0 += [lam0 / lam_ref, *v0]
        e.lb += [(1 - FREQ_BAND) ** 2] + [-np.inf] * mm.shape[0]
        e.ub += [(1 + FREQ_BAND) ** 2] + [np.inf] * mm.shape[0]
        e.e_freq += (ca.sqrt(r) - 1) ** 2
        e.f[key] = f_ref * ca.sqrt(r)
    return e


def fit(weights: FitWeights | None = None, tables: dict | None = None,
        verbose: bool = False) -> FitResult:
    """Fit the nominal standard parameters, k_G and m_M (see the module docstring); ``weights``
    default to :class:`FitWeights`' defaults, ``tables`` to the paper's (``tv800_params.json``)."""
    weights = weights if weights is not None else FitWeights()
    tables = tables if tables is not None else load_paper_tables(paper_tables_path())
    prob = _problem(tables, weights)
    lbx, ubx = _bounds()
    opts = _ipopt_options(verbose)
    status, iters = [], []
    nb = prob.x.shape[0]
    evaluate = ca.Function("evaluate", [prob.x], [prob.pi, prob.phi, prob.k_g, prob.m_mot, prob.bodies])

    def plant(x: np.ndarray) -> PlantParameters:
        pi_x, _, k_x, m_x, _ = (np.array(v) for v in evaluate(x[:nb]))
        return _plant(tables, pi_x.reshape(-1), k_x.reshape(-1), m_x.reshape(-1))

    # pass 1: base parameters only, k_G and m_M at Table 3
    cost1 = sum(prob.terms.values())
    nk = NJ + len(FITTED_MOTORS)
    x0 = [theta_from_body(s.prior_mass, np.array(s.prior_com), s.prior_sigma**2 * np.eye(3),
                          s.r_min) for s in LINKS]
    x0 = np.concatenate([*x0, [0.5 * sum(PAYLOAD_Z)], np.zeros(nk)])
    lb1, ub1 = lbx.copy(), ubx.copy()
    lb1[-nk:] = ub1[-nk:] = 0.0
    solver1 = ca.nlpsol("pass1", "ipopt", {"x": prob.x, "f": cost1, "g": prob.spread}, opts)
    x1 = np.array(solver1(x0=x0, lbx=lb1, ubx=ub1, lbg=0.0, ubg=1.0)["x"]).reshape(-1)
    status.append(solver1.stats()["return_status"])
    iters.append(int(solver1.stats()["iter_count"]))

    # pass 2: with the six frequencies as eigenpair variables
    eig = _eigen_variables(prob, plant(x1))
    x2 = ca.vertcat(prob.x, *eig.x)
    g2 = ca.vertcat(prob.spread, *eig.g)
    lbg2 = np.concatenate([np.zeros(NJ), np.zeros(g2.shape[0] - NJ)])
    ubg2 = np.concatenate([np.ones(NJ), np.zeros(g2.shape[0] - NJ)])
    solver2 = ca.nlpsol("pass2", "ipopt",
                        {"x": x2, "f": cost1 + weights.freq * eig.e_freq, "g": g2}, opts)
    sol = solver2(x0=np.concatenate([x1, eig.x0]), lbx=np.concatenate([lbx, eig.lb]),
                  ubx=np.concatenate([ubx, eig.ub]), lbg=lbg2, ubg=ubg2)
    status.append(solver2.stats()["return_status"])
    iters.append(int(solver2.stats()["iter_count"]))
    if not solver2.stats()["success"]:
        raise RuntimeError(f"IPOPT (pass 2) did not converge: {status[-1]}")
    xs = np.array(sol["x"]).reshape(-1)
    f_nlp = dict(zip(eig.f, np.array(ca.Function("f", [x2], [ca.vertcat(*eig.f.values())])(
        xs)).reshape(-1).tolist()))
    _, phi_s, _, _, bodies_s = (np.array(v) for v in evaluate(xs[:nb]))
    params = plant(xs)
    freqs = paper_frequencies(params)
    for key, f in freqs.items():
        if abs(f - f_nlp[key]) > 1e-6 * f:
            raise RuntimeError(f"{key}: the NLP tracked another mode ({f_nlp[key]:.4f} Hz, "
                               f"the FRF analysis reads {f:.4f} Hz)")
    terms = {**prob.terms, "frequencies": weights.freq * eig.e_freq}
    eval_terms = ca.Function("terms", [x2], list(terms.values()))
    values = {k: float(v) for k, v in zip(terms, eval_terms(xs))}
    return FitResult(std=phi_s.reshape(NJ, 10), bodies=bodies_s.T, payload_z=float(xs[10 * NJ]),
                     params=params, frequencies=freqs, nlp_frequencies=f_nlp,
                     cost=float(sol["f"]), terms=values, status=status, iterations=iters)


# --- the command -------------------------------------------------------------------------------


def paper_tables_path() -> Path:
    """``tv800_params.json`` in :func:`ejcosim.paths.reference_dir` (``docs/reference/``)."""
    return paths.reference_dir() / "tv800_params.json"


def run(write: bool = True, n_postures: int = 20000) -> tuple[FitResult, dict[str, object]]:
    """Fit, check over the workspace and (``write``) write every output file."""
    from ejcosim.model.nominal_report import nominal_set, report
    from ejcosim.model.nominal_workspace import workspace_checks

    tables = load_paper_tables(paper_tables_path())
    res = fit(tables=tables)
    after, before = table3(tables, "after"), table3(tables, "before")
    checks = workspace_checks(res.params, res.std, before, after, n_postures)
    if write:
        ssv_dir = nominal_ssv_path().parent
        ssv_dir.mkdir(parents=True, exist_ok=True)
        write_ssv(table1_rigid(tables), ssv_dir / "Table1_rigid.ssv")
        write_ssv(before, ssv_dir / "Table3_before.ssv")
        write_ssv(after, ssv_dir / "Table3_after.ssv")
        write_ssv(nominal_set(res, tables), nominal_ssv_path())
        write_header()
        (ssv_dir / "TV800_nominal.md").write_text(report(res, tables, checks), encoding="utf-8")
    return res, checks


def main(argv: list[str] | None = None) -> int:
    """Command line: fit and write every output, or (``--header-only``) only the header."""
    ap = argparse.ArgumentParser(prog="python -m ejcosim.model.nominal_fit",
                                 description="Derive the nominal TV800 parameter set.")
    ap.add_argument("--header-only", action="store_true",
                    help="only regenerate fmu_src/robot_model/nominal_parameters_gen.h from "
                         "ssp/parameters/TV800_nominal.ssv (as python -m ejcosim.model.nominal_header)")
    args = ap.parse_args(argv)
    if args.header_only:
        print(write_header())
        return 0
    res, checks = run()
    for key, f in res.frequencies.items():
        ref = PAPER_FREQUENCIES[key]
        print(f"{key}: {f:7.2f} Hz  (paper {ref:g} Hz, {100 * (f / ref - 1):+.2f} %)")
    print(f"min eig M_L over the workspace: {checks['min_eig_nominal']:.5f} kg m^2; "
          f"fastest mode {checks['f_max_Hz']:.1f} Hz")
    ssv = nominal_ssv_path()
    for path in (ssv, ssv.parent / "TV800_nominal.md", write_header()):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
