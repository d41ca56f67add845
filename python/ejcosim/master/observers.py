"""Observers of a master's run (SPEC 7): told when the stepping starts, every ``tick`` steps and
when the result is complete, as libcosim's observers are — the progress line on stderr
(:class:`Progress`) and the CSV file of the result (:class:`CsvWriter`, :func:`write_csv`).
They read the run; none changes it."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Protocol, TextIO

import numpy as np

__all__ = ["CsvWriter", "Observer", "Progress", "write_csv"]


class Observer(Protocol):
    """What a run tells its observers."""

    #: steps between two :meth:`stepped` calls (0: the observer needs none)
    ticks: int

    def started(self, times: np.ndarray, step: float) -> None:
        """The stepping starts; ``times``: the communication points t_0 … t_n (s), ``step``: h (s)."""

    def stepped(self, k: int) -> None:
        """Steps 0 … k − 1 are done (the time is t_k)."""

    def finished(self, result: np.ndarray) -> None:
        """The run is complete; ``result``: its structured array (field ``time`` and one per column)."""


class Progress:
    """The progress line on stderr: percentage, time and real-time factor every 5 % of the steps."""

    ticks = 20

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream  #: where the line goes (None: sys.stderr at the time of writing)

    def started(self, times: np.ndarray, step: float) -> None:
        self.times, self.step, self.wall = times, step, time.perf_counter()

    def stepped(self, k: int) -> None:
        out = self.stream or sys.stderr
        el = time.perf_counter() - self.wall
        n = len(self.times) - 1
        out.write(f"\r  {100 * k / n:5.1f} %  t = {self.times[k]:8.4f} s  "
                  f"({k * self.step / el:5.1f}x real time)")
        out.flush()

    def finished(self, result: np.ndarray) -> None:
        (self.stream or sys.stderr).write("\n")


class CsvWriter:
    """Writes the result as CSV to ``path`` when the run is complete (:func:`write_csv`)."""

    ticks = 0

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def started(self, times: np.ndarray, step: float) -> None:
        pass

    def stepped(self, k: int) -> None:
        pass

    def finished(self, result: np.ndarray) -> None:
        write_csv(result, self.path)


def write_csv(result: np.ndarray, path: str | Path) -> Path:
    """Write a result array as CSV (header = field names); complete or not written at all."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    names = result.dtype.names or ()
    with tmp.open("w") as fh:
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, np.column_stack([result[n] for n in names]), delimiter=",", fmt="%.17g")
    os.replace(tmp, path)
    return path
