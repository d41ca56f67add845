"""The co-simulation algorithms and the Gauss–Seidel step order (SPEC 7).

- ``"jacobi"`` (libcosim's fixed-step algorithm): at each communication point t every output is
  read before any input is set; then each component gets its inputs and steps over [t, t+h].
  A component's direct feedthrough (an output that depends on an input at the same instant)
  therefore passes its input on one step late, as in libcosim, Ecos and PyFMI.
- ``"gauss-seidel"``: the components step one after the other; each takes its inputs from the
  latest outputs of its sources just before its own step.

The Gauss–Seidel order (:func:`step_order`) comes from the connection graph: a connection
A.y → B.u makes A step before B when the value it carries passes through a direct feedthrough —
A.y depends on an input of A that is itself connected (B must read A's output after A's inputs
are set), or B.u reaches a connected output of B (B passes the fresh value on). The order is
the topological order of these edges, ties broken by the given order (the order of the
components, or of the SSD's elements); a cycle of feedthroughs (an algebraic loop) is cut at
the component given first. The package's FMUs have no direct feedthrough, so their order is the
given one. An explicit ``order=`` is honoured as given; where it steps a component before a
feedthrough it reads, one :class:`OrderWarning` names the connection (its value arrives one step
late). Direct feedthrough is read from each FMU's ``ModelStructure``: the ``dependencies`` of an
output; an output without the attribute depends on every input (FMI 2.0 section 2.2.8).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any, NamedTuple

__all__ = ["ALGORITHMS", "Feedthrough", "OrderWarning", "contradictions", "feedthrough", "step_order"]

#: The algorithms (module docstring).
ALGORITHMS = ("gauss-seidel", "jacobi")


class OrderWarning(UserWarning):
    """An explicit Gauss–Seidel order steps a component before a direct feedthrough it reads."""


class Edge(NamedTuple):
    """A connection A.y → B.u that makes ``before`` step before ``after`` (module docstring)."""

    before: str  #: the source component A
    after: str  #: the destination component B
    label: str  #: the connection, ``A.y -> B.u``


def feedthrough(md: Any) -> dict[str, frozenset[str]]:
    """The direct feedthrough of an fmpy model description: output name → the names of the inputs
    it depends on at the same instant (all inputs where the output lists no ``dependencies``)."""
    inputs = frozenset(v.name for v in md.modelVariables if v.causality == "input")
    out: dict[str, frozenset[str]] = {}
    for u in md.outputs or ():
        deps = u.dependencies
        out[u.variable.name] = inputs if deps is None else frozenset(d.name for d in deps) & inputs
    return out


Feedthrough = Mapping[str, Mapping[str, frozenset[str]]]  # component -> output -> inputs


def _edges(scalars: Iterable[tuple[str, str, str, str]], through: Feedthrough) -> list[Edge]:
    """The ordering edges of the scalar connections (src, output, dst, input)."""
    scalars = list(scalars)
    connected_in = {(d, u) for _, _, d, u in scalars}
    connected_out = {(s, y) for s, y, _, _ in scalars}
    edges = []
    for s, y, d, u in scalars:
        src_through = any((s, x) in connected_in for x in through.get(s, {}).get(y, ()))
        dst_through = any(u in deps and (d, o) in connected_out for o, deps in through.get(d, {}).items())
        if (src_through or dst_through) and s != d:
            edges.append(Edge(s, d, f"{s}.{y} -> {d}.{u}"))
    return edges


def step_order(names: Sequence[str], scalars: Iterable[tuple[str, str, str, str]],
               through: Feedthrough) -> list[str]:
    """The Gauss–Seidel order of the components ``names`` (given order: the tie-break) over the
    scalar connections (source, output, destination, input) and their feedthrough
    (module docstring)."""
    edges = _edges(scalars, through)
    preds: dict[str, set[str]] = {n: set() for n in names}
    for e in edges:
        preds[e.after].add(e.before)
    order: list[str] = []
    left = list(names)
    while left:
        ready = next((n for n in left if not preds[n] - set(order)), None)
        pick = ready if ready is not None else left[0]  # an algebraic loop: cut at the first given
        order.append(pick)
        left.remove(pick)
    return order


def contradictions(order: Sequence[str], scalars: Iterable[tuple[str, str, str, str]],
                   through: Feedthrough) -> list[str]:
    """The connections whose feedthrough an explicit Gauss–Seidel ``order`` steps against (the
    destination before the source), as ``A.y -> B.u``."""
    pos = {n: i for i, n in enumerate(order)}
    return [e.label for e in _edges(scalars, through) if pos[e.after] < pos[e.before]]
