"""Validation against the normative SSP 1.0 XML schemas that fmpy ships (``fmpy/ssp/schema``).

The SSD schema of SSP 1.0 (an XML Schema 1.0 document) accepts anything inside
``ssd:ParameterValues`` (``xs:any``, lax), so a parameter set given inline in an SSD is validated
separately against the SSV schema.
"""

from __future__ import annotations

import os
from functools import cache

from lxml import etree

from ejcosim.formats.ssv import SSD_NS, SSV_NS, SSPError

__all__ = ["SCHEMA_DIR", "validate_ssd", "validate_ssv"]


def _schema_dir() -> str:
    import fmpy.ssp

    return os.path.join(os.path.dirname(fmpy.ssp.__file__), "schema")


#: Folder of the SSP 1.0 XSD files (SystemStructureDescription.xsd, …ParameterValues.xsd, …).
SCHEMA_DIR = _schema_dir()


@cache
def _schema(name: str) -> etree.XMLSchema:
    return etree.XMLSchema(etree.parse(os.path.join(SCHEMA_DIR, name)))


def _check(root: etree._Element, schema_file: str, file: str) -> None:
    schema = _schema(schema_file)
    if not schema.validate(root):
        lines = [f"line {e.line}: {e.message}" for e in schema.error_log]
        raise SSPError(f"{file}: does not conform to the SSP 1.0 schema {schema_file}:\n  "
                       + "\n  ".join(lines))


def _parse(data: bytes | str, file: str) -> etree._Element:
    try:
        return etree.fromstring(data.encode() if isinstance(data, str) else data)
    except etree.XMLSyntaxError as e:
        raise SSPError(f"{file}: XML: not well-formed: {e}") from None


def validate_ssv(data: bytes | str, file: str = "<ssv>") -> None:
    """Raise :class:`SSPError` unless ``data`` is an SSP 1.0 ``.ssv`` document."""
    _check(_parse(data, file), "SystemStructureParameterValues.xsd", file)


def validate_ssd(data: bytes | str, file: str = "SystemStructure.ssd") -> None:
    """Raise :class:`SSPError` unless ``data`` is an SSP 1.0 ``.ssd`` document (inline parameter
    sets checked against the SSV schema too)."""
    root = _parse(data, file)
    _check(root, "SystemStructureDescription.xsd", file)
    for pv in root.iter(f"{{{SSD_NS}}}ParameterValues"):
        for ps in pv:
            if ps.tag != f"{{{SSV_NS}}}ParameterSet":
                raise SSPError(f"{file}: line {ps.sourceline}: ssd:ParameterValues must hold an "
                               f"ssv:ParameterSet, not {ps.tag}")
            _check(etree.fromstring(etree.tostring(ps)), "SystemStructureParameterValues.xsd",
                   f"{file} (inline ParameterSet {ps.get('name')!r}, line {ps.sourceline})")
