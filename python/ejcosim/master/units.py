"""The units at the two ends of a connection: passed on, converted, or refused (SPEC 7.3).

SSP 1.0 (section 5.3.5, unit conversions) and FMI 2.0 (2.2.2, ``BaseUnit``) define a unit by its
SI base-unit exponents and a factor and offset, value_SI = factor · value + offset. A connection
from an output in unit 1 to an input in unit 2 then:

- passes the value unchanged when both ends have the same unit, or neither has one;
- passes it unchanged, with one :class:`UnitWarning` naming the connection, when one end has a
  unit and the other none: FMI 2.0 leaves a variable without a ``unit`` unspecified (not
  dimensionless), the common case among suppliers' FMUs, and the unit that is given is taken
  for both ends;
- converts it, when both units have the same exponents but another factor or offset:
  value_2 = (value_1 · factor_1 + offset_1 − offset_2) / factor_2, in that order of operations
  (the compiled loop computes the same expression, so both loops give the same bits);
- refuses it (:class:`UnitMismatch`) when the exponents differ or a unit has no definition.

``"1"`` is the explicit dimensionless unit (defined or not); no unit is ``None`` or ``""``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

from ejcosim.errors import EjcosimError
from ejcosim.formats.ssv import BASE_UNIT_EXPONENTS, Unit

__all__ = ["UnitConversion", "UnitMatch", "UnitMismatch", "UnitWarning", "match_units", "unit_definitions"]


class UnitMismatch(EjcosimError, ValueError):
    """Two units a connection cannot convert between; the message says why (the caller names the
    connection and both units)."""


class UnitWarning(UserWarning):
    """A connection between a variable with a unit and one without: its value is passed on."""


class UnitConversion(NamedTuple):
    """value_to = (value_from · factor_from + offset_from − offset_to) / factor_to."""

    factor_from: float  #: factor of the source's unit to SI (SI per unit)
    offset_from: float  #: offset of the source's unit (SI)
    offset_to: float  #: offset of the destination's unit (SI)
    factor_to: float  #: factor of the destination's unit to SI (SI per unit)

    def apply(self, value: float) -> float:
        """The value in the destination's unit (the compiled loop's expression, term by term)."""
        return (value * self.factor_from + self.offset_from - self.offset_to) / self.factor_to


class UnitMatch(NamedTuple):
    """What a connection does with its value."""

    conversion: UnitConversion | None  #: None: the value passes unchanged
    note: str | None  #: the warning's text when one end has no unit, else None


#: The dimensionless unit, defined implicitly.
_ONE = Unit("1", {})


def unit_definitions(md: Any) -> dict[str, Unit]:
    """The unit definitions of an fmpy model description (FMI 2.0 or 3.0), by name, as SSP units:
    exponents as int, factor and offset only where not 1 and 0."""
    units = {}
    for u in md.unitDefinitions or ():
        b = u.baseUnit
        base: dict[str, float] = {}
        if b is not None:
            for a in BASE_UNIT_EXPONENTS:
                if getattr(b, a, 0):
                    base[a] = int(getattr(b, a))
            if b.factor != 1.0:
                base["factor"] = float(b.factor)
            if b.offset != 0.0:
                base["offset"] = float(b.offset)
        units[u.name] = Unit(u.name, base)
    return units


def _definition(name: str, defs: Mapping[str, Unit]) -> Unit | None:
    return defs.get(name) or (_ONE if name == "1" else None)


def match_units(src: str | None, src_defs: Mapping[str, Unit], dst: str | None,
                dst_defs: Mapping[str, Unit]) -> UnitMatch:
    """The transfer from an output in unit ``src`` to an input in unit ``dst`` (module docstring);
    ``src_defs``, ``dst_defs``: the unit definitions in scope at each end, by name.
    :class:`UnitMismatch` if the units cannot be converted."""
    src, dst = src or None, dst or None
    if src is None and dst is None:
        return UnitMatch(None, None)
    if src is None or dst is None:
        return UnitMatch(None, f"unit {src or 'none'!r} -> {dst or 'none'!r}: one end has no unit, "
                               f"the value is passed on unchanged (as {src or dst!r})")
    a, b = _definition(src, src_defs), _definition(dst, dst_defs)
    if src == dst:
        if a is not None and b is not None and a.dimension() != b.dimension():
            raise UnitMismatch(f"{src!r} is defined as {a.base} at the source but as {b.base} at the "
                               "destination")
        return UnitMatch(None, None)
    for name, d in ((src, a), (dst, b)):
        if d is None:
            raise UnitMismatch(f"{name!r} has no unit definition, so it cannot be converted")
    da, db = a.dimension(), b.dimension()
    n = len(BASE_UNIT_EXPONENTS)
    if da[:n] != db[:n]:
        raise UnitMismatch(f"incompatible units ({a.base} vs {b.base})")
    (fa, oa), (fb, ob) = da[n:], db[n:]
    if (fa, oa) == (fb, ob):
        return UnitMatch(None, None)
    if not fb or not fa:
        raise UnitMismatch("a factor of 0 cannot be converted")
    return UnitMatch(UnitConversion(fa, oa, ob, fb), None)
