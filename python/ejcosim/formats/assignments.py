"""The ``Component.variable=value`` assignments of ``--set`` options: parsed into typed values and
grouped by component (shared by the commands, the stability set-up and the sweeps)."""

from __future__ import annotations

from collections.abc import Iterable

from ejcosim.errors import UsageError

__all__ = ["parse_assignment", "set_options"]


def parse_assignment(text: str) -> tuple[str, str, object]:
    """``Component.variable=value`` → (component, variable, value); value: bool, int, float or a
    comma-separated list of numbers (for an array variable). Raises ValueError naming the text."""
    lhs, sep, rhs = text.partition("=")
    comp, dot, var = lhs.partition(".")
    if not sep or not dot or not comp or not var:
        raise UsageError(f"--set {text!r}: expected Component.variable=value")

    def one(v: str) -> object:
        low = v.strip().lower()
        if low in ("true", "false"):
            return low == "true"
        try:
            return int(v)
        except ValueError:
            try:
                return float(v)
            except ValueError:
                raise UsageError(f"--set {text!r}: {v!r} is not a number or true/false") from None

    parts = rhs.split(",")
    return comp, var, one(parts[0]) if len(parts) == 1 else [one(v) for v in parts]


def set_options(texts: Iterable[str] | None) -> dict[str, dict[str, object]]:
    """The ``--set COMP.VAR=VALUE`` options as component → {variable: value}, later ones win."""
    params: dict[str, dict[str, object]] = {}
    for text in texts or []:
        comp, var, value = parse_assignment(text)
        params.setdefault(comp, {})[var] = value
    return params
