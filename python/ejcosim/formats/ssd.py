"""SSP 1.0 system structure descriptions (``.ssd``) as plain data classes, with a parser and a writer.

One flat system of FMU components (what the package's closed loop is, and what the master runs):

- :class:`SystemStructure` — the ``ssd:SystemStructureDescription``: name, metadata, the
  :class:`Component` list (``ssd:Elements``), the :class:`Connection` list, the unit definitions
  (``ssd:Units``) and the :class:`DefaultExperiment`;
- :class:`Component` — ``source`` (``resources/<id>.fmu``), its :class:`Connector` list (name =
  FMU variable, kind, type and unit) and its :class:`ParameterBinding` list (an ``.ssv`` file by
  ``source``, or a :class:`~ejcosim.formats.ssv.ParameterSet` inline), applied in order, later
  bindings overriding earlier ones (SSP 1.0, TParameterBindings);
- :class:`DefaultExperiment` — start/stop time and the fixed step, written as the Open
  Simulation Platform annotation ``osp:FixedStepAlgorithm baseStepSize`` that libcosim reads.

Everything is written with explicit ``ssd:``/``ssc:``/``ssv:``/``osp:`` prefixes and
``version="1.0"`` (libcosim matches prefixed tag names literally). The parser refuses, naming the
file, element and name, what it would otherwise have to ignore and what changes the meaning of
the system: nested systems, system-level connectors, signal dictionaries, connection
transformations, parameter mappings, prefixed or component-relative bindings, an unknown
algorithm annotation. Geometry and other annotations carry no simulation meaning and are skipped.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

from ejcosim.formats.ssv import (
    METADATA,
    OSP_NS,
    SSC_NS,
    SSD_NS,
    ParameterSet,
    Unit,
    error,
    parameter_set_element,
    parse_parameter_set,
    parse_units,
    q,
    units_element,
    xml_document,
)

__all__ = [
    "Component", "Connection", "Connector", "DefaultExperiment", "ParameterBinding",
    "SystemStructure", "parse_ssd", "ssd_string",
]

FMU_TYPE = "application/x-fmu-sharedlibrary"
PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"
#: Connector kinds of SSP 1.0 and the FMI 2.0 causality each one stands for.
KINDS = ("input", "output", "parameter", "calculatedParameter", "inout")
OSP_ANNOTATION = "com.opensimulationplatform"


@dataclass
class Connector:
    """An ``ssd:Connector``: ``name`` is the FMU variable (``theta_M[1]``); ``type`` Real,
    Integer, Boolean or String (None: no type element); ``unit`` for Reals (None: the FMU's)."""

    name: str
    kind: str
    type: str | None = None
    unit: str | None = None
    description: str | None = None


@dataclass
class ParameterBinding:
    """An ``ssd:ParameterBinding``: a parameter set from ``source`` (a path relative to the SSD,
    e.g. ``parameters/TV800_nominal.ssv``) or given inline in ``values``."""

    source: str | None = None
    values: ParameterSet | None = None
    description: str | None = None

    @property
    def label(self) -> str:
        """How messages name the binding: its source, or ``inline 'set name'``."""
        if self.source is not None:
            return self.source
        return f"inline {self.values.name!r}" if self.values is not None else "empty"


@dataclass
class Component:
    """An ``ssd:Component``: an FMU (``source``) with its connectors and parameter bindings."""

    name: str
    source: str
    connectors: list[Connector] = field(default_factory=list)
    bindings: list[ParameterBinding] = field(default_factory=list)
    type: str = FMU_TYPE
    implementation: str | None = "CoSimulation"
    description: str | None = None

    def connector(self, name: str) -> Connector | None:
        """The connector called ``name``, or None."""
        return next((c for c in self.connectors if c.name == name), None)


@dataclass
class Connection:
    """An ``ssd:Connection`` from ``start_element.start_connector`` to ``end_element.end_connector``."""

    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    description: str | None = None

    def __str__(self) -> str:
        return f"{self.start_element}.{self.start_connector} -> {self.end_element}.{self.end_connector}"


@dataclass
class DefaultExperiment:
    """``ssd:DefaultExperiment``: times (s) and the fixed communication step (s), the latter in
    the ``osp:FixedStepAlgorithm baseStepSize`` annotation."""

    start_time: float | None = None
    stop_time: float | None = None
    step_size: float | None = None
    worker_threads: int | None = None  #: osp:FixedStepAlgorithm numWorkerThreads (libcosim only)


@dataclass
class SystemStructure:
    """An ``ssd:SystemStructureDescription`` holding one flat ``ssd:System`` of components."""

    name: str
    system: str
    components: list[Component] = field(default_factory=list)
    connections: list[Connection] = field(default_factory=list)
    units: list[Unit] = field(default_factory=list)
    default_experiment: DefaultExperiment | None = None
    version: str = "1.0"
    system_description: str | None = None
    id: str | None = None
    description: str | None = None
    author: str | None = None
    fileversion: str | None = None
    copyright: str | None = None
    license: str | None = None
    generation_tool: str | None = None
    generation_date: str | None = None

    def component(self, name: str) -> Component | None:
        """The component called ``name``, or None."""
        return next((c for c in self.components if c.name == name), None)

    def unit(self, name: str) -> Unit | None:
        """The unit definition called ``name``, or None."""
        return next((u for u in self.units if u.name == name), None)


# ------------------------------------------------------------------------------------ parse


def _local(el: ET.Element) -> str:
    return el.tag.split("}")[-1]


def _float(el: ET.Element, attr: str, file: str, element: str, name: str | None) -> float | None:
    text = el.get(attr)
    if text is None:
        return None
    try:
        x = float(text)
    except ValueError:
        raise error(file, element, name, f"{attr}={text!r} is not a number") from None
    if not math.isfinite(x):
        raise error(file, element, name, f"{attr}={text!r} is not a finite number")
    return x


def _unsupported(el: ET.Element, allowed: tuple[str, ...], file: str, element: str, name: str | None) -> None:
    """Refuse children of ``el`` other than ``allowed`` (local names in the ssd/ssc namespaces)."""
    for child in el:
        if _local(child) not in allowed:
            raise error(file, element, name, f"ssd element {_local(child)!r} is not supported by ejcosim")


def _parse_connector(el: ET.Element, file: str, comp: str) -> Connector:
    name = el.get("name")
    if not name:
        raise error(file, "Connector", None, f"of Component {comp!r} has no name")
    kind = el.get("kind", "")
    if kind not in KINDS:
        raise error(file, "Connector", name, f"of Component {comp!r}: kind {kind!r} is not one of {KINDS}")
    ctype, unit = None, None
    for child in el:
        tag = _local(child)
        if child.tag.startswith(f"{{{SSC_NS}}}") and tag in ("Real", "Integer", "Boolean", "String"):
            ctype = tag
            unit = child.get("unit") if tag == "Real" else None
        elif child.tag.startswith(f"{{{SSC_NS}}}") and tag in ("Enumeration", "Binary"):
            raise error(file, "Connector", name, f"of Component {comp!r}: ssc:{tag} connectors are not "
                        "supported")
        elif tag not in ("ConnectorGeometry", "Annotations"):
            raise error(file, "Connector", name, f"of Component {comp!r}: unexpected element {tag!r}")
    return Connector(name, kind, ctype, unit, el.get("description"))


def _parse_binding(el: ET.Element, file: str, comp: str, unit_names: set[str]) -> ParameterBinding:
    where = f"of Component {comp!r}"
    btype = el.get("type", PARAMETER_SET_TYPE)
    label = el.get("source") or "inline"
    if btype != PARAMETER_SET_TYPE:
        raise error(file, "ParameterBinding", label, f"{where}: type {btype!r} is not supported "
                    f"(only {PARAMETER_SET_TYPE})")
    if el.get("prefix"):
        raise error(file, "ParameterBinding", label, f"{where}: prefix {el.get('prefix')!r} is not supported")
    if el.get("sourceBase", "SSD") != "SSD":
        raise error(file, "ParameterBinding", label, f"{where}: sourceBase {el.get('sourceBase')!r} is not "
                    "supported (only SSD: sources relative to the SSD)")
    values = None
    for child in el:
        tag = _local(child)
        if tag == "ParameterValues":
            sets = [c for c in child]
            if len(sets) != 1:
                raise error(file, "ParameterBinding", label, f"{where}: ssd:ParameterValues must hold "
                            "exactly one ssv:ParameterSet")
            values = parse_parameter_set(sets[0], f"{file} (inline in Component {comp!r})", unit_names)
        elif tag == "ParameterMapping":
            raise error(file, "ParameterBinding", label, f"{where}: ssd:ParameterMapping is not supported "
                        "(parameter names must be the FMU variable names)")
        elif tag != "Annotations":
            raise error(file, "ParameterBinding", label, f"{where}: unexpected element {tag!r}")
    source = el.get("source")
    if source is not None and values is not None:
        raise error(file, "ParameterBinding", label, f"{where}: has both a source and inline values")
    if source is None and values is None:
        raise error(file, "ParameterBinding", label, f"{where}: has neither a source nor inline values")
    return ParameterBinding(source, values, el.get("description"))


def _parse_component(el: ET.Element, file: str, unit_names: set[str]) -> Component:
    name = el.get("name")
    if not name:
        raise error(file, "Component", None, "has no name")
    source = el.get("source")
    if not source:
        raise error(file, "Component", name, "has no source")
    conns: list[Connector] = []
    bindings: list[ParameterBinding] = []
    for child in el:
        tag = _local(child)
        if tag == "Connectors":
            for c in child:
                conn = _parse_connector(c, file, name)
                if any(x.name == conn.name for x in conns):
                    raise error(file, "Connector", conn.name, f"of Component {name!r} is declared twice")
                conns.append(conn)
        elif tag == "ParameterBindings":
            bindings = [_parse_binding(b, file, name, unit_names) for b in child]
        elif tag == "Annotations":
            for ann in child:
                if ann.get("type") == OSP_ANNOTATION and len(ann):
                    raise error(file, "Component", name, f"osp annotation {_local(ann[0])!r} (e.g. a step "
                                "size hint) is not supported: every component steps at the base step")
        elif tag != "ElementGeometry":
            raise error(file, "Component", name, f"unexpected element {tag!r}")
    return Component(name, source, conns, bindings, el.get("type", FMU_TYPE), el.get("implementation"),
                     el.get("description"))


def _parse_default_experiment(el: ET.Element, file: str) -> DefaultExperiment:
    de = DefaultExperiment(_float(el, "startTime", file, "DefaultExperiment", None),
                           _float(el, "stopTime", file, "DefaultExperiment", None))
    ann = el.find(q(SSD_NS, "Annotations"))
    for a in ann if ann is not None else ():
        if a.get("type") != OSP_ANNOTATION:
            continue
        algorithms = a.find(q(OSP_NS, "Algorithm"))
        for alg in algorithms if algorithms is not None else ():
            if alg.tag != q(OSP_NS, "FixedStepAlgorithm"):
                raise error(file, "DefaultExperiment", None, f"algorithm {_local(alg)!r} is not supported "
                            "(only osp:FixedStepAlgorithm)")
            de.step_size = _float(alg, "baseStepSize", file, "osp:FixedStepAlgorithm", None)
            if de.step_size is None:
                raise error(file, "osp:FixedStepAlgorithm", None, "has no baseStepSize")
            threads = alg.get("numWorkerThreads")
            if threads is not None:
                try:
                    de.worker_threads = int(threads)
                except ValueError:
                    raise error(file, "osp:FixedStepAlgorithm", None,
                                f"numWorkerThreads={threads!r} is not an integer") from None
    return de


def parse_ssd(text: str | bytes, file: str = "SystemStructure.ssd") -> SystemStructure:
    """A :class:`SystemStructure` from the text of an ``.ssd`` file (no schema check here: see
    :func:`ejcosim.formats.schema.validate_ssd`)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise error(file, "XML", None, f"not well-formed: {e}") from None
    if root.tag != q(SSD_NS, "SystemStructureDescription"):
        raise error(file, "root element", root.tag, f"expected ssd:SystemStructureDescription ({SSD_NS})")
    name = root.get("name", "")
    version = root.get("version", "")
    if not version.startswith("1."):
        raise error(file, "SystemStructureDescription", name, f"version {version!r} is not SSP 1.x")
    units = parse_units(root.find(q(SSD_NS, "Units")), file)
    unit_names = {u.name for u in units}
    system = root.find(q(SSD_NS, "System"))
    if system is None:
        raise error(file, "SystemStructureDescription", name, "has no ssd:System")
    sname = system.get("name", "")
    comps: list[Component] = []
    conns: list[Connection] = []
    for child in system:
        tag = _local(child)
        if tag == "Elements":
            for e in child:
                if _local(e) != "Component":
                    raise error(file, f"ssd:{_local(e)}", e.get("name"), "is not supported (only FMU "
                                "components in one flat system)")
                comp = _parse_component(e, file, unit_names)
                if any(c.name == comp.name for c in comps):
                    raise error(file, "Component", comp.name, "is declared twice")
                comps.append(comp)
        elif tag == "Connections":
            for c in child:
                label = f"{c.get('startElement')}.{c.get('startConnector')} -> " \
                        f"{c.get('endElement')}.{c.get('endConnector')}"
                for t in c:
                    if _local(t) not in ("ConnectionGeometry", "Annotations"):
                        raise error(file, "Connection", label, f"ssc:{_local(t)} is not supported "
                                    "(connections must be plain: same type and unit at both ends)")
                if c.get("startElement") is None or c.get("endElement") is None:
                    raise error(file, "Connection", label, "system-level connectors are not supported "
                                "(startElement and endElement are required)")
                if c.get("suppressUnitConversion") not in (None, "false"):
                    raise error(file, "Connection", label, "suppressUnitConversion is not supported")
                conns.append(Connection(c.get("startElement", ""), c.get("startConnector", ""),
                                        c.get("endElement", ""), c.get("endConnector", ""),
                                        c.get("description")))
        elif tag == "Connectors":
            raise error(file, "System", sname, "system-level connectors are not supported")
        elif tag in ("SignalDictionaries",):
            raise error(file, "System", sname, f"ssd:{tag} is not supported")
        elif tag == "ParameterBindings":
            raise error(file, "System", sname, "system-level parameter bindings are not supported "
                        "(bind parameters to the components)")
        elif tag not in ("ElementGeometry", "SystemGeometry", "GraphicalElements", "Annotations"):
            raise error(file, "System", sname, f"unexpected element {tag!r}")
    de_el = root.find(q(SSD_NS, "DefaultExperiment"))
    meta = {f: root.get(a) for f, a in METADATA}
    return SystemStructure(
        name=name, system=sname, components=comps, connections=conns, units=units,
        default_experiment=_parse_default_experiment(de_el, file) if de_el is not None else None,
        version=version, system_description=system.get("description"), **meta,
    )


# ------------------------------------------------------------------------------------ write


def _put(attrs: dict[str, str], key: str, value: object) -> None:
    if value is not None:
        attrs[key] = value if isinstance(value, str) else repr(float(value))  # type: ignore[arg-type]


def ssd_element(s: SystemStructure) -> ET.Element:
    """The ``ssd:SystemStructureDescription`` element of ``s`` (schema element order)."""
    attrs = {"version": s.version, "name": s.name}
    for f, a in METADATA:
        _put(attrs, a, getattr(s, f))
    root = ET.Element(q(SSD_NS, "SystemStructureDescription"), attrs)
    sattrs = {"name": s.system}
    _put(sattrs, "description", s.system_description)
    system = ET.SubElement(root, q(SSD_NS, "System"), sattrs)
    if s.components:
        elements = ET.SubElement(system, q(SSD_NS, "Elements"))
        for c in s.components:
            cattrs = {"name": c.name, "type": c.type, "source": c.source}
            _put(cattrs, "implementation", c.implementation)
            _put(cattrs, "description", c.description)
            ce = ET.SubElement(elements, q(SSD_NS, "Component"), cattrs)
            if c.connectors:
                cs = ET.SubElement(ce, q(SSD_NS, "Connectors"))
                for k in c.connectors:
                    kattrs = {"name": k.name, "kind": k.kind}
                    _put(kattrs, "description", k.description)
                    ke = ET.SubElement(cs, q(SSD_NS, "Connector"), kattrs)
                    if k.type is not None:
                        tattrs: dict[str, str] = {}
                        _put(tattrs, "unit", k.unit)
                        ET.SubElement(ke, q(SSC_NS, k.type), tattrs)
            if c.bindings:
                bs = ET.SubElement(ce, q(SSD_NS, "ParameterBindings"))
                for b in c.bindings:
                    battrs: dict[str, str] = {}
                    _put(battrs, "description", b.description)
                    _put(battrs, "source", b.source)
                    be = ET.SubElement(bs, q(SSD_NS, "ParameterBinding"), battrs)
                    if b.values is not None:
                        pv = ET.SubElement(be, q(SSD_NS, "ParameterValues"))
                        pv.append(parameter_set_element(b.values))
    if s.connections:
        conns = ET.SubElement(system, q(SSD_NS, "Connections"))
        for c in s.connections:
            a = {"startElement": c.start_element, "startConnector": c.start_connector,
                 "endElement": c.end_element, "endConnector": c.end_connector}
            _put(a, "description", c.description)
            ET.SubElement(conns, q(SSD_NS, "Connection"), a)
    if s.units:
        root.append(units_element(q(SSD_NS, "Units"), s.units))
    de = s.default_experiment
    if de is not None:
        dattrs: dict[str, str] = {}
        _put(dattrs, "startTime", de.start_time)
        _put(dattrs, "stopTime", de.stop_time)
        de_el = ET.SubElement(root, q(SSD_NS, "DefaultExperiment"), dattrs)
        if de.step_size is not None:
            ann = ET.SubElement(ET.SubElement(de_el, q(SSD_NS, "Annotations")), q(SSC_NS, "Annotation"),
                                {"type": OSP_ANNOTATION})
            fattrs = {"baseStepSize": repr(float(de.step_size))}
            if de.worker_threads is not None:
                fattrs["numWorkerThreads"] = str(int(de.worker_threads))
            ET.SubElement(ET.SubElement(ann, q(OSP_NS, "Algorithm")), q(OSP_NS, "FixedStepAlgorithm"), fattrs)
    return root


def ssd_string(s: SystemStructure) -> str:
    """The ``.ssd`` document of ``s`` (deterministic; the namespaces in use declared on the root)."""
    return xml_document(ssd_element(s))
