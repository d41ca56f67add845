"""Parameter sets of the TV800 plant: the paper's tables and the nominal set, as SSP ``.ssv`` files.

A :class:`PlantParameters` holds one complete parameter set of the elastic-joint model (SPEC
section 3, eqs. 1–2) under the plant FMU's variable names:

=================  ===========  ==========================================================
name               unit         meaning
=================  ===========  ==========================================================
``pi``             kg m², kg m  the 36 link-side base inertial parameters by name
                                (:data:`~ejcosim.model.parameters.ALL_BASE_NAMES`): second
                                moments and products in kg m², first moments MX*, MY* in kg m
``m_M[i]``         kg m²        motor-side inertia (rotor + gear input)
``k_G[i]``         N m/rad      gear stiffness (link side)
``d_M[i]``         N m s/rad    motor viscous friction
``d_L[i]``         N m s/rad    link viscous friction
``d_G[i]``         N m s/rad    gear damping (link side)
``f_M[i]``         N m          motor Coulomb friction
``n_G[i]``         1            gear ratio, link angle = n_G × motor angle (n_G ≤ 1)
``e[i]``           N m/V        torque/input coefficient of the motor current reference
=================  ===========  ==========================================================

The paper's Table 1 is a *rigid-joint* model (eq. 3): it has no elastic parameters. It is kept
honestly as such: its elastic fields are ``None`` and it carries the rigid-model parameters
``FV[i]`` (N m s/rad, = d_L + d_M/n_G²), ``FS[i]`` (N m, = f_M/n_G) and ``IA[i]`` (kg m²,
= m_M/n_G²; ``IA[1]`` = ``IA[2]`` = 0 because Table 1's ZZR1, ZZR2 already contain them, so that
M(θ) = M_L(θ; pi) + diag(IA) holds with these numbers).

SSV files follow SSP 1.0 (``http://ssp-standard.org/SSP1/SystemStructureParameterValues``):
one ``ssv:Parameter`` per scalar with ``ssv:Real value=… unit=…``, the units defined in
``ssv:Units``. Reading and writing go through the generic SSV data classes of
:mod:`ejcosim.formats.ssv` (:func:`to_parameter_set`, :func:`from_parameter_set`); values are written
with Python's shortest round-trip ``repr``, so ``read_ssv(write_ssv(p)) == p`` exactly.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from ejcosim.formats.ssv import SSC_NS, SSV_NS, Parameter, ParameterSet, Unit  # noqa: F401 (SSC_NS, SSV_NS re-exported)
from ejcosim.formats.ssv import parse_ssv as generic_parse_ssv
from ejcosim.formats.ssv import ssv_string as generic_ssv_string
from ejcosim.formats.ssv import write_ssv as generic_write_ssv
from ejcosim.model.geometry import NJ
from ejcosim.model.parameters import ALL_BASE_NAMES, BASE_NAMES

#: Per-joint vector fields of :class:`PlantParameters`: (field, SSV unit, description).
JOINT_FIELDS: tuple[tuple[str, str, str], ...] = (
    ("m_M", "kg.m2", "motor-side inertia"),
    ("k_G", "N.m/rad", "gear stiffness (link side)"),
    ("d_M", "N.m.s/rad", "motor viscous friction"),
    ("d_L", "N.m.s/rad", "link viscous friction"),
    ("d_G", "N.m.s/rad", "gear damping (link side)"),
    ("f_M", "N.m", "motor Coulomb friction"),
    ("n_G", "1", "gear ratio (link angle = n_G * motor angle)"),
    ("e", "N.m/V", "torque/input coefficient of the current reference"),
    ("FV", "N.m.s/rad", "rigid model viscous friction, d_L + d_M/n_G^2"),
    ("FS", "N.m", "rigid model Coulomb friction, f_M/n_G"),
    ("IA", "kg.m2", "rigid model motor inertia m_M/n_G^2 (IA[1], IA[2] are inside ZZR1, ZZR2)"),
)

#: SSV unit name → SI base-unit exponents (ssc:BaseUnit attributes).
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "kg.m": {"kg": 1, "m": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N.m/V": {"s": 1, "A": 1},
}

Vec6 = tuple[float, ...]


def _default_description(name: str) -> str:
    """Description written for scalar ``name`` unless the set carries its own note."""
    if name in ALL_BASE_NAMES:
        return "link-side base inertial parameter (SYMORO regrouping)"
    stem = name.split("[")[0]
    return next(d for f, _, d in JOINT_FIELDS if f == stem)


def base_unit(name: str) -> str:
    """SSV unit of base parameter ``name``: kg.m for first moments (MX*, MY*), else kg.m2."""
    return "kg.m" if name.startswith("M") else "kg.m2"


def _vec(values: object) -> Vec6:
    v = tuple(float(x) for x in values)  # type: ignore[union-attr]
    if len(v) != NJ:
        raise ValueError(f"expected {NJ} values per joint, got {len(v)}")
    return v


@dataclass(frozen=True)
class PlantParameters:
    """One parameter set of the TV800 plant (units in the module docstring).

    ``pi`` maps all 36 base parameter names to values; the per-joint fields are 6-tuples
    (joint 1 first) or ``None`` where the set does not define them (Table 1 has no elastic
    parameters; the elastic sets have no FV, FS, IA).
    """

    name: str
    pi: dict[str, float]
    n_G: Vec6
    e: Vec6
    m_M: Vec6 | None = None
    k_G: Vec6 | None = None
    d_M: Vec6 | None = None
    d_L: Vec6 | None = None
    d_G: Vec6 | None = None
    f_M: Vec6 | None = None
    FV: Vec6 | None = None
    FS: Vec6 | None = None
    IA: Vec6 | None = None
    description: str = ""
    author: str = ""
    fileversion: str = "1.0"
    #: per-parameter descriptions written to the SSV (name → text), optional
    notes: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        missing = [n for n in ALL_BASE_NAMES if n not in self.pi]
        extra = [n for n in self.pi if n not in ALL_BASE_NAMES]
        if missing or extra:
            raise ValueError(f"pi: missing {missing}, unknown {extra}")
        for f, _, _ in JOINT_FIELDS:
            v = getattr(self, f)
            if v is not None:
                object.__setattr__(self, f, _vec(v))
        object.__setattr__(self, "pi", {n: float(self.pi[n]) for n in ALL_BASE_NAMES})

    @property
    def is_elastic(self) -> bool:
        """True if the set defines the elastic-joint model (m_M, k_G, d_M, d_L, d_G, f_M)."""
        return all(getattr(self, f) is not None for f in ("m_M", "k_G", "d_M", "d_L", "d_G", "f_M"))

    def pi_vector(self) -> np.ndarray:
        """Base parameters as a vector (36) in :data:`ALL_BASE_NAMES` order (kg m², kg m)."""
        return np.array([self.pi[n] for n in ALL_BASE_NAMES])

    def array(self, name: str) -> np.ndarray:
        """Per-joint field ``name`` as a numpy array (6); raises if the set does not define it."""
        v = getattr(self, name)
        if v is None:
            raise ValueError(f"parameter set {self.name!r} does not define {name}")
        return np.array(v)

    def scalars(self) -> list[tuple[str, float, str, str]]:
        """All scalars as (FMU variable name, value, unit, description), in file order."""
        out = [
            (n, self.pi[n], base_unit(n), self.notes.get(n, _default_description(n)))
            for n in ALL_BASE_NAMES
        ]
        for f, unit, _ in JOINT_FIELDS:
            v = getattr(self, f)
            if v is None:
                continue
            for i, x in enumerate(v, start=1):
                key = f"{f}[{i}]"
                out.append((key, x, unit, self.notes.get(key, _default_description(key))))
        return out


# --- the paper's tables ------------------------------------------------------------------------


def load_paper_tables(path: str | Path) -> dict:
    """The transcribed tables of the paper (``reference/tv800_params.json``)."""
    return json.loads(Path(path).read_text())


def _pi_from_table(values: dict[str, float]) -> dict[str, float]:
    pi = {n: 0.0 for n in ALL_BASE_NAMES}
    for n in BASE_NAMES:
        pi[n] = float(values[n])
    return pi


def table1_rigid(tables: dict) -> PlantParameters:
    """Table 1 of the paper: the identified *rigid-joint* model (eq. 3), no elastic parameters.

    ZZR1, ZZR2 include the motor inertias IA1, IA2; IA3…IA6 are separate (``IA[1]`` = ``IA[2]``
    = 0 here). Products of inertia are zero (the paper's assumption).
    """
    t1 = tables["table1_rigid_base_parameters"]
    t2 = tables["table2_system_control"]
    ia = t1["motor_inertia"]
    return PlantParameters(
        name="Table1_rigid",
        pi=_pi_from_table(t1["inertial"]),
        n_G=tuple(1.0 / x for x in t2["n_G_inverse"]),
        e=tuple(t2["e"]),
        FV=tuple(t1["FV"]),
        FS=tuple(t1["FS"]),
        IA=(0.0, 0.0, ia["IA3"], ia["IA4"], ia["IA5"], ia["IA6"]),
        description=(
            "Oaki (IFAC 2020) Table 1: RIGID-JOINT model set (eq. 3), identified base inertial "
            "and friction parameters. Not an elastic-joint set: it has no m_M, k_G, d_M, d_L, d_G, "
            "f_M. ZZR1 and ZZR2 include the motor inertias IA1, IA2 (so IA[1] = IA[2] = 0); "
            "FV = d_L + d_M/n_G^2, FS = f_M/n_G, IA = m_M/n_G^2. Products of inertia are zero. "
            "n_G and e from Table 2."
        ),
        author="J. Oaki (paper); transcribed by ejcosim",
        notes={"IA[1]": "included in ZZR1 (Table 1)", "IA[2]": "included in ZZR2 (Table 1)"},
    )


def table3(tables: dict, which: str) -> PlantParameters:
    """Table 3 of the paper, ``which`` = ``"before"`` or ``"after"`` the nonlinear optimisation.

    Link-side base parameters (M_L of eq. 2, motor inertias removed) and the elastic joint
    parameters; n_G and e from Table 2. Products of inertia are zero (the paper's assumption).
    Neither set is physically consistent (M_L indefinite in parts of the workspace, "after" at
    the identification posture itself).
    """
    if which not in ("before", "after"):
        raise ValueError("which must be 'before' or 'after'")
    t3 = tables["table3_elastic_joint_parameters"]
    t2 = tables["table2_system_control"]
    warn = {
        "before": "M_L is indefinite in ~62 % of the workspace (|q5| >= 45 deg).",
        "after": "M_L is indefinite at the identification posture (min eig ~ -0.011 kg m^2) and "
        "almost everywhere: the plant refuses this set by design.",
    }[which]
    return PlantParameters(
        name=f"Table3_{which}",
        pi=_pi_from_table(t3[f"link_base_{which}"]),
        n_G=tuple(1.0 / x for x in t2["n_G_inverse"]),
        e=tuple(t2["e"]),
        m_M=tuple(t3["m_M"][which]),
        k_G=tuple(t3["k_G"][which]),
        d_M=tuple(t3["d_M"][which]),
        d_L=tuple(t3["d_L"][which]),
        d_G=tuple(t3["d_G"][which]),
        f_M=tuple(t3["f_M"][which]),
        description=(
            f"Oaki (IFAC 2020) Table 3 '{which} opt.': elastic-joint model set (eqs. 1-2), "
            "link-side base parameters (motor inertias not included), products of inertia zero, "
            f"n_G and e from Table 2. NOT physically consistent: {warn}"
        ),
        author="J. Oaki (paper); transcribed by ejcosim",
    )


# --- SSV read / write --------------------------------------------------------------------------


def to_parameter_set(p: PlantParameters) -> ParameterSet:
    """``p`` as a generic SSP parameter set (:class:`ejcosim.formats.ssv.ParameterSet`)."""
    params = [Parameter(name, "Real", value, unit, desc) for name, value, unit, desc in p.scalars()]
    used = sorted({x.unit for x in params if x.unit is not None})
    return ParameterSet(
        name=p.name, parameters=params, units=[Unit(u, dict(UNITS[u])) for u in used],
        description=p.description, author=p.author, fileversion=p.fileversion,
        generation_tool="ejcosim.model.paramsets",
    )


def ssv_string(p: PlantParameters) -> str:
    """The SSP 1.0 SSV document of ``p`` (UTF-8 text, deterministic)."""
    return generic_ssv_string(to_parameter_set(p))


def write_ssv(p: PlantParameters, path: str | Path) -> Path:
    """Write ``p`` as an SSV file at ``path`` (parent folders created); returns the path."""
    return generic_write_ssv(to_parameter_set(p), path)


def from_parameter_set(ps: ParameterSet, file: str = "<ssv>") -> PlantParameters:
    """A :class:`PlantParameters` from a generic parameter set (the inverse of
    :func:`to_parameter_set`). Every parameter must be a Real with the unit this module expects
    for its name."""
    expected = {n: base_unit(n) for n in ALL_BASE_NAMES}
    for f, unit, _ in JOINT_FIELDS:
        for i in range(1, NJ + 1):
            expected[f"{f}[{i}]"] = unit
    values: dict[str, float] = {}
    notes: dict[str, str] = {}
    for prm in ps.parameters:
        if prm.name not in expected or prm.type != "Real":
            raise ValueError(f"{file}: unexpected SSV parameter {prm.name!r}")
        if prm.unit != expected[prm.name]:
            raise ValueError(f"{file}: {prm.name}: unit {prm.unit!r}, expected {expected[prm.name]!r}")
        values[prm.name] = float(prm.value)
        notes[prm.name] = prm.description or ""
    missing = [n for n in ALL_BASE_NAMES if n not in values]
    if missing:
        raise ValueError(f"{file}: SSV lacks the base parameters {missing}")
    pi = {n: values[n] for n in ALL_BASE_NAMES}
    kw: dict[str, Vec6 | None] = {}
    for f, _, _ in JOINT_FIELDS:
        keys = [f"{f}[{i}]" for i in range(1, NJ + 1)]
        present = [k in values for k in keys]
        if any(present) and not all(present):
            raise ValueError(f"{file}: SSV defines only part of {f}[1..6]")
        kw[f] = tuple(values[k] for k in keys) if all(present) else None
    if kw["n_G"] is None or kw["e"] is None:
        raise ValueError(f"{file}: SSV must define n_G[1..6] and e[1..6]")
    default_notes = {k: _default_description(k) for k in values}
    return PlantParameters(
        name=ps.name,
        pi=pi,
        description=ps.description or "",
        author=ps.author or "",
        fileversion=ps.fileversion or "",
        notes={k: v for k, v in notes.items() if v != default_notes.get(k)},
        **kw,  # type: ignore[arg-type]
    )


def parse_ssv(text: str, file: str = "<ssv>") -> PlantParameters:
    """A :class:`PlantParameters` from SSV text (the inverse of :func:`ssv_string`).

    Every parameter must carry the unit this module expects for its name; ``file`` names the
    source in error messages.
    """
    return from_parameter_set(generic_parse_ssv(text, file), file)


def read_ssv(path: str | Path) -> PlantParameters:
    """Read an SSV file written by :func:`write_ssv` (at most ``archives.LIMITS.xml_bytes``)."""
    from ejcosim.formats.limits import LIMITS, read_file

    return parse_ssv(read_file(path, LIMITS.xml_bytes, "an .ssv file").decode("utf-8"), str(path))


def same(a: PlantParameters, b: PlantParameters) -> bool:
    """Exact equality of two sets (all values bit-identical, names and texts equal)."""
    return all(getattr(a, f.name) == getattr(b, f.name) for f in fields(PlantParameters))


def fmu_values(p: PlantParameters) -> dict[str, Any]:
    """A set as FMU parameter values (both the plant and the controller take these names)."""
    out: dict[str, Any] = {n: p.pi[n] for n in ALL_BASE_NAMES}
    for f in ("m_M", "k_G", "d_M", "d_L", "d_G", "f_M", "n_G", "e"):
        out[f] = list(p.array(f))
    return out
