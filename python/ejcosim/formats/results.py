"""Closed-loop results as data: the :class:`Run` record and column access by signal name.

Shared by :mod:`ejcosim.experiments.runs` (which produces runs) and :mod:`ejcosim.experiments.plotting` (which
draws them), so that neither imports the other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Run", "column"]


def column(result: np.ndarray, name: str) -> np.ndarray:
    """An array signal ``Comp.var`` of a result as (time, elements), or a scalar one as (time,)."""
    if name in result.dtype.names:
        return result[name]
    cols = [n for n in result.dtype.names if n.startswith(name + "[")]
    if not cols:
        raise KeyError(f"{name} was not recorded")
    return np.column_stack([result[c] for c in cols])


@dataclass
class Run:
    """One closed-loop run: its settings, the result array and derived figures."""

    label: str  #: legend label
    parameters: dict[str, dict[str, Any]]  #: component → parameter overrides
    result: np.ndarray  #: structured result array (time + the recorded outputs)
    metrics: dict[str, float] = field(default_factory=dict)  #: figures of merit
