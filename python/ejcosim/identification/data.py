"""Experiment logs: motor-side signals of one identification experiment, and their CSV files.

A :class:`Log` holds what a drive records at the control period ``Ts`` (s):

==============  =======  ===================================================================
signal          unit     meaning
==============  =======  ===================================================================
``u``           V        motor current reference actually applied, per joint (n × 6)
``theta_M``     rad      motor (encoder) angle, per joint (n × 6)
``q_ref``       rad      link-side joint reference given to the controller (closed-loop runs)
==============  =======  ===================================================================

and a ``meta`` dictionary describing the experiment (JSON-serialisable):

* every log: ``kind`` (``"prbs"``, ``"excitation"`` or ``"step"``), ``n_G`` and ``e`` (gear ratios
  and torque coefficients: the drive's data sheet, not identified), ``q0`` (rad, start posture);
* ``prbs``: ``joint`` (1-based), ``brake`` (6 booleans), ``u_hold`` (V, the constant part of
  u, the holding current), PRBS settings;
* ``excitation`` / ``step``: the controller's gains and switches (``k_PP``, ``k_FV``, ``t_IV``,
  ``k_PV``, ``lpf5_fc``, ``enable_FF1``, ``enable_FF2``, ``enable_TVFB``); ``step``: ``joint``,
  ``velocity`` (rad/s, motor side), ``t_step``, ``duration`` (s).

CSV layout (one file per experiment, so that a user can log their own robot the same way): a first
line ``# ejcosim-log <JSON of meta, with Ts>``, then a header row ``time,u[1],…,u[6],theta_M[1],…``
and one row per sample at ``time = k Ts``. Extra columns are ignored; missing ``q_ref`` columns
are allowed for open-loop logs.
"""

from __future__ import annotations

import io
import json
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ejcosim.errors import EjcosimError
from ejcosim.formats.limits import LIMITS, read_file

NJ = 6
#: Signals of a log, in CSV column order.
SIGNALS: tuple[str, ...] = ("u", "theta_M", "q_ref")
MAGIC = "# ejcosim-log "


class IdentificationError(EjcosimError, ValueError):
    """The identification cannot go on with the data or settings it was given (too few
    equations, no resonance found, a covariance file that is not one); the message names the
    step, the joint or the file."""


class LogError(EjcosimError, ValueError):
    """A malformed experiment log: the message names the file and what is wrong."""


@dataclass
class Log:
    """One experiment's motor-side record (see the module docstring)."""

    Ts: float  #: sample time (s)
    signals: dict[str, np.ndarray]  #: name → (n, 6) array
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def kind(self) -> str:
        return str(self.meta.get("kind", ""))

    @property
    def n(self) -> int:
        return len(self.signals["u"])

    @property
    def t(self) -> np.ndarray:
        """Sample times k Ts (s)."""
        return np.arange(self.n) * self.Ts

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    def omega_M(self) -> np.ndarray:
        """Motor velocity as the drive computes it: backward difference of theta_M (rad/s), 0 at
        the first sample."""
        th = self.signals["theta_M"]
        w = np.zeros_like(th)
        w[1:] = np.diff(th, axis=0) / self.Ts
        return w


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


def write_csv(log: Log, path: str | Path) -> Path:
    """Write ``log`` as a CSV file (atomically: complete or not at all); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = [s for s in SIGNALS if s in log.signals]
    cols = ["time"] + [f"{s}[{i}]" for s in names for i in range(1, NJ + 1)]
    data = np.column_stack([log.t] + [log.signals[s] for s in names])
    tmp = path.with_suffix(path.suffix + ".tmp")
    with tmp.open("w") as fh:
        fh.write(MAGIC + json.dumps(_jsonable({**log.meta, "Ts": log.Ts})) + "\n")
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.17g")
    os.replace(tmp, path)
    return path


def read_csv(path: str | Path) -> Log:
    """Read a log written by :func:`write_csv` (or by a user's own logger in the same layout).

    Untrusted input: at most ``archives.LIMITS.csv_bytes``; anything malformed (not UTF-8, a
    description that is not a JSON object, rows that are not finite numbers, columns missing, a
    sample time that is not finite and > 0) raises :class:`LogError` naming the file."""
    path = Path(path)
    raw = read_file(path, LIMITS.csv_bytes, "a CSV experiment log")
    try:
        fh = io.StringIO(raw.decode("utf-8"), newline=None)
    except UnicodeDecodeError as e:
        raise LogError(f"{path}: not UTF-8 text (byte {e.start})") from None
    first = fh.readline()
    if not first.startswith(MAGIC):
        raise LogError(f"{path}: first line must be '{MAGIC.strip()} {{...}}' (experiment description)")
    try:
        meta = json.loads(first[len(MAGIC) :])
    except (ValueError, RecursionError) as e:
        raise LogError(f"{path}: the experiment description is not JSON: {e}") from None
    if not isinstance(meta, dict):
        raise LogError(f"{path}: the experiment description must be a JSON object")
    header = fh.readline().strip().split(",")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data": refused below
            data = np.loadtxt(fh, delimiter=",", ndmin=2)
    except (ValueError, TypeError) as e:
        raise LogError(f"{path}: the data rows are not rows of numbers: {e}") from None
    if data.shape[1] != len(header):
        raise LogError(f"{path}: {len(header)} columns in the header, {data.shape[1]} in the data")
    if not np.isfinite(data).all():
        row = int(np.argwhere(~np.isfinite(data))[0, 0]) + 1
        raise LogError(f"{path}: data row {row} holds a value that is not a finite number")
    col = {h.strip(): k for k, h in enumerate(header)}
    signals: dict[str, np.ndarray] = {}
    for s in SIGNALS:
        names = [f"{s}[{i}]" for i in range(1, NJ + 1)]
        if all(n in col for n in names):
            signals[s] = data[:, [col[n] for n in names]]
        elif any(n in col for n in names):
            raise LogError(f"{path}: only some of {s}[1..6] present")
    for s in ("u", "theta_M"):
        if s not in signals:
            raise LogError(f"{path}: columns {s}[1..6] missing")
    Ts = meta.pop("Ts", 0.0)
    if isinstance(Ts, bool) or not isinstance(Ts, (int, float)):
        raise LogError(f"{path}: Ts = {Ts!r} in the description is not a number")
    try:
        Ts = float(Ts)
    except OverflowError:
        raise LogError(f"{path}: Ts in the description is out of range") from None
    if "time" in col and len(data) > 1:
        dt = np.diff(data[:, col["time"]])
        Ts = Ts or float(np.median(dt))
        if not np.isfinite(dt - Ts).all() or np.max(np.abs(dt - Ts)) > 1e-6 * Ts + 1e-12:
            raise LogError(f"{path}: samples must be equally spaced at Ts = {Ts} s")
    if not (Ts > 0 and math.isfinite(Ts)):
        raise LogError(f"{path}: no sample time (a finite Ts > 0 in the description or a time column)")
    return Log(Ts, signals, meta)


def write_logs(logs: dict[str, Log], folder: str | Path) -> list[Path]:
    """Write each log as ``folder/<key>.csv``."""
    return [write_csv(log, Path(folder) / f"{key}.csv") for key, log in logs.items()]


def read_logs(folder: str | Path) -> dict[str, Log]:
    """All ``*.csv`` logs of a folder, by file stem."""
    out = {}
    for p in sorted(Path(folder).glob("*.csv")):
        if not p.is_file():
            continue
        with p.open("rb") as fh:  # the first bytes only: other CSV files are skipped unread
            if fh.read(len(MAGIC)) != MAGIC.encode():
                continue
        out[p.stem] = read_csv(p)
    if not out:
        raise FileNotFoundError(f"{folder}: no experiment logs (*.csv starting with '{MAGIC.strip()}')")
    return out
