"""The master's stepping loop in compiled code (``ejcosim_loop.c`` in this folder).

:func:`library` compiles the C source at first use with the FMI 2.0 and 3.0 headers of the
installed fmpy (:func:`ejcosim.master.cbuild.cached_library`, cached in
:func:`ejcosim.paths.cache_dir`) and loads it; the ctypes structures below mirror the C ones
(checked against the library's ``ejl_sizeof`` and ``ejl_abi``; their pointer fields are addresses,
``c_void_p``). The master's
loop (:func:`ejcosim.master.loops.compiled_loop`) fills a :class:`Plan` from its own plan and calls
``library().ejl_run`` once per chunk of steps.
"""

from __future__ import annotations

import ctypes
import hashlib
from pathlib import Path

from ejcosim.errors import EjcosimError
from ejcosim.master import cbuild

__all__ = ["CALLS", "RECORD", "Comp", "Event", "Group", "LoopUnavailable", "Plan", "Recorder", "Scale",
           "State", "call_name", "library", "source_path"]

#: Version of the structures, as ``EJL_ABI`` in the C source.
ABI = 3
#: Compiler flags of the loop (the loop does no arithmetic on values: they move them only).
FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror")
#: The FMI call names of the C call codes EJL_GET … EJL_RECORD, as the Python loop names them.
CALLS = ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep", "fmi2SetReal (stimulus)", "fmi2GetReal")
#: The call code EJL_RECORD: a recorder's fmi2GetReal, which reads the outputs at t_{k+1}.
RECORD = 4
#: Which of a component's (get, set, step) functions each call code is, and its suffix.
_CALL_PARTS = ((0, ""), (1, ""), (2, ""), (1, " (stimulus)"), (0, ""))


def call_name(code: int, calls: tuple[str, str, str]) -> str:
    """The name of call ``code`` (EJL_GET … EJL_RECORD) as the Python loop names it, for a
    component whose (get, set, step) functions are ``calls`` (:data:`ejcosim.master.fmu.CALLS`)."""
    which, suffix = _CALL_PARTS[code]
    return calls[which] + suffix

_P = ctypes.c_void_p  # every pointer field: an address (the buffers are kept alive by the caller)


class LoopUnavailable(EjcosimError, RuntimeError):
    """The compiled loop cannot be built or loaded; the message says why."""


class Group(ctypes.Structure):
    """EjlGroup: one fmi2GetReal of ``n`` outputs of a source into the destination's row."""

    _fields_ = [("src", _P), ("get", _P), ("vr", _P), ("n", ctypes.c_size_t),
                ("off", ctypes.c_size_t), ("src_index", ctypes.c_int), ("v3", ctypes.c_int)]


class Scale(ctypes.Structure):
    """EjlScale: the unit conversion of one input value (index in the row, factors and offsets)."""

    _fields_ = [("index", ctypes.c_size_t), ("factor_from", ctypes.c_double),
                ("offset_from", ctypes.c_double), ("offset_to", ctypes.c_double),
                ("factor_to", ctypes.c_double)]


class Comp(ctypes.Structure):
    """EjlComp: a component's instance, fmi2SetReal, fmi2DoStep, inputs, input buffer and its unit
    conversions."""

    _fields_ = [("c", _P), ("set", _P), ("step", _P),
                ("in_vr", _P), ("n_in", ctypes.c_size_t), ("base", _P), ("row", ctypes.c_size_t),
                ("groups", _P), ("ng", ctypes.c_size_t), ("v3", ctypes.c_int),
                ("scale", _P), ("nscale", ctypes.c_size_t)]


class Recorder(ctypes.Structure):
    """EjlRecorder: one fmi2GetReal per step of recorded outputs no transfer carries."""

    _fields_ = [("c", _P), ("get", _P), ("vr", _P), ("n", ctypes.c_size_t),
                ("base", _P), ("comp", ctypes.c_int), ("v3", ctypes.c_int)]


class Event(ctypes.Structure):
    """EjlEvent: a stimulus, one value set at step ``step``."""

    _fields_ = [("step", ctypes.c_long), ("c", _P), ("set", _P),
                ("vr", ctypes.c_uint), ("value", ctypes.c_double), ("comp", ctypes.c_int),
                ("v3", ctypes.c_int)]


class Plan(ctypes.Structure):
    """EjlPlan: components, recorders, stimuli, and the clock t_0 … t_n, h_0 … h_{n-1} (s)."""

    _fields_ = [("comps", _P), ("ncomp", ctypes.c_size_t), ("jacobi", ctypes.c_int),
                ("rec", _P), ("nrec", ctypes.c_size_t),
                ("events", _P), ("nev", ctypes.c_size_t),
                ("t", _P), ("h", _P)]


class State(ctypes.Structure):
    """EjlState: the next stimulus, and on failure the step, component index and call code."""

    _fields_ = [("ev", ctypes.c_size_t), ("k", ctypes.c_long), ("comp", ctypes.c_int), ("call", ctypes.c_int)]


_STRUCTS = (Group, Comp, Recorder, Event, Plan, State, Scale)


def source_path() -> Path:
    """The C source of the loop."""
    return Path(__file__).with_name("ejcosim_loop.c")


def _fmi_headers() -> Path:
    """The FMI 2.0 and 3.0 headers shipped with the installed fmpy."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


#: The loaded library, or the reason it is unavailable, per process (built once).
_LOADED: dict[str, ctypes.CDLL | str] = {}


def library() -> ctypes.CDLL:
    """The compiled loop, built at first use and cached; raises :class:`LoopUnavailable` naming
    why it cannot be built or loaded (no compiler, compiler error, structure mismatch). The result
    (or the reason) is kept for the process."""
    got = _LOADED.get("lib")
    if got is None:
        try:
            got = _build_and_load()
        except (LoopUnavailable, cbuild.CompilerError, OSError) as e:
            got = str(e)
        _LOADED["lib"] = got
    if isinstance(got, str):
        raise LoopUnavailable(got)
    return got


def _build_and_load() -> ctypes.CDLL:
    """Compile (if not cached), load and check the library."""
    src = source_path().read_text()
    headers = _fmi_headers()
    flags = (*FLAGS, f"-I{headers}")
    key = hashlib.sha256()
    key.update(src.encode())
    for h in ("fmi2FunctionTypes.h", "fmi2TypesPlatform.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"):
        key.update((headers / h).read_bytes())
    key.update(" ".join((cbuild.compiler() or "", *FLAGS)).encode())
    lib_path = cbuild.cached_library("ej_loop", key.hexdigest()[:16], lambda: src, flags,
                                     what="the master's compiled loop")
    lib = ctypes.CDLL(str(lib_path))
    lib.ejl_abi.restype = ctypes.c_int
    lib.ejl_sizeof.restype = ctypes.c_size_t
    lib.ejl_sizeof.argtypes = [ctypes.c_int]
    if lib.ejl_abi() != ABI:
        raise LoopUnavailable(f"{lib_path}: structure version {lib.ejl_abi()}, expected {ABI}")
    for i, s in enumerate(_STRUCTS):
        if lib.ejl_sizeof(i) != ctypes.sizeof(s):
            raise LoopUnavailable(f"{lib_path}: sizeof({s.__name__}) {lib.ejl_sizeof(i)} in C, "
                                  f"{ctypes.sizeof(s)} in ctypes")
    lib.ejl_run.restype = ctypes.c_int
    lib.ejl_run.argtypes = [ctypes.POINTER(Plan), ctypes.c_long, ctypes.c_long, ctypes.c_long,
                            ctypes.POINTER(State)]
    return lib
