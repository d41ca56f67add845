"""``ejcosim stability``: the command over :mod:`ejcosim.stability` (its texts, Markdown and map in
:mod:`ejcosim.stability.report`).

Exit codes: 0 stable at every posture (and draw) analysed, 3 unstable somewhere (the posture and
the mode are named), 1 a failure, 2 bad usage (one ``error:`` line, :mod:`ejcosim.cli.main`)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ejcosim.errors import EjcosimError, UsageError
from ejcosim.stability import DEFAULT_SHAPE, GRID_JOINTS

if TYPE_CHECKING:  # the analysis (scipy, the loop model) is imported when the command runs
    from ejcosim.stability.analysis import Loop
    from ejcosim.stability.workspace import Workspace

HELP = "stability of the sampled closed loop over the workspace and the model's uncertainty"


EXIT_UNSTABLE = 3


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's options."""
    p.add_argument("--posture", default=None, metavar="Q1,...,Q6",
                   help="analyse this one link posture (degrees) instead of the workspace grid")
    p.add_argument("--grid", default=",".join(map(str, DEFAULT_SHAPE)), metavar="N2,N3,N4,N5",
                   help="grid points over joints 2..5 (default %(default)s)")
    p.add_argument("--refine", type=int, default=3, metavar="N",
                   help="refine between grid points around the N worst grid postures (default 3; 0: none)")
    p.add_argument("--ssv", action="append", default=[], metavar="COMP=FILE.ssv",
                   help="parameter set for ElasticJointRobot and/or MotionController (as simulate)")
    p.add_argument("--set", action="append", default=[], metavar="COMP.VAR=VALUE",
                   help="parameter value, e.g. MotionController.k_TV=0.27,0.36,0,0,0,0 (as simulate)")
    p.add_argument("--fmu-dir", type=Path, default=None, help="folder of the .fmu files (default: fmus/)")
    p.add_argument("--uncertainty", type=Path, default=None, metavar="SET.ssv",
                   help="the identified set (its step-4 covariance beside it): the controller's model is "
                        "the set, the plant each of --draws draws")
    p.add_argument("--draws", type=int, default=200, help="draws of the uncertainty (default 200)")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    p.add_argument("--bands", action="store_true",
                   help="also the robustness bands: the controller's k_G x0.8..1.2, link masses +-10 %%")
    p.add_argument("--certificate", action="store_true",
                   help="search a common quadratic Lyapunov function over the grid (an LMI)")
    p.add_argument("--design", type=Path, default=None, metavar="OUT.ssv",
                   help="design robust TVFB gains and write them as a MotionController .ssv")
    p.add_argument("--compare", action="store_true",
                   help="with --design: compare the designed gains with the given ones in co-simulation")
    p.add_argument("--out", type=Path, default=Path("out/stability"),
                   help="folder for stability.md and the map (default out/stability)")
    p.add_argument("--summary", type=Path, default=None,
                   help="replace the stability section of this summary.md (e.g. out/summary.md)")


def _parse_ints(text: str, what: str, n: int) -> tuple[int, ...]:
    try:
        v = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise UsageError(f"{what} {text!r}: expected {n} comma-separated integers") from None
    if len(v) != n or min(v) < 1 or max(v) > 200:
        raise UsageError(f"{what} {text!r}: expected {n} counts between 1 and 200")
    return v


def parse_posture(text: str) -> np.ndarray:
    """``q1,...,q6`` (degrees) → rad; ValueError naming the text."""
    try:
        v = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise UsageError(f"--posture {text!r}: expected 6 comma-separated angles in degrees") from None
    if len(v) != 6 or not np.all(np.isfinite(v)):
        raise UsageError(f"--posture {text!r}: expected 6 finite angles in degrees")
    from ejcosim.model.geometry import JOINT_LIMITS

    q = np.radians(v)
    bad = [j + 1 for j in range(6) if not JOINT_LIMITS[j, 0] - 1e-9 <= q[j] <= JOINT_LIMITS[j, 1] + 1e-9]
    if bad:
        raise UsageError(f"--posture {text!r}: joint {bad[0]} outside its limits "
                         f"{np.degrees(JOINT_LIMITS[bad[0] - 1]).round(1).tolist()} deg")
    return q


def run(a: argparse.Namespace, say: Callable[[str], Any] = print) -> int:
    """The command: 0 stable, 3 unstable (errors go through :func:`ejcosim.cli.main.guarded`)."""
    try:
        return _run(a, say)
    except np.linalg.LinAlgError as e:  # a loop matrix the analysis cannot decompose
        raise EjcosimError(f"stability: the linearised loop: {e}") from e


def _run(a: argparse.Namespace, say: Callable[[str], Any]) -> int:
    from ejcosim.stability.analysis import analyse
    from ejcosim.stability.report import (
        SECTION,
        posture_lines,
        replace_section,
        unstable_mode,
        workspace_lines,
        workspace_map,
    )
    from ejcosim.stability.setup import build_loop
    from ejcosim.stability.workspace import run_workspace

    if a.draws < 1 or a.draws > 100000:
        raise UsageError(f"--draws {a.draws}: expected 1..100000")
    if a.posture is not None and (a.uncertainty or a.bands or a.certificate or a.design or a.summary):
        raise UsageError("--posture analyses one posture; --uncertainty, --bands, --certificate, --design "
                         "and --summary apply to the workspace grid")
    loop = build_loop(a.ssv, a.set, a.fmu_dir)
    if a.posture is not None:
        import time

        t0 = time.perf_counter()
        an = analyse(loop, parse_posture(a.posture))
        for line in posture_lines(an, loop.gains.Ts):
            say(line)
        say(f"  analysed in {time.perf_counter() - t0:.2f} s")
        if not an.stable[0]:
            say(unstable_mode(an, loop.gains.Ts))
            return EXIT_UNSTABLE
        return 0
    shape = _parse_ints(a.grid, "--grid", len(GRID_JOINTS))
    a.out.mkdir(parents=True, exist_ok=True)  # before the analysis: a folder that cannot be made fails now
    say("stability of the sampled closed loop about rest (Gauss-Seidel: trajectory -> controller -> plant)")
    if not 0 <= a.refine <= 50:
        raise UsageError(f"--refine {a.refine}: expected 0..50")
    w = run_workspace(loop, shape, starts=a.refine)
    lines = workspace_lines(w)
    for line in lines:
        say(line)
    unstable = not w.stable
    md = [SECTION, "", "`python -m ejcosim stability` (linearised about rest at each posture; "
          "docs/stability.md says what it covers)." , ""] + [f"- {x}" for x in lines]
    a.out.mkdir(parents=True, exist_ok=True)
    fig = workspace_map(w, a.out / "stability_map.png", "closed-loop stability over the workspace")
    md += ["", f"Workspace map: `{fig}`."]
    extra = _extras(a, loop, w, say)
    md += extra.get("md", [])
    unstable = unstable or extra.get("unstable", False)
    if unstable:
        k = int(np.argmax(w.grid.modes.rho))
        msg = unstable_mode(w.grid.select(np.array([k])), loop.gains.Ts) if not w.grid.stable[k] else \
            "unstable between grid points (refinement)"
        say(msg)
        md += ["", f"**{msg}**"]
    (a.out / "stability.md").write_text("\n".join(md) + "\n")
    if a.summary is not None:
        replace_section(a.summary, "\n".join(md))
    say(f"wrote {a.out / 'stability.md'}, {fig}")
    return EXIT_UNSTABLE if unstable else 0


def _extras(a: argparse.Namespace, loop: Loop, w: Workspace, say: Callable[[str], Any]) -> dict[str, Any]:
    """The optional parts: uncertainty, bands, certificate, design (each adds Markdown)."""
    from ejcosim.stability import uncertainty as un
    from ejcosim.stability.report import uncertainty_lines
    from ejcosim.stability.workspace import check_postures

    md: list[str] = []
    unstable = False
    q_stab, q_margin = check_postures(w)
    dr = None
    bl: list[Any] = []
    if a.uncertainty is not None:
        dr = un.covariance_draws(loop, a.uncertainty, q_stab, q_margin, a.draws, a.seed, say)
        unstable |= dr.unstable > 0
    if a.bands:
        bl = un.bands(loop, q_stab, q_margin)
        unstable |= not all(b.stable for b in bl)
    lines = uncertainty_lines(dr, bl)
    for line in lines:
        say(line)
    if lines:
        md += ["", "### Under the model's uncertainty", ""] + [f"- {x}" for x in lines]
    if a.certificate:
        from ejcosim.stability.certificate import certificate_lines, common_lyapunov

        lines = certificate_lines(common_lyapunov(loop, w, say=say))
        for line in lines:
            say(line)
        md += ["", "### Certificate (common quadratic Lyapunov function)", ""] + [f"- {x}" for x in lines]
    if a.design is not None:
        from ejcosim.stability.design import design_section

        lines = design_section(loop, w, a, say)
        md += ["", "### Robust TVFB gains", ""] + lines
    return {"md": md, "unstable": unstable}
