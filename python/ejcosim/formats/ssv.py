"""SSP 1.0 parameter sets (``.ssv``) and units as plain data classes, with a reader and a writer.

:class:`ParameterSet` is one ``ssv:ParameterSet``: its metadata (the SSP ``ATopLevelMetaData``:
author, fileversion, description, …), its parameters (:class:`Parameter`: name, type, value,
unit, description) and the unit definitions it declares (:class:`Unit`, ``ssc:Unit`` with its
``ssc:BaseUnit`` exponents). The same classes describe a set in its own ``.ssv`` file and one
written inline in an SSD (``ssd:ParameterValues``).

The writer emits explicit ``ssv:``/``ssc:`` prefixes and ``version="1.0"``, Reals with Python's
shortest round-trip ``repr`` and a fixed attribute order, so ``parse_ssv(ssv_string(p)) == p`` and
writing what was read reproduces the file byte for byte. The reader refuses what it cannot
represent faithfully (Enumeration and Binary values, duplicate names, a Real whose unit the file
does not define, a value that is not a finite number of its type) with an :class:`SSPError`
naming the file, the element and the name.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from ejcosim.errors import EjcosimError

__all__ = [
    "OSP_NS", "SSC_NS", "SSD_NS", "SSV_NS", "Parameter", "ParameterSet", "SSPError", "Unit",
    "format_value", "parameter_set_element", "parse_parameter_set", "parse_ssv", "read_ssv",
    "same_dimension", "ssv_string", "write_ssv",
]

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
#: Namespace of the Open Simulation Platform annotations (libcosim's fixed-step algorithm).
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"

for _prefix, _ns in (("ssd", SSD_NS), ("ssc", SSC_NS), ("ssv", SSV_NS), ("osp", OSP_NS)):
    ET.register_namespace(_prefix, _ns)

#: ``ssc:BaseUnit`` attributes: SI exponents (integers) then factor and offset (doubles).
BASE_UNIT_EXPONENTS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
BASE_UNIT_ATTRIBUTES = BASE_UNIT_EXPONENTS + ("factor", "offset")

#: SSP top-level metadata: (data class field, XML attribute), in the order written.
METADATA = (
    ("id", "id"),
    ("description", "description"),
    ("author", "author"),
    ("fileversion", "fileversion"),
    ("copyright", "copyright"),
    ("license", "license"),
    ("generation_tool", "generationTool"),
    ("generation_date", "generationDateAndTime"),
)

#: Value types the package reads and writes (SSP also has Enumeration and Binary).
TYPES = ("Real", "Integer", "Boolean", "String")


class SSPError(EjcosimError, ValueError):
    """A malformed or inconsistent SSP file: the message names the file, the element and the name."""


def error(file: str, element: str, name: str | None, message: str) -> SSPError:
    """An :class:`SSPError` ``"file: element 'name': message"``."""
    where = f"{element} {name!r}" if name is not None else element
    return SSPError(f"{file}: {where}: {message}")


def q(ns: str, tag: str) -> str:
    """``{namespace}tag``."""
    return f"{{{ns}}}{tag}"


@dataclass
class Unit:
    """An ``ssc:Unit``: its name and ``ssc:BaseUnit`` (exponents kg … rad, factor, offset).

    ``base`` holds the attributes as written (exponents as int, factor/offset as float), in
    document order; absent exponents are 0, an absent factor 1 and offset 0 (:meth:`dimension`).
    """

    name: str
    base: dict[str, float] = field(default_factory=dict)

    def dimension(self) -> tuple[float, ...]:
        """(kg, m, s, A, K, mol, cd, rad, factor, offset) with the SSP defaults filled in."""
        dflt = {"factor": 1.0, "offset": 0.0}
        return tuple(float(self.base.get(a, dflt.get(a, 0))) for a in BASE_UNIT_ATTRIBUTES)


def same_dimension(a: Unit, b: Unit) -> bool:
    """True if two unit definitions describe the same unit (exponents, factor and offset)."""
    return a.dimension() == b.dimension()


@dataclass
class Parameter:
    """One ``ssv:Parameter``: ``value`` is float (Real), int (Integer), bool (Boolean) or str."""

    name: str
    type: str
    value: float | int | bool | str
    unit: str | None = None  #: Real only; a name defined in the set's (or the SSD's) units
    description: str | None = None


@dataclass
class ParameterSet:
    """One ``ssv:ParameterSet``: metadata, parameters in file order and the units it defines."""

    name: str
    parameters: list[Parameter] = field(default_factory=list)
    units: list[Unit] = field(default_factory=list)
    version: str = "1.0"
    id: str | None = None
    description: str | None = None
    author: str | None = None
    fileversion: str | None = None
    copyright: str | None = None
    license: str | None = None
    generation_tool: str | None = None
    generation_date: str | None = None

    def find(self, name: str) -> Parameter | None:
        """The parameter called ``name``, or None."""
        return next((p for p in self.parameters if p.name == name), None)

    def values(self) -> dict[str, float | int | bool | str]:
        """name → value, in file order."""
        return {p.name: p.value for p in self.parameters}

    def unit(self, name: str) -> Unit | None:
        """The unit definition called ``name``, or None."""
        return next((u for u in self.units if u.name == name), None)


# ------------------------------------------------------------------------------------ values


def format_value(p: Parameter) -> str:
    """The XML text of a parameter value (Real: shortest round-trip repr; Boolean: true/false)."""
    if p.type == "Real":
        x = float(p.value)
        if not math.isfinite(x):
            raise ValueError(f"parameter {p.name!r}: non-finite value {x}")
        return repr(x)
    if p.type == "Integer":
        return str(int(p.value))
    if p.type == "Boolean":
        return "true" if p.value else "false"
    return str(p.value)


def _parse_value(kind: str, text: str | None, file: str, name: str) -> float | int | bool | str:
    if text is None:
        raise error(file, "Parameter", name, f"ssv:{kind} has no value attribute")
    if kind == "Real":
        try:
            x = float(text)
        except ValueError:
            raise error(file, "Parameter", name, f"value {text!r} is not a Real") from None
        if not math.isfinite(x):
            raise error(file, "Parameter", name, f"value {text!r} is not a finite number")
        return x
    if kind == "Integer":
        try:
            return int(text.strip())
        except ValueError:
            raise error(file, "Parameter", name, f"value {text!r} is not an Integer") from None
    if kind == "Boolean":
        t = text.strip()
        if t not in ("true", "false", "1", "0"):
            raise error(file, "Parameter", name, f"value {text!r} is not a Boolean (true/false)")
        return t in ("true", "1")
    return text


# ------------------------------------------------------------------------------------ units


def parse_units(parent: ET.Element | None, file: str) -> list[Unit]:
    """The ``ssc:Unit`` children of a ``Units`` element (None: no units)."""
    units: list[Unit] = []
    if parent is None:
        return units
    for u in parent.findall(q(SSC_NS, "Unit")):
        name = u.get("name")
        if not name:
            raise error(file, "Unit", None, "has no name")
        if any(x.name == name for x in units):
            raise error(file, "Unit", name, "is defined twice")
        base: dict[str, float] = {}
        bu = u.find(q(SSC_NS, "BaseUnit"))
        if bu is None:
            raise error(file, "Unit", name, "has no ssc:BaseUnit")
        for attr, text in bu.attrib.items():
            if attr not in BASE_UNIT_ATTRIBUTES:
                raise error(file, "Unit", name, f"unknown BaseUnit attribute {attr!r}")
            try:
                base[attr] = int(text) if attr in BASE_UNIT_EXPONENTS else float(text)
            except ValueError:
                raise error(file, "Unit", name, f"BaseUnit {attr}={text!r} is not a number") from None
        units.append(Unit(name, base))
    return units


def units_element(tag: str, units: Iterable[Unit]) -> ET.Element:
    """A ``Units`` element (``tag`` = its qualified name) with one ``ssc:Unit`` per unit."""
    el = ET.Element(tag)
    for u in units:
        ue = ET.SubElement(el, q(SSC_NS, "Unit"), {"name": u.name})
        attrs = {}
        for k, v in u.base.items():
            attrs[k] = str(int(v)) if k in BASE_UNIT_EXPONENTS else repr(float(v))
        ET.SubElement(ue, q(SSC_NS, "BaseUnit"), attrs)
    return el


# ------------------------------------------------------------------------------------ sets


def parse_parameter_set(root: ET.Element, file: str, known_units: Iterable[str] = ()) -> ParameterSet:
    """A :class:`ParameterSet` from an ``ssv:ParameterSet`` element.

    ``file`` names the source in messages; ``known_units``: unit names defined outside the set
    that its Reals may use (for a set inline in an SSD: the SSD's units).
    """
    if root.tag != q(SSV_NS, "ParameterSet"):
        raise error(file, "root element", root.tag, "expected ssv:ParameterSet "
                    f"(namespace {SSV_NS})")
    name = root.get("name")
    if name is None:
        raise error(file, "ssv:ParameterSet", None, "has no name")
    version = root.get("version", "")
    if not version.startswith("1."):
        raise error(file, "ssv:ParameterSet", name, f"version {version!r} is not SSP 1.x")
    meta = {f: root.get(a) for f, a in METADATA}
    units = parse_units(root.find(q(SSV_NS, "Units")), file)
    unit_names = {u.name for u in units} | set(known_units)
    params: list[Parameter] = []
    seen: set[str] = set()
    plist = root.find(q(SSV_NS, "Parameters"))
    for el in plist if plist is not None else ():
        if el.tag != q(SSV_NS, "Parameter"):
            raise error(file, "ssv:Parameters", name, f"unexpected element {el.tag}")
        pname = el.get("name")
        if not pname:
            raise error(file, "Parameter", None, "has no name")
        if pname in seen:
            raise error(file, "Parameter", pname, "is defined twice")
        seen.add(pname)
        values = [c for c in el if c.tag.startswith(f"{{{SSV_NS}}}") and not c.tag.endswith("}Annotations")]
        if len(values) != 1:
            raise error(file, "Parameter", pname, "must have exactly one value element (ssv:Real, ...)")
        kind = values[0].tag.split("}")[1]
        if kind not in TYPES:
            raise error(file, "Parameter", pname, f"ssv:{kind} values are not supported "
                        f"(supported: {', '.join(TYPES)})")
        unit = values[0].get("unit") if kind == "Real" else None
        if unit is not None and unit not in unit_names:
            raise error(file, "Parameter", pname, f"unit {unit!r} is not defined in the file's Units")
        params.append(Parameter(pname, kind, _parse_value(kind, values[0].get("value"), file, pname),
                                unit, el.get("description")))
    return ParameterSet(name=name, parameters=params, units=units, version=version, **meta)


def parse_ssv(text: str | bytes, file: str = "<ssv>") -> ParameterSet:
    """A :class:`ParameterSet` from the text of an ``.ssv`` file."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise error(file, "XML", None, f"not well-formed: {e}") from None
    return parse_parameter_set(root, file)


def read_ssv(path: str | Path) -> ParameterSet:
    """Read an ``.ssv`` file (at most ``archives.LIMITS.xml_bytes``)."""
    from ejcosim.formats.limits import LIMITS, read_file

    return parse_ssv(read_file(path, LIMITS.xml_bytes, "an .ssv file"), str(path))


def parameter_set_element(ps: ParameterSet) -> ET.Element:
    """The ``ssv:ParameterSet`` element of a set (explicit prefixes, fixed attribute order)."""
    attrs = {"version": ps.version, "name": ps.name}
    for f, a in METADATA:
        v = getattr(ps, f)
        if v is not None:
            attrs[a] = v
    root = ET.Element(q(SSV_NS, "ParameterSet"), attrs)
    plist = ET.SubElement(root, q(SSV_NS, "Parameters"))
    for p in ps.parameters:
        if p.type not in TYPES:
            raise ValueError(f"parameter {p.name!r}: unsupported type {p.type!r}")
        pattrs = {"name": p.name}
        if p.description is not None:
            pattrs["description"] = p.description
        el = ET.SubElement(plist, q(SSV_NS, "Parameter"), pattrs)
        vattrs = {"value": format_value(p)}
        if p.unit is not None:
            vattrs["unit"] = p.unit
        ET.SubElement(el, q(SSV_NS, p.type), vattrs)
    if ps.units:
        root.append(units_element(q(SSV_NS, "Units"), ps.units))
    return root


def xml_document(root: ET.Element) -> str:
    """An indented UTF-8 XML document of ``root`` (declaration included, trailing newline)."""
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def ssv_string(ps: ParameterSet) -> str:
    """The ``.ssv`` document of a set (deterministic)."""
    return xml_document(parameter_set_element(ps))


def write_ssv(ps: ParameterSet, path: str | Path) -> Path:
    """Write a set as an ``.ssv`` file (parent folders created); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(ssv_string(ps), encoding="utf-8")
    return path
