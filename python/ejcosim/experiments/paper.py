"""The main job's experiments, one command: the paper's groups (:mod:`ejcosim.experiments.runs`: velocity
step, PTP, CP), the elastic-joint feedforward group (:mod:`ejcosim.experiments.elastic`) and the
elastic FF over the workspace in every master ordering (:mod:`ejcosim.experiments.workspace`), with one
``summary.md``. Kept apart from both so that neither imports the other's runner."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ejcosim.errors import UsageError
from ejcosim.experiments import GROUPS
from ejcosim.experiments import elastic as el
from ejcosim.experiments import runs as ex
from ejcosim.experiments import workspace as ws
from ejcosim.experiments.tip import tip_markdown

__all__ = ["GROUPS", "run_all"]


def run_all(out: Path, progress: bool = True, only: tuple[str, ...] = GROUPS) -> dict[str, Any]:
    """Run the experiments (``only``: a subset of :data:`GROUPS`), write their figures (PNG) and
    data (CSV) into ``out`` and the figures of merit (``summary.md``); returns them."""
    bad = set(only) - set(GROUPS)
    if bad:
        raise UsageError(f"unknown experiment group(s) {sorted(bad)}: choose from {GROUPS}")
    out.mkdir(parents=True, exist_ok=True)
    say = print if progress else (lambda *a, **k: None)
    summary: dict[str, Any] = {}
    if "step" in only:
        ex.run_steps(out, say)
    if "ptp" in only:
        ex.run_ptp(out, say, summary)
    if "cp" in only:
        ex.run_cp(out, say, summary)
    if "elastic" in only:
        el.run_elastic(out, say, summary)
    if "workspace" in only:
        ws.run_workspace(out, say, summary)
    text = (ex.summary_markdown(summary) + "\n" + "\n".join(el.elastic_markdown(summary))
            + "\n" + "\n".join(ws.workspace_markdown(summary)) + "\n" + "\n".join(tip_markdown(summary)))
    tmp = out / "summary.md.tmp"  # complete or not written
    tmp.write_text(text)
    tmp.replace(out / "summary.md")
    say(f"wrote the figures, CSV files and summary.md to {out}")
    return summary
