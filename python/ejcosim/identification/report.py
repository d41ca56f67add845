"""The identification report: parameter files, tables (Markdown) and figures of a pipeline run.

Written into an output folder:

* ``TV800_identified.ssv`` — step 4's set (the 36 link base parameters and the 42 physical
  parameters with n_G and e, SSP 1.0 with units), loadable by the plant and controller FMUs;
  ``TV800_identified_covariance.csv`` — step 4's covariance of the log parameters;
* ``TV800_identified_step3.ssv`` — step 3's initial set (the paper's formulas), and
  ``rigid_parameters.csv`` — step 2's 52 rigid-model parameters with standard deviations;
* ``report.md`` — every table below; ``fig03_frf_joint1.png``, ``fig04_frf_joints.png``,
  ``fig_step2_torques.png``, ``fig06_step_responses.png``.

With a reference set (``truth``: the plant FMU's own parameters when identifying the FMU) each
table also shows the true values and the relative errors. Every figure printed is measured by
:func:`.evaluate.evaluate` (comparisons, simulations, the validation runs on the FMUs); this
module only formats: one builder per section.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ejcosim.identification import elastic, rigid  # noqa: E402
from ejcosim.identification import simulator as sm  # noqa: E402
from ejcosim.identification.evaluate import (
    CROSS_POSTURE,
    IDENTIFIABLE_STD,
    WELL_EXCITED_CONTRIBUTION,
    WELL_EXCITED_STD,
    Checks,
    Evaluation,
    evaluate,
    well_excited,
)
from ejcosim.identification.evaluate import pct as _pct  # noqa: E402
from ejcosim.identification.pipeline import Result  # noqa: E402
from ejcosim.model.consistency import workspace_postures
from ejcosim.model.geometry import NJ, forward_kinematics  # noqa: E402
from ejcosim.model.linear import linear_plant  # noqa: E402
from ejcosim.model.parameters import PRODUCT_NAMES  # noqa: E402
from ejcosim.model.paramsets import PlantParameters, write_ssv  # noqa: E402
from ejcosim.model.resonances import PAPER_FREQUENCIES  # noqa: E402


def _f(x: float, d: int = 4) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x:.{d}g}"


def _table(head: list[str], rows: list[list[Any]]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out + [""]


# ----------------------------------------------------------------------------- figures


def _true_frf(truth: PlantParameters, q: np.ndarray, joint: int, freq: np.ndarray) -> np.ndarray:
    """FRF u_j → θ̇_Mj of the damped, friction-free linearisation of the true plant (others braked)."""
    a, b = linear_plant(truth, q)
    keep = [joint - 1, 6 + joint - 1] + list(range(12, 24))
    ar, br = a[np.ix_(keep, keep)], b[keep, joint - 1]
    c = np.zeros(len(keep))
    c[1] = 1.0
    eye = np.eye(len(keep))
    return np.array([c @ np.linalg.solve(2j * np.pi * f * eye - ar, br) for f in freq])


def fig_frf(
    res: Result,
    joints: list[int],
    path: Path,
    truth: PlantParameters | None,
    q_true: dict[int, np.ndarray] | np.ndarray | None,
    title: str,
) -> Path:
    n = len(joints)
    fig, axes = plt.subplots(2, n, figsize=(4.2 * n, 6), squeeze=False)
    for k, j in enumerate(joints):
        r = res.frfs[j]
        sel = (r.freq >= 2) & (r.freq <= 300)
        f = r.freq[sel]
        h = r.frf[sel]
        ax, axp = axes[0, k], axes[1, k]
        ax.loglog(f, np.abs(h), lw=1.2, label=f"ARX({r.model.a.size - 1}) from PRBS data")
        qj = q_true.get(j) if isinstance(q_true, dict) else q_true
        if truth is not None and qj is not None:
            ht = _true_frf(truth, qj, j, f)
            ax.loglog(f, np.abs(ht), "k--", lw=0.8, label="plant linearisation (truth)")
            axp.semilogx(f, np.degrees(np.unwrap(np.angle(ht))), "k--", lw=0.8)
        axp.semilogx(f, np.degrees(np.unwrap(np.angle(h))), lw=1.2)
        for z in r.f_Z:
            ax.axvline(z, color="g", lw=0.7, ls=":")
        for p in r.f_P:
            ax.axvline(p, color="r", lw=0.7, ls=":")
        lab = ", ".join([f"f_Z {z:.1f}" for z in r.f_Z[:2]] + [f"f_P {p:.1f}" for p in r.f_P[:2]])
        ax.set_title(f"joint {j}: u{j} → θ̇_M{j}\n{lab + ' Hz' if lab else 'no notch or peak'}", fontsize=9)
        ax.set_ylabel("|G| (rad/s per V)")
        axp.set_ylabel("phase (deg)")
        axp.set_xlabel("frequency (Hz)")
        ax.grid(True, which="both", alpha=0.3)
        axp.grid(True, which="both", alpha=0.3)
        if k == 0:
            ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig_torques(rr: rigid.RigidResult, path: Path) -> Path:
    s = rr.samples
    assert s is not None and rr.predicted is not None
    fig, axes = plt.subplots(NJ, 1, figsize=(9, 11), sharex=True)
    for j in range(NJ):
        axes[j].plot(s.t, s.tau[:, j], lw=1.2, label="measured  n_G⁻¹ e u (filtered)")
        axes[j].plot(s.t, rr.predicted[:, j], "--", lw=1, label="rigid model W θ̂")
        axes[j].set_ylabel(f"τ{j + 1} (N m)")
        axes[j].grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=2)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle("Step 2: link-side torques of the excitation run, resampled at 25 ms")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig_steps(res: Result, sims: dict[str, dict[str, np.ndarray]], path: Path) -> Path:
    steps = {k: lg for k, lg in res.logs.items() if lg.kind == "step"}
    fig, axes = plt.subplots(len(steps), 2, figsize=(11, 2.2 * len(steps)), squeeze=False)
    for row, (name, lg) in enumerate(sorted(steps.items())):
        j = int(lg.meta["joint"]) - 1
        t = lg.t
        axes[row, 0].plot(t, lg.omega_M()[:, j], color="0.6", lw=1.5, label="measured")
        axes[row, 1].plot(t, lg["u"][:, j], color="0.6", lw=1.5, label="measured")
        for (label, ys), st in zip(sims.items(), ("--", "-")):
            axes[row, 0].plot(t, ys[name][:, j], st, lw=0.9, label=label)
            axes[row, 1].plot(t, ys[name][:, 6 + j], st, lw=0.9, label=label)
        axes[row, 0].set_ylabel(f"θ̇_M{j + 1} (rad/s)")
        axes[row, 1].set_ylabel(f"u{j + 1} (V)")
        for ax in axes[row]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    axes[-1, 1].set_xlabel("time (s)")
    fig.suptitle("Fig. 6-like: motor-velocity step responses, measured vs the closed-loop simulator")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ----------------------------------------------------------------------------- sections


def _reason(name: str, res4: elastic.ElasticResult, k: int, rigid_value: dict[str, float]) -> str:
    partner, rho = res4.partner[k]
    j = name[-2] if name.endswith("]") else name[-1]
    if name.startswith(("d_M", "d_L")) and partner.startswith(("d_M", "d_L")) and abs(rho) > 0.9:
        return (
            f"d_M/n_G² and d_L act on the same slow motion (only their sum FV is seen below the "
            f"resonance; correlation with {partner} {rho:+.2f})"
        )
    if j in "46":
        zz = "ZZR4" if j == "4" else "ZZ6"
        ratio = rigid_value[f"IA{j}"] / rigid_value[zz] if rigid_value.get(zz) else math.nan
        return (
            f"joint {j}'s gear mode lies above the servo bandwidth and its link inertia is a small "
            f"part of the motor's (IA{j} ≈ {ratio:.0f} × {zz} in step 2): the steps "
            f"hardly excite it (sensitivity {res4.sensitivity[k]:.1g} of the largest; {partner} {rho:+.2f})"
        )
    if name.startswith("d_G"):
        return (
            f"gear damping acts only on the torsion rate, small in these steps (sensitivity "
            f"{res4.sensitivity[k]:.1g}; {partner} {rho:+.2f})"
        )
    return (f"weakly seen (sensitivity {res4.sensitivity[k]:.1g} of the largest; correlated with "
            f"{partner} {rho:+.2f})")


def write_parameter_files(res: Result, out: Path, truth: PlantParameters | None) -> None:
    """The identified sets (.ssv) and step 2's rigid parameters (CSV)."""
    write_ssv(res.elastic.params, out / "TV800_identified.ssv")
    if res.elastic.cov is not None:  # what `ejcosim stability --uncertainty` samples
        elastic.write_covariance(elastic.covariance_path(out / "TV800_identified.ssv"), res.elastic.cov)
    write_ssv(res.initial_paper.params, out / "TV800_identified_step3.ssv")
    tr_rigid = rigid.truth(truth) if truth else None
    with (out / "rigid_parameters.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["name", "unit", "value", "std", "value_37", "std_37"] + (["true"] if truth else []))
        for nm in rigid.RIGID_NAMES:
            row = [
                nm,
                rigid.unit(nm),
                repr(res.rigid.value[nm]),
                repr(res.rigid.std[nm]),
                repr(res.rigid37.value.get(nm, 0.0)),
                repr(res.rigid37.std.get(nm, 0.0)),
            ]
            w.writerow(row + ([repr(tr_rigid[nm])] if tr_rigid else []))


def section_intro(res: Result) -> list[str]:
    cfg = res.config
    src = (f"logged data in `{cfg.data}`" if cfg.data else
           f"the plant FMU ElasticJointRobot playing the robot {cfg.robot_label or 'of its own defaults'}, "
           "driven by the MotionController FMU as it is (its parameters recorded with each closed-loop log)")
    return [
        "# TV800 identification from motor-side signals (the paper's four steps)",
        "",
        f"Data: {src}. Sensor: {cfg.sensor.encoder_counts or 'ideal'} encoder counts per motor revolution, "
        f"{cfg.sensor.noise_std:g} rad white noise on the logged motor angles. "
        "All figures below are measured by this run (`python -m ejcosim identify`).",
        "",
    ]


def _unseen_text(res: Result, ev: Evaluation) -> list[str]:
    """Why a tested joint's gear mode is not measured (evidence from the data, and the truth)."""
    L = []
    k_given = res.initial_paper.params.array("k_G")
    for u in ev.unseen:
        if math.isfinite(u.arx_at_hz):
            t = (f"Joint {u.joint} shows neither notch nor peak: the largest prominence in its ARX FRF "
                 f"between 3 and 250 Hz is {u.arx_prominence_db:.1f} dB (at {u.arx_at_hz:.0f} Hz), below the "
                 "3 dB the reading needs.")
        else:
            t = (f"Joint {u.joint} shows neither notch nor peak: its ARX FRF has no local extremum at all "
                 "between 3 and 250 Hz.")
        if u.true_f_P is not None:
            t += (f" The true gear mode ({_f(u.true_f_Z, 4)}/{u.true_f_P:.1f} Hz, undamped) is damped to "
                  f"ζ = {u.true_zeta:.2f} in the plant's damped linearisation, whose FRF has "
                  + (f"no notch or peak deeper than {u.true_prominence_db:.2f} dB there."
                     if u.true_prominence_db else "no local extremum there either."))
        t += (f" So f_Z{u.joint}, f_P{u.joint} are **not identifiable** from step 1 and are kept out of its "
              f"check; step 3 takes k_G{u.joint} = {k_given[u.joint - 1]:g} N m/rad from the drive data "
              "(given, not measured).")
        L += [t, ""]
    return L


def section_step1(res: Result, ev: Evaluation, out: Path) -> list[str]:
    cfg = res.config
    from ejcosim.identification.initial import posture_groups

    groups = posture_groups(res.frfs, res.q_step1)
    where = "; ".join(f"joint{'s' if len(js) > 1 else ''} {', '.join(map(str, js))} at q = "
                      f"{np.degrees(qg).round(1).tolist()}°" for qg, js in groups)
    prbs_ts = res.logs[next(k for k in res.logs if k.startswith('prbs'))].Ts
    rates = sorted({round(x) for r in res.frfs.values() for x in r.rate_Z + r.rate_P})
    L = [
        "## Step 1 — resonances (PRBS, ARX, FRF)",
        "",
        "PRBS current (±amplitude, 1 ms bits, high-passed at 2 Hz to limit the open-loop drift) on "
        "one joint around its holding current, the other five motors braked, at the joint's test "
        f"posture ({where}; θ5 = 90° puts axis 6 across axis 4, so that joint 6's gear mode does not "
        f"couple into joint 4's FRF); {cfg.prbs_segments} records of {cfg.prbs_duration:g} s. "
        f"SISO ARX({cfg.arx_order}, {cfg.arx_order}, 1) by least squares at "
        f"{1 / (prbs_ts * cfg.arx_decimate):.0f} Hz "
        "(zero-phase FIR decimation of u and θ̇_M alike); the FRF's notches and peaks (prominence ≥ 3 dB) "
        "located, each read as the natural frequency |s|/2π of the ARX zero / pole at it, in the ARX "
        "model at the lowest rate with at least 10 samples per period of that frequency (rates used: "
        f"{', '.join(f'{x} Hz' for x in rates)}; an ARX fit's equation error weighs the whole band up to "
        "the Nyquist frequency, which biases the lowest modes at the fastest rate).",
        "",
    ]
    if ev.truth is not None:
        rows = [[m.joint, m.kind, _f(m.found, 4), f"{m.true:.2f}",
                 f"{m.deviation:+.2f} %" if math.isfinite(m.deviation) else "not seen"] for m in ev.step1]
    else:
        rows = []
        for j, r in sorted(res.frfs.items()):
            rows += [[j, "f_Z", f"{z:.2f}", "—", "—"] for z in r.f_Z] + [
                [j, "f_P", f"{p:.2f}", "—", "—"] for p in r.f_P
            ]
    L += _table(["joint", "", "identified (Hz)", "plant linearisation (Hz)", "deviation"], rows)
    if ev.checks.step1_max_dev is not None:
        L += [
            "**Largest deviation over every resonance and anti-resonance found: "
            f"{ev.checks.step1_max_dev:.2f} %** "
            "(acceptance: 3 %). True values: the undamped linearisation of the plant's own parameters at the "
            "sagged posture of each joint's test (`ejcosim.model.resonances.joint_frf`).",
            "",
        ]
    L += _unseen_text(res, ev)
    paper_rows = [
        [k, f"{ev.paper_identified[k]:.2f}", f"{ev.paper_true[k]:.2f}" if ev.paper_true else "—", f"{v:g}"]
        for k, v in PAPER_FREQUENCIES.items()
    ]
    L += ["The paper's six frequencies:", ""]
    L += _table(["", "identified (Hz)", "plant linearisation (Hz)", "paper (Hz)"], paper_rows)
    L += [
        "![FRF joint 1](fig03_frf_joint1.png)",
        "",
        "![FRFs](fig04_frf_joints.png)",
        "",
        "(The ARX phase carries the sampling delays, and where a lightly damped notch's zero is estimated "
        "just outside the unit circle it turns by −360° instead of +180°; the magnitudes and the "
        "frequencies are unaffected. Where a joint's low-frequency gain lies below the linearisation's, its "
        "Coulomb friction acts as extra damping at small amplitudes: FS4, for instance, is "
        f"{100 * ev.contribution['FS4'][0]:.0f} % of joint 4's torque in step 2.)",
        "",
    ]
    fig_frf(res, [1], out / "fig03_frf_joint1.png", ev.truth, ev.q_true_joint,
            "Fig. 3-like: FRF of joint 1 (others braked)")
    fig_frf(res, [j for j in sorted(res.frfs) if j != 1], out / "fig04_frf_joints.png", ev.truth,
            ev.q_true_joint,
            "Fig. 4-like: FRFs of the other joints")
    return L


def _excitation_text(res: Result) -> list[str]:
    d = res.design
    if d is None:
        return []
    tt = np.linspace(0, d.ramp + 1 / d.f0, 2000)
    q, qd, qdd = d.trajectory(tt)
    zt = min(forward_kinematics(x)[2] for x in q[::10])
    return [
        f"Excitation: 5-harmonic Fourier series per joint, f0 = {d.f0:g} Hz, around "
        f"{np.degrees(d.q0).round(0).tolist()}°, optimised (SLSQP, exact gradient through the CasADi "
        f"regressor) from cond {d.cond_start:.1f} to **{d.cond:.2f}** (column-normalised, 52 parameters, "
        f"{d.iterations} iterations, {d.seconds:.1f} s) within |q − q0| ≤ "
        f"{np.round(np.abs(q - d.q0).max(0), 2).tolist()} rad, |q̇| ≤ "
        f"{np.round(np.abs(qd).max(0), 2).tolist()} "
        f"rad/s (motor ≤ 250 rad/s), |q̈| ≤ {np.round(np.abs(qdd).max(0), 1).tolist()} rad/s², tool ≥ "
        f"{zt:.2f} m above the floor.",
        "",
    ]


def _step2_rows(res: Result, ev: Evaluation) -> list[list[Any]]:
    rr, rr37, ra, tr = res.rigid, res.rigid37, res.rigid_a, ev.rigid_truth
    rows = []
    for nm in rigid.RIGID_NAMES:
        tv = tr[nm] if tr else float("nan")
        e_b = _pct(rr.value[nm], tv) if tr else float("nan")
        e_a = _pct(ra.value[nm], tv) if tr else float("nan")
        e37 = _pct(rr37.value[nm], tv) if (tr and nm in rr37.value) else float("nan")
        rows.append(
            [
                nm,
                rigid.unit(nm),
                _f(tv),
                _f(rr.value[nm]),
                f"{e_b:+.2f} %" if tr else "—",
                f"{100 * rr.rel_std(nm):.2f} %",
                f"{100 * ev.contribution[nm][0]:.2f} % (j{ev.contribution[nm][1]})",
                "yes" if ev.well[nm] else "no",
                f"{e_a:+.2f} %" if tr else "—",
                (f"{e37:+.2f} %" if nm in rr37.value else "(0)") if tr else _f(rr37.value.get(nm, 0.0)),
            ]
        )
    return rows


def section_step2(res: Result, ev: Evaluation, out: Path) -> list[str]:
    cfg = res.config
    rr, rr37 = res.rigid, res.rigid37
    L = ["## Step 2 — rigid-joint model (excitation, 25 ms, linear least squares)", ""]
    L += _excitation_text(res)
    L += [
        f"Data: {rr.n_samples} samples at 25 ms ({cfg.exc_periods} periods); q = n_G θ_M and τ = n_G⁻¹ e u, "
        f"regressor and torque through the same {cfg.rigid_cutoff:g} Hz zero-phase low-pass, equations "
        f"within {100 * cfg.v_min:.0f} % of a velocity reversal left out. Condition number of the data's "
        f"regressor: **{rr.cond:.2f}** (52 parameters, columns normalised; {rr.cond_raw:.3g} unscaled), "
        f"{rr37.cond:.2f} (the paper's 37). Regressor cross-check, package CasADi model vs pinocchio: "
        f"max relative difference {rr.crosscheck:.1e}. Residual RMS per joint (N m): "
        f"{np.round(rr.residual_rms, 3).tolist()} of RMS torques {np.round(rr.tau_rms, 2).tolist()}.",
        "",
        "Pass a is the paper's step 2; pass b repeats it with the link angles corrected for the gear "
        "deflection τ_G/k_G (k_G from step 3's first pass): without it the deflection under the gravity and "
        "inertia torques biases joints 2–3's inertial terms by a few per cent.",
        "",
    ]
    L += _table(
        ["parameter", "unit", "true", "identified (pass b)", "error", "σ/|θ|", "torque share", "well excited",
         "error pass a", "error, 37-parameter fit"],
        _step2_rows(res, ev),
    )
    chk = ev.checks
    if chk.step2_well_max_err is not None:
        n_well = sum(1 for nm in rigid.RIGID_NAMES if ev.well[nm] and not nm.startswith(("FV", "FS")))
        L += [
            f"**Well-excited inertial parameters ({n_well}; σ/|θ| ≤ {100 * WELL_EXCITED_STD:g} % "
            "and a torque "
            f"share ≥ {100 * WELL_EXCITED_CONTRIBUTION:g} %): largest error {chk.step2_well_max_err:.2f} %; "
            f"friction (12): largest error {chk.step2_friction_max_err:.2f} %** (acceptance: 5 % each). "
            "The torque share is the RMS of the parameter's column times its value over the RMS torque of "
            "the joint where it acts most: the standard deviation measures the noise only, and a parameter "
            "whose whole effect is below 1 % of the torque is biased by model errors of that order (gear "
            "deflection, stiction at the reversals, the rigid-model approximation) whatever its σ.",
            "",
        ]
    prod = max(PRODUCT_NAMES, key=lambda nm: ev.contribution[nm][0])
    L += [
        "Products of inertia: the 52-parameter fit includes the 15 products; the paper's 37 leave them "
        f"out. Their torque shares are at most {100 * ev.contribution[prod][0]:.2f} % ({prod} = "
        f"{rr.value[prod]:.3g} kg m², the largest), so leaving them out changes the residual RMS by "
        f"{np.round(100 * (rr37.residual_rms / rr.residual_rms - 1), 1).tolist()} % per joint and biases the "
        "others by at most what the table's last column shows; the identified set keeps them (step "
        "2's values).",
        "",
        "![torques](fig_step2_torques.png)",
        "",
    ]
    fig_torques(rr, out / "fig_step2_torques.png")
    return L


def section_step3(res: Result, ev: Evaluation) -> list[str]:
    ip, truth = res.initial_paper, ev.truth
    L = [
        "## Step 3 — initial elastic parameters",
        "",
        "Two-inertia model per joint at its step-1 test posture: J_M + J_L = M_ii (rigid model, IA "
        "included), "
        "J_M = M_ii (f_Z/f_P)² for joints 1, 2 (IA3…IA6 from step 2), k_G = (2π f_Z)² J_L; "
        "d_M/n_G² = d_L = d_G = FV/2, f_M = n_G FS. Then (not in the paper) k_G and m_M1, m_M2 refined so "
        "that the 6-DOF linearisation has all step-1 frequencies: the coupled modes f_Z3, f_Z5 make the "
        "two-inertia k_G3, k_G5 2–3× too stiff, a poor start for step 4.",
        "",
    ]
    rows = []
    refp = res.refinement.params if res.refinement else None
    for i in range(NJ):
        tk = truth.array("k_G")[i] if truth else float("nan")
        tm = truth.array("m_M")[i] if truth else float("nan")
        rows.append(
            [
                i + 1,
                _f(ip.M_ii[i]),
                _f(ip.J_M[i]),
                _f(ip.freqs.f_Z[i], 4),
                _f(ip.freqs.f_P[i], 4),
                _f(ip.params.array("k_G")[i]),
                f"{_pct(ip.params.array('k_G')[i], tk):+.1f} %" if truth else "—",
                _f(refp.array("k_G")[i]) if refp else "—",
                f"{_pct(refp.array('k_G')[i], tk):+.1f} %" if (truth and refp) else "—",
                _f(ip.params.array("m_M")[i]),
                f"{_pct(ip.params.array('m_M')[i], tm):+.1f} %" if truth else "—",
                ip.freqs.source[i],
            ]
        )
    L += _table(
        ["joint", "M_ii (kg m²)", "J_M (kg m²)", "f_Z (Hz)", "f_P (Hz)", "k_G paper (N m/rad)", "error",
         "k_G refined", "error", "m_M (kg m²)", "error", "frequencies"],
        rows,
    )
    return L


def _step4_rows(res: Result, ev: Evaluation) -> list[list[Any]]:
    r4, p_true = res.elastic, ev.p_true
    p_paper = elastic.p_vector(res.initial_paper.params)
    rows = []
    for k, nm in enumerate(sm.P_NAMES):
        tv = p_true[k] if p_true is not None else float("nan")
        rows.append(
            [
                nm,
                _f(tv),
                _f(p_paper[k]),
                _f(r4.p0[k]),
                _f(r4.p[k]),
                f"{_pct(r4.p[k], tv):+.1f} %" if p_true is not None else "—",
                f"{_pct(p_paper[k], tv):+.0f} %" if p_true is not None else "—",
                f"{100 * r4.rel_std[k]:.2g} %",
                "yes" if ev.identifiable[k] else "no",
                f"{r4.partner[k][0]} ({r4.partner[k][1]:+.2f})",
            ]
        )
    return rows


def section_step4(res: Result, ev: Evaluation, out: Path) -> list[str]:
    cfg, r4, p_true = res.config, res.elastic, ev.p_true
    L = [
        "## Step 4 — nonlinear least squares of the 42 physical parameters",
        "",
        f"{len([k for k in res.logs if res.logs[k].kind == 'step'])} closed-loop motor-velocity steps "
        f"({cfg.step_velocity:g} rad/s for {cfg.step_duration:g} s, servos only, TVFB and feedforward off), "
        f"cost (7) with r = {elastic.R_WEIGHT} sampled every {cfg.decimate} control periods, "
        "Levenberg–Marquardt "
        "on the exact Jacobian by forward sensitivities through the CasADi closed-loop simulator (the FMUs' "
        "generated robot model, stick–slip friction decided per sample), z = log p, weak prior N(0, 1) on z, "
        f"M_L kept positive definite on {len(workspace_postures())} postures.",
        "",
        f"E_V: {r4.cost0:.5g} → **{r4.cost:.5g}** in {r4.iterations} iterations ({r4.n_sens} "
        "simulations with "
        f"sensitivities, {r4.n_evals} without), {r4.seconds:.1f} s. Smallest eigenvalue of M_L over the "
        f"postures: **{r4.min_eig:.3g} kg m²** (at {np.degrees(r4.min_eig_posture).round(0).tolist()}°).",
        "",
    ]
    L += _table(
        ["parameter", "true", "step 3 (paper)", "start (refined)", "identified", "error", "step-3 error",
         "σ/p", "identifiable", "most correlated with"],
        _step4_rows(res, ev),
    )
    n_id = int(np.sum(ev.identifiable))
    if ev.checks.step4_identifiable_max_err is not None:
        L += [
            f"**Identifiable parameters ({n_id}; σ/p ≤ {100 * IDENTIFIABLE_STD:g} %, the Gauss–Newton "
            "covariance at the solution, each residual with its own variance): largest error "
            f"{ev.checks.step4_identifiable_max_err:.2f} %** "
            "(acceptance: 10 %).",
            "",
        ]
    L += ["Poorly identifiable parameters and why:", ""]
    L += [
        f"- {nm}: σ/p = {100 * r4.rel_std[k]:.2g} %"
        + (f", error {_pct(r4.p[k], p_true[k]):+.0f} %" if p_true is not None else "")
        + f" — {_reason(nm, r4, k, res.rigid.value)}"
        for k, nm in enumerate(sm.P_NAMES)
        if not ev.identifiable[k]
    ]
    L += [""]
    fig_steps(res, ev.sims, out / "fig06_step_responses.png")
    L += ["![steps](fig06_step_responses.png)", ""]
    return L


def section_validation(res: Result, ev: Evaluation) -> list[str]:
    if ev.fit is None or ev.cross is None or ev.tvfb_true is None or ev.tvfb_identified is None:
        return []
    cfg, chk, fit, cross = res.config, ev.checks, ev.fit, ev.cross
    L = [
        "Closed-loop step responses on the FMUs: the plant FMU carrying the identified set against the "
        "real robot (the plant FMU with the true parameters), both driven by the same, unchanged "
        "controller, ideal encoders on both, RMS of the θ̇_M difference relative to the RMS θ̇_M of the "
        "stepped joint (own joint / largest over the six joints):",
        "",
    ]
    rows = [[j, f"{100 * fit[j]['rel_rms']:.3f} %", f"{100 * fit[j]['rel_rms_all']:.3f} %",
             f"{100 * cross[j]['rel_rms']:.3f} %", f"{100 * cross[j]['rel_rms_all']:.3f} %"] for j in fit]
    L += _table(
        ["stepped joint", "fit experiments", "(all joints)",
         f"validation: −{cfg.step_velocity:g} rad/s at {np.degrees(CROSS_POSTURE).round(0).tolist()}°",
         "(all joints)"],
        rows,
    )
    L += [
        f"**Largest: {100 * chk.step4_fit_rms:.3f} % on the fitted steps, "
        f"{100 * chk.step4_cross_rms:.3f} % "
        "on steps not used in the fit** (acceptance: 2 %).",
        "",
        "Residual vibration after the PTP move (Table 2 gains, feedforward on), the controller's model "
        "(observer and feedforward) with the true and with the identified parameters, on the real robot:",
        "",
    ]
    a, b = ev.tvfb_true, ev.tvfb_identified
    L += _table(
        ["controller model", "RMS with TVFB, move 1 / 2 (µm)", "without (µm)", "TVFB reduction (dB)"],
        [[label, f"{x['rms_on_1']:.1f} / {x['rms_on_2']:.1f}", f"{x['rms_off_1']:.1f} / {x['rms_off_2']:.1f}",
          f"{x['db_1']:+.2f} / {x['db_2']:+.2f}"]
         for label, x in (("true parameters", a), ("identified", b))],
    )
    L += [
        f"**Difference: {abs(b['db_1'] - a['db_1']):.2f} dB (move 1), "
        f"{abs(b['db_2'] - a['db_2']):.2f} dB "
        "(move 2)** (acceptance: 1 dB).",
        "",
    ]
    return L


def section_timings(res: Result) -> list[str]:
    tm = res.timings

    def s(key: str, d: int = 3) -> str:
        return _f(tm.get(key, float("nan")), d) + " s"

    L = ["## Wall times (this machine)", ""]
    L += _table(
        ["step", "acquisition (simulated robot)", "identification"],
        [
            ["1 resonances", s("step1_acquire"), s("step1")],
            ["2 rigid model", s("step2_acquire") + " (+ design " + s("step2_design") + ")", s("step2")],
            ["3 initial elastic", "—", s("step3")],
            ["4 nonlinear LS", s("step4_acquire"),
             s("step4") + " (+ waiting for the compiler " + s("step4_compile_wait", 2) + ")"],
            ["total", "", s("total")],
        ],
    )
    return L


def write_report(
    res: Result, out: Path, truth: PlantParameters | None = None, run_validation: bool = True, progress=None
) -> Checks:
    """Write the parameter files, figures and ``report.md`` of a run into ``out``; returns the
    acceptance figures (measured by :func:`.evaluate.evaluate`)."""
    say = progress or (lambda s: None)
    out.mkdir(parents=True, exist_ok=True)
    write_parameter_files(res, out, truth)
    ev = evaluate(res, truth, run_validation, say)
    say("report: writing")
    L = section_intro(res)
    L += section_step1(res, ev, out)
    L += section_step2(res, ev, out)
    L += section_step3(res, ev)
    L += section_step4(res, ev, out)
    L += section_validation(res, ev)
    L += section_timings(res)
    (out / "report.md").write_text("\n".join(L) + "\n")
    return ev.checks


__all__ = ["CROSS_POSTURE", "IDENTIFIABLE_STD", "Checks", "well_excited", "write_report"]
