"""The stability analysis's report: its text lines, Markdown section and the workspace map
(the command is :mod:`ejcosim.cli.stability`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ejcosim.stability.analysis import Analysis, grid_axes
from ejcosim.stability.workspace import Workspace, deg

SECTION = "## Stability of the sampled closed loop"


def _margin(x: float) -> str:
    return "> 20" if np.isinf(x) else ("unstable" if x == 0 else f"{x:.3f}")


def posture_lines(an: Analysis, Ts: float, k: int = 0) -> list[str]:
    """The figures of one posture of an analysis (Ts: the control period, s)."""
    m = an.modes
    lam = m.lam[k]
    s = np.log(lam) / Ts if lam != 0 else 0j
    out = [f"posture {deg(an.q[k])}: {'stable' if an.stable[k] else 'UNSTABLE'}, spectral radius "
           f"{m.rho[k]:.9f} (eigenvalue {lam.real:+.6f}{lam.imag:+.6f}j, {abs(s) / (2 * np.pi):.2f} Hz)",
           f"  least-damped mode: {m.freq[k]:.2f} Hz, zeta {m.zeta[k]:.4f}; least-damped link mode: "
           f"{m.link_freq[k]:.2f} Hz, zeta {m.link_zeta[k]:.4f}",
           "  gain margins: " + ", ".join(f"{n} {_margin(v[k])}" for n, v in an.margins.items())]
    return out


def unstable_mode(an: Analysis, Ts: float) -> str:
    """The worst unstable posture and its mode, for the exit-3 message."""
    k = int(np.argmax(an.modes.rho))
    lam = an.modes.lam[k]
    s = np.log(lam) / Ts
    return (f"unstable at {deg(an.q[k])}: eigenvalue |lambda| = {abs(lam):.6f}, "
            f"{abs(s) / (2 * np.pi):.2f} Hz, zeta {-s.real / abs(s):.4f}")


def workspace_lines(w: Workspace) -> list[str]:
    """The workspace figures as text (also the Markdown's bullet list)."""
    g = w.grid
    n = len(g.q)
    k_rho, k_z, k_l = g.worst("rho"), g.worst("zeta"), g.worst("link_zeta")
    out = [f"grid: {' x '.join(map(str, w.shape))} = {n} postures over joints 2..5 within their limits "
           f"(q1 = q6 = 0), grid + refinement {w.seconds:.1f} s",
           f"stable at all {n} grid postures: {'yes' if np.all(g.stable) else 'NO'} "
           f"({int(np.sum(~g.stable))} unstable); largest spectral radius {g.modes.rho[k_rho]:.9f} "
           f"at {deg(g.q[k_rho])}",
           f"least-damped mode: {g.modes.freq[k_z]:.2f} Hz, zeta {g.modes.zeta[k_z]:.4f} at {deg(g.q[k_z])}",
           f"least-damped link mode: {g.modes.link_freq[k_l]:.2f} Hz, zeta {g.modes.link_zeta[k_l]:.4f} "
           f"at {deg(g.q[k_l])}"]
    for name, v in g.margins.items():
        k = int(np.nanargmin(v))
        out.append(f"gain margin {name}: worst {_margin(v[k])} at {deg(g.q[k])}, "
                   f"best {_margin(float(np.nanmax(v)))}")
    for name, v in w.servo_joints.margins.items():
        k = int(np.nanargmin(v))
        out.append(f"gain margin {name} (sub-grid of {len(v)}): worst {_margin(v[k])} "
                   f"at {deg(w.servo_joints.q[k])}")
    for r in w.refined:
        label = "TVFB gain margin" if r.what == "TVFB" else "link-mode zeta"
        out.append(f"refinement of the {label}: grid worst {r.grid_value:.4f} -> {r.value:.4f} at {deg(r.q)} "
                   f"({r.evaluated} postures between grid points, joint 6 included; largest change between "
                   f"neighbouring grid points {r.neighbour_step:.3f})")
    return out


def workspace_map(w: Workspace, path: Path, title: str) -> Path:
    """Two panels over (q2, q3): the TVFB gain margin and the link-mode damping, each the worst
    over joints 4 and 5 at that (q2, q3); the worst posture marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ax2, ax3 = (np.degrees(a) for a in grid_axes(w.shape)[:2])
    panels = []
    if "TVFB" in w.grid.margins:
        panels.append(("TVFB gain margin (all k_TV)", w.grid.margins["TVFB"]))
    panels.append(("link-mode damping ratio", w.grid.modes.link_zeta))
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.3), squeeze=False)
    for ax, (label, v) in zip(axes[0], panels, strict=True):
        worst = np.nanmin(v.reshape(w.shape), axis=(2, 3))
        im = ax.pcolormesh(ax3, ax2, np.where(np.isfinite(worst), worst, np.nan), shading="nearest",
                           cmap="viridis")
        fig.colorbar(im, ax=ax, label=label + " (worst over q4, q5)")
        k = int(np.nanargmin(v))
        ax.plot(np.degrees(w.grid.q[k, 2]), np.degrees(w.grid.q[k, 1]), "rx", ms=10, mew=2)
        ax.set_xlabel("q3 (deg)")
        ax.set_ylabel("q2 (deg)")
        ax.set_title(label)
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def replace_section(summary: Path, text: str, heading: str = SECTION) -> None:
    """Replace ``heading``'s section of summary.md (up to the next "## ") or append it."""
    old = summary.read_text() if summary.is_file() else ""
    if heading in old:
        head, _, rest = old.partition(heading)
        nxt = rest.find("\n## ")
        tail = rest[nxt + 1:] if nxt >= 0 else ""
        new = head.rstrip("\n") + "\n\n" + text.rstrip("\n") + "\n" + ("\n" + tail if tail else "")
    else:
        new = (old.rstrip("\n") + "\n\n" if old else "") + text.rstrip("\n") + "\n"
    tmp = summary.with_suffix(".md.tmp")
    tmp.write_text(new)
    tmp.replace(summary)












def uncertainty_lines(dr: Any, bands: list[Any]) -> list[str]:
    """The uncertainty figures as text."""
    out = []
    if dr is not None:
        wd = dr.worst
        out.append(f"uncertainty: {dr.n} plants drawn from the identified set's step-4 covariance "
                   f"({dr.rejected} non-physical left out; the controller's model the identified set) x "
                   f"{dr.postures} postures, {dr.seconds:.0f} s: {dr.unstable} unstable, probability of "
                   f"instability {dr.probability:.3f} (95 % upper bound {dr.upper95:.3f}); worst TVFB margin "
                   f"{_margin(wd.margin)} ({wd.label}, at {deg(wd.at)}), median "
                   f"{np.median([o.margin for o in dr.outcomes]):.3f}")
    for b in bands:
        out.append(f"band {b.label}: {'stable' if b.stable else 'UNSTABLE'} at all check postures, "
                   f"worst TVFB margin {_margin(b.margin)} at {deg(b.at)}")
    return out


