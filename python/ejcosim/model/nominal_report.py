"""The derivation report ``ssp/parameters/TV800_nominal.md`` and the provenance notes of
``TV800_nominal.ssv`` (SPEC 3.2): formatting only; every number comes from the fit
(:mod:`ejcosim.model.nominal_fit`) and the checks (:mod:`ejcosim.model.nominal_workspace`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ejcosim.constants import FLANGE_TCP
from ejcosim.model.geometry import NJ
from ejcosim.model.nominal_bodies import (
    FITTED_MOTORS,
    FREQ_BAND,
    KG_BAND,
    LINKS,
    MM_BAND,
    OPTIMISED_NAMES,
    PAYLOAD_MASS,
    PAYLOAD_RADIUS,
    PAYLOAD_Z,
    UNATTAINABLE_NAMES,
    FitResult,
    FitWeights,
    spatial_check,
)
from ejcosim.model.parameters import ALL_BASE_NAMES, BASE_NAMES, PRODUCT_NAMES
from ejcosim.model.paramsets import PlantParameters, table1_rigid, table3
from ejcosim.model.resonances import ID_POSTURE, PAPER_FREQUENCIES, joint_frf, paper_frequencies

__all__ = ["active_bounds", "nominal_set", "report"]


@dataclass(frozen=True)
class _Sets:
    """The parameter sets every report section compares: the paper's and the nominal one."""

    after: PlantParameters  #: Table 3 "after opt."
    before: PlantParameters  #: Table 3 "before opt."
    t1: PlantParameters  #: Table 1 (rigid model)
    p: PlantParameters  #: the nominal set
    tables: dict  #: the paper's tables


def _dev(a: float, b: float) -> str:
    return "—" if b == 0 else f"{100 * (a - b) / abs(b):+.1f} %"


def _g(x: float, digits: int = 4) -> str:
    return f"{x:.{digits}g}"


def active_bounds(res: FitResult, tables: dict, rtol: float = 1e-4) -> list[str]:
    """The plausibility bounds the solution sits on (mass, COM box, size, payload, bands)."""
    after = table3(tables, "after")
    out = []

    def at(x: float, lo: float, hi: float) -> str | None:
        tol = rtol * max(abs(lo), abs(hi), 1e-3)
        return "lower" if abs(x - lo) <= tol else "upper" if abs(x - hi) <= tol else None

    for j, spec in enumerate(LINKS):
        c = spatial_check(res.bodies[j])
        if side := at(c["mass"], *spec.mass):
            out.append(f"link {j + 1} mass ({side}, {c['mass']:.3g} kg)")
        for a, axis in enumerate("xyz"):
            x = c["c" + axis]
            if side := at(x, spec.com_lo[a], spec.com_hi[a]):
                out.append(f"link {j + 1} COM {axis} ({side}, {x:.3g} m)")
        m = res.bodies[j][0]
        i_o = res.bodies[j][4:10]
        tr_sigma = 0.5 * (i_o[0] + i_o[2] + i_o[5])  # tr Σ = (XX + YY + ZZ)/2
        rms = math.sqrt(max(tr_sigma / m - float(np.dot(res.bodies[j][1:4], res.bodies[j][1:4]))
                            / m**2, 0.0))
        if at(rms, 0.0, spec.rms_max) == "upper":
            out.append(f"link {j + 1} size (rms {rms:.3g} m)")
    if side := at(res.payload_z, *PAYLOAD_Z):
        out.append(f"payload position ({side}, z6 = {res.payload_z:.3g} m)")
    for f, band, joints in (("k_G", KG_BAND, range(NJ)), ("m_M", MM_BAND, FITTED_MOTORS)):
        for i in joints:
            r = res.params.array(f)[i] / after.array(f)[i]
            if side := at(r, 1 - band, 1 + band):
                out.append(f"{f}[{i + 1}] ({side} band, {r - 1:+.0%})")
    for k, f in res.frequencies.items():
        ref = PAPER_FREQUENCIES[k]
        if side := at(f / ref, 1 - FREQ_BAND, 1 + FREQ_BAND):
            out.append(f"{k} ({side} band)")
    return out


def nominal_set(res: FitResult, tables: dict) -> PlantParameters:
    """The nominal set with its description and per-parameter provenance notes for the SSV."""
    after, before = table3(tables, "after"), table3(tables, "before")
    p = res.params
    notes: dict[str, str] = {}
    for n in ALL_BASE_NAMES:
        notes[n] = (f"base parameter; Table 3 after {after.pi[n]:g}, before {before.pi[n]:g}"
                    if n in BASE_NAMES else "base product of inertia (paper: 0)")
    for f in ("m_M", "k_G"):
        for i, (x, y) in enumerate(zip(p.array(f), after.array(f)), start=1):
            notes[f"{f}[{i}]"] = f"fitted; Table 3 after {y:g} ({_dev(x, y)})"
    for f in ("d_M", "d_L", "d_G", "f_M"):
        for i in range(1, NJ + 1):
            notes[f"{f}[{i}]"] = "Table 3 after opt."
    for f in ("n_G", "e"):
        for i in range(1, NJ + 1):
            notes[f"{f}[{i}]"] = "Table 2"
    fr = ", ".join(f"{k} {v:.2f} Hz" for k, v in res.frequencies.items())
    desc = (
        "Physically consistent nominal TV800 set (SPEC 3.2), derived by "
        "python -m ejcosim.model.nominal_fit: link bodies with positive definite pseudo-inertia "
        "(2.5 kg payload on link 6), base parameters as close as the physics allows to Table 3 "
        "'after opt.', small-signal resonances at q = [0, 90, 0, 0, 0, 0] deg: " + fr + " (paper "
        "14, 22, 11, 19, 32, 55 Hz). k_G and m_M fitted within +-30 % of Table 3 'after opt.'; "
        "d_M, d_L, d_G, f_M Table 3 'after opt.'; n_G, e Table 2. See TV800_nominal.md."
    )
    return PlantParameters(
        name="TV800_nominal", pi=p.pi, n_G=p.n_G, e=p.e, m_M=p.m_M, k_G=p.k_G, d_M=p.d_M,
        d_L=p.d_L, d_G=p.d_G, f_M=p.f_M, description=desc, author=p.author,
        fileversion="1.0", notes=notes,
    )


def report(res: FitResult, tables: dict, checks: dict[str, object]) -> str:
    """The Markdown report ``TV800_nominal.md`` (every number computed by the fit and checks)."""
    out: list[str] = []
    w = out.append
    w("# TV800 nominal parameter set — derivation report")
    w("")
    w("Generated by `python -m ejcosim.model.nominal_fit` (do not edit; rerun the script). "
      "The set itself is `TV800_nominal.ssv`; the plant FMU's compiled defaults "
      "`fmu_src/robot_model/nominal_parameters_gen.h` are generated from that file. "
      "Method: see the docstring of `python/ejcosim/model/nominal_fit.py` (pinocchio regressor "
      "for the base-parameter map, log-Cholesky physically consistent bodies, CasADi + IPOPT).")
    w("")
    w(f"IPOPT: {', '.join(res.status)} ({' + '.join(map(str, res.iterations))} iterations), "
      f"cost {res.cost:.4f} = " + " + ".join(f"{v:.4f} ({k})" for k, v in res.terms.items())
      + ".")
    w("")
    sets = _Sets(after=table3(tables, "after"), before=table3(tables, "before"), t1=table1_rigid(tables),
                 p=res.params, tables=tables)
    for section in (_resonances, _base_parameters, _joint_parameters, _link_bodies, _workspace,
                    _deviations):
        section(w, res, checks, sets)
    return "\n".join(out)


def _resonances(w: Callable[[str], None], res: FitResult, checks: dict[str, object],
                sets: _Sets) -> None:
    """Section 1: the six frequencies against the paper and all visible ones per joint."""
    w("## 1. Resonances at the identification posture q = [0, 90, 0, 0, 0, 0]°")
    w("")
    w("FRF u_i → dθ_Mi with the other motors braked, undamped linearisation (links at the "
      "undeflected posture; the static sag, ~1e-3 rad, is ignored). f_Z = anti-resonance, "
      "f_P = resonance (`ejcosim.model.resonances.paper_frequencies`).")
    w("")
    f_b = paper_frequencies(sets.before)
    f_a = paper_frequencies(sets.after, allow_indefinite=True)
    w("| | paper (measured) | nominal | deviation | Table 3 before | Table 3 after ¹ |")
    w("|---|---:|---:|---:|---:|---:|")
    for k, ref in PAPER_FREQUENCIES.items():
        fa = "—" if math.isnan(f_a[k]) else f"{f_a[k]:.2f}"
        w(f"| {k} | {ref:g} Hz | {res.frequencies[k]:.2f} Hz | {_dev(res.frequencies[k], ref)} "
          f"| {f_b[k]:.2f} | {fa} |")
    w("")
    f_unstable = min(joint_frf(sets.after, ID_POSTURE, 1, allow_indefinite=True).zeros)
    w("¹ Table 3 after is not physically consistent: M_L is indefinite at this posture, "
      f"the linearisation has an unstable real mode (reported as {f_unstable:.1f} Hz, i.e. "
      f"λ ≈ +{-2 * math.pi * f_unstable:.0f} 1/s), and its third in-plane locked mode is that "
      "unstable one (f_Z5 missing).")
    w("")
    w("All visible anti-resonances and resonances of the nominal set per joint (Hz; "
      "pole–zero dipoles closer than 1 % dropped, the quasi-rigid pole p_0 in brackets):")
    w("")
    w("| joint | f_Z | f_P | p_0 |")
    w("|---|---|---|---:|")
    for j in range(1, NJ + 1):
        frf = joint_frf(sets.p, ID_POSTURE, j)
        w(f"| {j} | {', '.join(f'{x:.2f}' for x in frf.f_Z)} | "
          f"{', '.join(f'{x:.2f}' for x in frf.f_P)} | ({frf.rigid:.3f}) |")
    w("")
    w("As in the paper's Fig. 4, the FRFs of joints 3 and 5 show f_Z2 again, joint 5's also "
      "f_Z3: the anti-resonances are the modes of the link system with every motor braked, "
      "common to all joints.")
    w("")


def _base_parameters(w: Callable[[str], None], res: FitResult, checks: dict[str, object],
                     sets: _Sets) -> None:
    """Section 2: the base parameters against Table 3, with their cost weights."""
    w("## 2. Base parameters (M_L, link side) vs the paper")
    w("")
    w("| name | nominal | Table 3 after | dev. | Table 3 before | dev. | weight |")
    w("|---|---:|---:|---:|---:|---:|---|")
    wts = FitWeights()
    for n in ALL_BASE_NAMES:
        if n in PRODUCT_NAMES:
            kind = "product (weak pull to 0)"
        elif n in OPTIMISED_NAMES:
            kind = f"{wts.optimised:g} (optimised ZZ)"
        elif n in UNATTAINABLE_NAMES:
            kind = f"{wts.optimised:g} (unattainable)"
        elif n.startswith("M"):
            kind = f"{wts.first_moments:g} (first moment)"
        else:
            kind = f"{wts.named:g}"
        unit = "kg m" if n.startswith("M") else "kg m²"
        x, xa, xb = sets.p.pi[n], sets.after.pi[n], sets.before.pi[n]
        w(f"| {n} ({unit}) | {x:.5g} | {xa:.5g} | {_dev(x, xa)} | {xb:.5g} | {_dev(x, xb)} | {kind} |")
    w("")
    w("Table 1 (rigid model) differs from Table 3 'before' only in ZZR1, ZZR2, which include "
      f"IA1, IA2: nominal ZZR1 + m_M1/n_G1² = "
      f"{sets.p.pi['ZZR1'] + sets.p.array('m_M')[0] / sets.p.array('n_G')[0] ** 2:.3f} (Table 1 "
      f"{sets.t1.pi['ZZR1']:g}), ZZR2 + m_M2/n_G2² = "
      f"{sets.p.pi['ZZR2'] + sets.p.array('m_M')[1] / sets.p.array('n_G')[1] ** 2:.3f} (Table 1 "
      f"{sets.t1.pi['ZZR2']:g}).")
    w("")


def _joint_parameters(w: Callable[[str], None], res: FitResult, checks: dict[str, object],
                      sets: _Sets) -> None:
    """Section 3: k_G and m_M against Table 3."""
    w("## 3. Joint parameters")
    w("")
    w("| joint | k_G (N m/rad) | Table 3 after | dev. | Table 3 before | m_M (kg m²) "
      "| Table 3 after | dev. |")
    w("|---|---:|---:|---:|---:|---:|---:|---:|")
    for i in range(NJ):
        k, ka, kb = sets.p.array("k_G")[i], sets.after.array("k_G")[i], sets.before.array("k_G")[i]
        m, ma = sets.p.array("m_M")[i], sets.after.array("m_M")[i]
        w(f"| {i + 1} | {k:.5g} | {ka:g} | {_dev(k, ka)} | {kb:g} | {m:.4g} | {ma:g} "
          f"| {_dev(m, ma)} |")
    w("")
    w("d_M, d_L, d_G, f_M: Table 3 'after opt.' unchanged (they do not enter the undamped "
      "frequencies); n_G, e: Table 2. Transcription caveats kept as transcribed: d_M2 = "
      "7.261e-4 (4 digits), d_L6 = 1.21 (10× 'before'; possibly 0.121, unverifiable).")
    w("")


def _link_bodies(w: Callable[[str], None], res: FitResult, checks: dict[str, object],
                 sets: _Sets) -> None:
    """Section 4: the link bodies, their consistency figures and the active bounds."""
    w("## 4. Link bodies (standard parameters, link frames of the KK table)")
    w("")
    w(f"Payload: 2.5 kg uniform sphere, radius {PAYLOAD_RADIUS * 1000:g} mm, centre on the z6 "
      f"axis at z6 = {res.payload_z:.4f} m (flange at {FLANGE_TCP[2]:g} m). Link 6 below is "
      "flange body + payload.")
    w("")
    w("| link | mass (kg) | COM (m) | central principal inertias (kg m²) | triangle margin "
      "(kg m²) | min eig pseudo-inertia (kg m²) |")
    w("|---|---:|---|---|---:|---:|")
    total = 0.0
    for j, spec in enumerate(LINKS):
        for label, stdl in ((spec.name, res.bodies[j]),) + (
                (("6 incl. payload", res.std[j]),) if j == NJ - 1 else ()):
            c = spatial_check(stdl)
            total += c["mass"] if label != "6 incl. payload" else PAYLOAD_MASS
            w(f"| {label} | {c['mass']:.3f} | ({c['cx']:.4f}, {c['cy']:.4f}, {c['cz']:.4f}) | "
              f"{c['I1']:.4g}, {c['I2']:.4g}, {c['I3']:.4g} | {c['triangle']:.3g} | "
              f"{c['pseudo_min_eig']:.3g} |")
    w("")
    w(f"Moving mass (links 1–6 + payload): {total:.1f} kg. Link 1's mass and most of its "
      "inertia are invisible to the dynamics (only ZZR1 is); its values come from the prior.")
    w("")
    w("Bounds active at the solution: " + (", ".join(active_bounds(res, sets.tables)) or "none") + ".")
    w("")
    w("Standard parameters per link about the link-frame origin, pinocchio order "
      "[M, MX, MY, MZ, XX, XY, YY, XZ, YZ, ZZ] (kg, kg m, kg m²), link 6 with payload:")
    w("")
    w("```")
    for j in range(NJ):
        w(f"link {j + 1}: " + ", ".join(f"{x:.10g}" for x in res.std[j]))
    w("```")
    w("")


def _workspace(w: Callable[[str], None], res: FitResult, checks: dict[str, object],
               sets: _Sets) -> None:
    """Section 5: the workspace checks."""
    w("## 5. Workspace checks (20 000 random postures within the joint limits)")
    w("")
    ws = checks
    w(f"- Smallest eigenvalue of M_L, nominal set: **{ws['min_eig_nominal']:.5f} kg m²** "
      f"(at q = {np.round(ws['q_min_eig_deg'], 1).tolist()}°); it is essentially the spin "
      "inertia of flange and payload about z6 (ZZ6 = "
      f"{sets.p.pi['ZZ6']:.4f} kg m²).")
    w(f"- Table 3 'before': indefinite at {100 * ws['indef_before']:.1f} % of the postures; "
      f"'after': at {100 * ws['indef_after']:.1f} % (smallest eigenvalue at the identification "
      f"posture {ws['id_min_eig_after']:.4f} kg m²).")
    w(f"- Fastest undamped mode of the elastic model (all motors free): "
      f"**{ws['f_max_Hz']:.1f} Hz** (at q = {np.round(ws['q_f_deg'], 1).tolist()}°); largest "
      f"|λ| of the damped open loop {ws['lambda_max']:.0f} 1/s (RK4 at 62.5 µs: |λ|h = "
      f"{ws['lambda_max'] * 62.5e-6:.3f}).")
    w("")


def _deviations(w: Callable[[str], None], res: FitResult, checks: dict[str, object],
                sets: _Sets) -> None:
    """Section 6: why the set deviates from the paper."""
    w("## 6. Why the set deviates from the paper")
    w("")
    w("- **The six ZZ terms** of Table 3 'after opt.' came out of an unconstrained nonlinear "
      "fit and break the triangle inequalities on their own (ZZR2 < XXR2, ZZR4 + XXR5 < 0); "
      "here they are fixed by physical consistency and by the measured resonances, so they "
      "move far from 'after' (and stay nearer 'before').")
    w("- **XXR5** = −0.152 is unattainable: XXR5 + ZZR5 = 2 YY6 + (XX5 + ZZ5 − YY5) ≥ 2 YY6 "
      f"≥ 2 · 2.5 kg · z_p² ≈ {2 * PAYLOAD_MASS * res.payload_z**2:.3f} kg m² with the payload "
      "beyond the flange (triangle inequality of link 5), while Table 3 has "
      f"{sets.after.pi['XXR5'] + sets.after.pi['ZZR5']:.3f}.")
    w("- **ZZR5, ZZ6**: a 2.5 kg payload on the z6 axis beyond the flange gives ZZR5 ≥ "
      "2.5 z_p² ≈ 0.04–0.06 kg m² and a small ZZ6 (a compact payload spins easily), against "
      "the paper's ZZR5 = 0.0094 and ZZ6 = 0.0131. The small ZZ6 sets the smallest eigenvalue of "
      "M_L and the fastest (joint 6) mode.")
    w("- **f_Z2 = 11 Hz, f_Z3 = 32 Hz** need more link inertia about joints 2 and 3 than "
      "Table 3 has (Table 3 'after' gives 12.5 and 56 Hz): ZZR1, ZZR2, ZZR3 grow, links 2–3 "
      "get heavier, k_G3 and k_G5 soften. The ratios f_P/f_Z fix the link/motor inertia "
      "ratios, hence m_M1 up, m_M2 down.")
    w("- **Active bounds**: links 2–5 are as large as their size bounds allow and link 2's COM "
      "sits 10 cm behind joint 2 (a counterweighted upper arm): the resonances want all the "
      "inertia plausible bodies can carry; smaller bodies push k_G3 and k_G5 to the −30 % "
      "band edge and f_Z3 and MYR2 out of their targets. The masses are not identifiable "
      "from the base parameters themselves (link 1's not at all); the prior bodies and "
      "these bounds decide them.")
    w("- The first moments (gravity torques) stay within about 2 % of Table 3, the other "
      "second moments within about 10 % (XXR6 is tiny in absolute terms); the products of "
      "inertia, zero in the paper, stay small except XYR3, which the elbow offset d4 = 0.1 m "
      "and r4 = 0.415 m regroup the distal masses into.")
    w("")
