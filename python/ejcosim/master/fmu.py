"""An FMI 2.0 or 3.0 co-simulation FMU addressed by variable names, over fmpy.

Two levels, as in fmpy: :attr:`FMU.slave` is fmpy's raw ``FMU2Slave`` or ``FMU3Slave`` (the C
signatures); :class:`FMU` adds names, arrays (``"theta_M"`` means ``theta_M[1]..theta_M[6]``),
typed get/set, time kept as ``t0 + k·h`` and errors that name the instance, the FMI call and the
FMU's message. The FMI version is the model description's; the interface is the same for both
(FMI 3.0's Float64/Int32 are called Real/Integer here, as in the variable tables), and
:attr:`FMU.calls` names the version's functions of the master's hot loop.
"""

from __future__ import annotations

import atexit
import ctypes
import os
import shutil
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import calloc, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave

from ejcosim.errors import EjcosimError, UsageError
from ejcosim.formats import limits as archives

__all__ = ["CALLS", "FMU", "FMUError", "Variable", "scalar_names"]

#: The FMI functions of the master's hot loop, per FMI version: (get Real, set Real, do step).
CALLS = {"2.0": ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep"),
         "3.0": ("fmi3GetFloat64", "fmi3SetFloat64", "fmi3DoStep")}
#: FMI 3.0 variable types by the variable tables' (FMI 2.0) names, and back.
_TYPE3 = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
_TYPE2 = {v: k for k, v in _TYPE3.items()}


def parameter_defaults(path: str | Path) -> dict[str, Any]:
    """Start values (= compiled defaults) of the FMU's parameters at ``path``, by scalar name:
    float for Real, bool for Boolean, int for Integer."""
    from fmpy import read_model_description

    md = read_model_description(str(path))
    out: dict[str, Any] = {}
    for v in md.modelVariables:
        if v.causality == "parameter" and v.start is not None:
            out[v.name] = float(v.start) if v.type == "Real" else (
                v.start in ("true", "1", True) if v.type == "Boolean" else int(v.start))
    return out


def scalar_names(variables: Mapping[str, Any] | Iterable[str], name: str) -> list[str]:
    """Full scalar names of ``name`` among ``variables`` (FMI "structured" naming): ``[name]`` if
    it is a scalar, ``name[1]..name[n]`` if an array, ``[]`` if there is no such variable."""
    if name in variables:
        return [name]
    out = []
    k = 1
    while f"{name}[{k}]" in variables:
        out.append(f"{name}[{k}]")
        k += 1
    return out


@dataclass(frozen=True)
class _Unpacked:
    """An FMU file read once per process: its model description and extracted folder."""

    md: Any  #: fmpy ModelDescription (read-only here)
    directory: str  #: the extracted archive (removed at interpreter exit)
    pid: int  #: the process that extracted it (a forked child that exits leaves it alone)


#: Unpacked FMUs by (resolved path, modification time ns, size): a master that runs the same
#: FMUs many times (sweeps, repeated runs) reads and extracts each archive once. The FMUs keep no
#: global state, so instances may share one extracted binary.
_UNPACKED: dict[tuple[str, int, int], _Unpacked] = {}


def _unpack(path: Path) -> _Unpacked:
    """The model description and extracted folder of the FMU at ``path`` (cached, see _UNPACKED);
    unpacked with the size limits of :mod:`ejcosim.formats.limits` (ArchiveError beyond them)."""
    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    u = _UNPACKED.get(key)
    if u is None:
        directory = archives.extract(path, tempfile.mkdtemp(prefix="ejcosim_"), str(path))
        try:
            md = read_model_description(directory)
        except BaseException:
            shutil.rmtree(directory, ignore_errors=True)
            raise
        if not _UNPACKED:
            atexit.register(_remove_unpacked)
        u = _UNPACKED[key] = _Unpacked(md, directory, os.getpid())
    return u


def _remove_unpacked() -> None:
    """Remove the extracted folders (at interpreter exit)."""
    for u in _UNPACKED.values():
        if u.pid == os.getpid():
            shutil.rmtree(u.directory, ignore_errors=True)
    _UNPACKED.clear()


class FMUError(EjcosimError, RuntimeError):
    """An FMI call failed; the message names the instance, the call and the FMU's log message."""


@dataclass(frozen=True)
class Variable:
    """A scalar variable of the model description."""

    name: str  #: full name, e.g. ``theta_M[1]``
    vr: int  #: value reference
    type: str  #: ``Real``, ``Integer`` or ``Boolean`` (FMI 3.0's Float64, Int32, Boolean)
    causality: str  #: FMI causality
    variability: str  #: FMI variability
    unit: str | None  #: unit name, None if dimensionless
    start: str | None  #: start value as written in the XML


class FMU:
    """One instance of a co-simulation FMU.

    ``path``: the ``.fmu`` file; ``name``: instance name; ``logging``: enable all log categories
    (errors are always recorded in :attr:`messages`). Use as a context manager or call :meth:`free`.
    """

    def __init__(self, path: str | Path, name: str | None = None, logging: bool = False) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: no such FMU (run `make fmus`)")
        unpacked = _unpack(self.path)
        self.md = unpacked.md
        self.name = name or self.md.coSimulation.modelIdentifier
        self._dir = unpacked.directory
        #: FMI version of the model description, ``"2.0"`` or ``"3.0"``.
        self.fmi = "3.0" if self.md.fmiVersion == "3.0" else "2.0"
        #: The version's (get Real, set Real, do step) function names (:data:`CALLS`).
        self.calls = CALLS[self.fmi]
        self.variables: dict[str, Variable] = {
            v.name: Variable(v.name, v.valueReference, _TYPE2.get(v.type, v.type), v.causality, v.variability,
                             v.declaredType.unit if v.declaredType else v.unit, v.start)
            for v in self.md.modelVariables
        }
        #: (category, message) of every message the FMU logged.
        self.messages: list[tuple[str, str]] = []
        self._start = 0.0  # FMI 3.0: the start time, passed to fmi3EnterInitializationMode
        ident = self.md.coSimulation.modelIdentifier
        if self.fmi == "3.0":
            def log3(env: Any, status: int, category: bytes, message: bytes) -> None:
                self.messages.append((category.decode(), message.decode()))

            self.slave: Any = FMU3Slave(guid=self.md.guid, unzipDirectory=self._dir, modelIdentifier=ident,
                                        instanceName=self.name)
            instantiate: Any = lambda: self.slave.instantiate(loggingOn=logging, logMessage=log3)  # noqa: E731
        else:
            def log(env: Any, instance: bytes, status: int, category: bytes, message: bytes) -> None:
                # the message is a printf format; the package's FMUs pass no arguments and escape '%'
                self.messages.append((category.decode(), message.decode().replace("%%", "%")))

            # The logger is registered directly, one callback per instance. (fmpy's addLoggerProxy,
            # which formats variadic arguments, keeps a single global target: with several FMUs in
            # one process every message would reach the instance instantiated last.)
            self._callbacks = fmi2CallbackFunctions()
            self._callbacks.logger = fmi2CallbackLoggerTYPE(log)
            self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self._dir, modelIdentifier=ident,
                                   instanceName=self.name)
            instantiate = lambda: self.slave.instantiate(loggingOn=logging, callbacks=self._callbacks)  # noqa: E731
        try:
            instantiate()
        except Exception:
            msgs = "; ".join(m for _, m in self.messages)
            what = "fmi3InstantiateCoSimulation" if self.fmi == "3.0" else "fmi2Instantiate"
            raise FMUError(f"{self.name}: {what} failed: {msgs}") from None
        self.t0 = 0.0
        self.k = 0
        self.h = 0.0

    # ------------------------------------------------------------------ names

    def names(self, name: str) -> list[str]:
        """Full scalar names of ``name``: itself if scalar, ``name[1]..name[n]`` if an array."""
        out = scalar_names(self.variables, name)
        if not out:
            raise KeyError(f"{self.path.name}: no variable named {name!r}")
        return out

    def vrs(self, names: str | Iterable[str]) -> list[int]:
        """Value references of the (array-expanded) names."""
        if isinstance(names, str):
            names = [names]
        return [self.variables[n].vr for name in names for n in self.names(name)]

    def _call(self, what: str, fn: Any, *args: Any) -> Any:
        """Run an fmpy call; a failed FMI call (fmpy's :class:`FMICallException`: status error or
        fatal) becomes an :class:`FMUError` with the FMU's messages, caused by fmpy's exception.
        Anything else (a wrong argument, a bug) propagates unchanged."""
        before = len(self.messages)
        try:
            return fn(*args)
        except FMICallException as exc:
            msgs = "; ".join(m for _, m in self.messages[before:]) or str(exc)
            raise FMUError(f"{self.name}: {what} failed: {msgs}") from exc

    # ------------------------------------------------------------------ low-level API
    # As in fmpy, two levels: raw ctypes functions for hot loops (no argument conversion, no
    # checks: the caller passes ready ctypes objects and tests the returned fmi2Status), and the
    # Pythonic methods below, which raise FMUError with the FMU's message.

    @property
    def handle(self) -> ctypes.c_void_p:
        """The fmi2Component / fmi3Instance of this instance, as the first argument of :meth:`raw`
        functions."""
        if self.slave is None:
            raise FMUError(f"{self.name}: the instance has been freed")
        return ctypes.c_void_p(self.slave.component)

    def raw(self, function: str) -> Any:
        """The FMI function ``function`` (e.g. ``"fmi2DoStep"``, ``"fmi3DoStep"``) of the binary as
        a raw ctypes function: no argtypes (so no conversion cost: pass ctypes objects, e.g.
        ``c_double`` and value-reference arrays), restype int (the status; > 1 is an error)."""
        if self.slave is None:
            raise FMUError(f"{self.name}: the instance has been freed")
        dll = self.slave.dll
        fn = type(getattr(dll, self.calls[2]))((function, dll))
        fn.restype = ctypes.c_int
        return fn

    def address(self, function: str) -> int:
        """The address of the FMI function ``function`` of the loaded binary (for compiled code
        that calls it, e.g. the master's compiled loop)."""
        if self.slave is None:
            raise FMUError(f"{self.name}: the instance has been freed")
        return ctypes.cast(getattr(self.slave.dll, function), ctypes.c_void_p).value

    def setup_experiment(self, start_time: float = 0.0) -> None:
        """fmi2SetupExperiment without tolerance or stop time (FMI 3.0: the start time is kept for
        fmi3EnterInitializationMode); the clock starts at ``start_time`` (s)."""
        if self.fmi == "3.0":
            self._start = start_time
        else:
            self._call("fmi2SetupExperiment", self.slave.setupExperiment, None, start_time)
        self.set_clock(start_time, 0, 0.0)

    def enter_initialization_mode(self) -> None:
        """fmi2EnterInitializationMode (FMI 3.0: fmi3EnterInitializationMode with the start time
        of :meth:`setup_experiment`, no tolerance, no stop time)."""
        if self.fmi == "3.0":
            self._call("fmi3EnterInitializationMode", self.slave.enterInitializationMode, None, self._start)
        else:
            self._call("fmi2EnterInitializationMode", self.slave.enterInitializationMode)

    def exit_initialization_mode(self) -> None:
        """fmi2/3ExitInitializationMode (FMI 3.0 without event mode: into step mode)."""
        self._call(f"fmi{self.fmi[0]}ExitInitializationMode", self.slave.exitInitializationMode)

    def set_clock(self, t0: float, k: int, h: float) -> None:
        """Set the clock t0 + k·h (s) after steps done through :meth:`raw` functions (a master
        that steps the FMU itself keeps :attr:`time` and :meth:`step` consistent this way)."""
        self.t0, self.k, self.h = t0, k, h

    # ------------------------------------------------------------------ values

    def set(self, values: Mapping[str, Any] | None = None, **kw: Any) -> None:
        """Set variables by name; an array name takes a sequence (one value per element)."""
        items = dict(values or {}, **kw)
        for name, value in items.items():
            full = self.names(name)
            vals = np.atleast_1d(np.asarray(value)).ravel()
            if len(vals) != len(full):
                raise UsageError(f"{name}: {len(full)} value(s) expected, got {len(vals)}")
            kind = self.variables[full[0]].type
            vrs = [self.variables[n].vr for n in full]
            conv = {"Real": float, "Integer": int, "Boolean": bool}[kind]
            self._call(f"{self._fn('Set', kind)}({name})", self._setter(kind), vrs, [conv(v) for v in vals])

    def get(self, name: str) -> np.ndarray | float:
        """Value of a scalar (float/int/bool) or an array (numpy array) by name."""
        full = self.names(name)
        kind = self.variables[full[0]].type
        vrs = [self.variables[n].vr for n in full]
        vals = self._call(f"{self._fn('Get', kind)}({name})", self._getter(kind), vrs)
        if name in self.variables:
            return vals[0]
        return np.array(vals, dtype=float if kind == "Real" else int)

    def _fn(self, op: str, kind: str) -> str:
        """The name of the version's get/set function (``op``: Get or Set) of variable type ``kind``."""
        return f"fmi3{op}{_TYPE3[kind]}" if self.fmi == "3.0" else f"fmi2{op}{kind}"

    def _getter(self, kind: str) -> Any:
        """fmpy's get method of variable type ``kind`` for this FMI version."""
        return getattr(self.slave, f"get{_TYPE3[kind] if self.fmi == '3.0' else kind}")

    def _setter(self, kind: str) -> Any:
        """fmpy's set method of variable type ``kind`` for this FMI version."""
        return getattr(self.slave, f"set{_TYPE3[kind] if self.fmi == '3.0' else kind}")

    # ------------------------------------------------------------------ simulation

    def initialize(self, start_time: float = 0.0, **values: Any) -> None:
        """Set start values, then SetupExperiment, Enter- and ExitInitializationMode."""
        if values:
            self.set(values)
        self.setup_experiment(start_time)
        self.enter_initialization_mode()
        self.exit_initialization_mode()

    @property
    def time(self) -> float:
        """Current communication point t0 + k·h (s)."""
        return self.t0 + self.k * self.h if self.h else self.t0

    def step(self, h: float, n: int = 1) -> None:
        """Do ``n`` communication steps of ``h`` (s); time is t0 + k·h, never a running sum."""
        if self.h and h != self.h:
            # a new step size: restart the count from the current time
            self.t0, self.k = self.time, 0
        self.h = h
        for _ in range(n):
            t = self.t0 + self.k * h
            self._call(f"{self.calls[2]}(t={t:.9g})", self.slave.doStep, t, h)
            self.k += 1

    def get_state(self) -> tuple[Any, tuple[float, int, float]]:
        """An FMU state (fmi2GetFMUstate / fmi3GetFMUState), together with the master's clock."""
        what = "fmi3GetFMUState" if self.fmi == "3.0" else "fmi2GetFMUstate"
        return self._call(what, self.slave.getFMUState), (self.t0, self.k, self.h)

    def set_state(self, state: Any) -> None:
        """Restore a state from :meth:`get_state` (fmi2SetFMUstate / fmi3SetFMUState) and the
        master's clock."""
        s, clock = state
        self._call("fmi3SetFMUState" if self.fmi == "3.0" else "fmi2SetFMUstate", self.slave.setFMUState, s)
        self.t0, self.k, self.h = clock

    def serialize(self, state: Any) -> bytes:
        """Serialize a state from :meth:`get_state` to bytes."""
        if self.fmi == "3.0":
            return bytes(self._call("fmi3SerializeFMUState", self.slave.serializeFMUState, state[0]))
        return bytes(self._call("fmi2SerializeFMUstate", self.slave.serializeFMUstate, state[0]))

    def deserialize(self, data: bytes, clock: tuple[float, int, float]) -> Any:
        """A state from bytes written by :meth:`serialize` (with the clock it was taken at)."""
        if self.fmi == "3.0":
            return self._call("fmi3DeserializeFMUState", self.slave.deserializeFMUState, data), clock
        return self._call("fmi2DeSerializeFMUstate", self.slave.deSerializeFMUstate, data), clock

    def reset(self) -> None:
        """fmi2Reset / fmi3Reset: back to the instantiated state with default values."""
        self._call(f"fmi{self.fmi[0]}Reset", self.slave.reset)
        self.t0, self.k, self.h = 0.0, 0, 0.0

    def free(self) -> None:
        """Terminate if possible and free the instance (the extracted files, shared by all
        instances of the same FMU file in this process, are removed at interpreter exit)."""
        if self.slave is not None:
            try:
                self.slave.terminate()
            except Exception:
                pass
            self.slave.freeInstance()
            self.slave = None

    def __enter__(self) -> FMU:
        return self

    def __exit__(self, *exc: object) -> None:
        self.free()
