"""What a sweep is: a base system, variables with ranges, figures of merit (the spec file).

A spec is a TOML or JSON file (or the same structure as a dict)::

    figures = ["residual_vibration", "tip_error", "settling_time", "peak_command"]

    [base]
    system = "closed-loop"        # the built-in closed loop, or the path of an .ssp / .ssd
    experiment = "ptp"            # what the figures are computed on: "ptp" or "cp"
    stop_time = 2.1               # s; default: two PTP cycles (ptp), the SSD's stopTime, or 3 s (cp)
    [base.parameters.MotionController]
    enable_FF = true              # fixed overrides on top of the system's own values

    [sampling]
    samples = 64                  # Monte-Carlo samples per grid point (random variables only)
    seed = 2026                   # sample s draws from SeedSequence(seed, spawn_key=(s,))

    [[variable]]                  # random: a named distribution around the nominal value
    name = "k_G"                  # FMU variable (array base name or scalar)
    components = ["ElasticJointRobot"]        # plant only; add "MotionController" for its model too
    elements = [1, 2, 3, 4, 5, 6]             # array elements (default: all), one draw each
    distribution = "uniform"      # uniform | normal | triangular | loguniform
    relative = 0.15               # ±15 % (uniform, triangular: half-width; normal: sigma;
                                  #        loguniform: from x/(1+r) to x(1+r))

    [[variable]]                  # grid: the listed values, crossed with the other grid variables
    name = "enable_TVFB"
    components = ["MotionController"]
    values = [true, false]        # or factors = [0.8, 1.0, 1.2] (× nominal), or range = [lo, hi] + steps = n

A random variable may give ``low``/``high`` (absolute, uniform/triangular/loguniform) or ``mean``
and ``sigma`` (absolute, normal) instead of ``relative``; ``common = true`` draws one relative factor for all
its elements instead of one per element. Relative draws are factors: each component gets its own
nominal value times the same factor (the same value when the nominals agree, as by default);
absolute draws set the same value on every listed component.

The variants are the grid points (product of the grid variables, in spec order; one point if there
are none) times the samples (1 if there is no random variable): variant ``v = g · samples + s``.
The draws of sample ``s`` depend only on (seed, s) and the random variables, so every grid point
sees the same sampled plants (common random numbers: TVFB on and off are compared on the same
plants).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

from ejcosim.errors import UsageError
from ejcosim.master.execution import ALGORITHMS

__all__ = ["DISTRIBUTIONS", "FIGURES", "SpecError", "SweepSpec", "Variable", "Variant",
           "canonical_hash", "load_spec", "parse_spec"]

#: Named distributions of random variables.
DISTRIBUTIONS = ("uniform", "normal", "triangular", "loguniform")
#: Named figures of merit (columns: :data:`ejcosim.sweep.figures.COLUMNS`).
FIGURES = ("residual_vibration", "tip_error", "settling_time", "peak_command", "cp_path")
EXPERIMENTS = ("ptp", "cp")


class SpecError(UsageError):
    """A sweep spec is invalid; the message names the file and the field."""


@dataclass(frozen=True)
class Variable:
    """One swept variable (see the module docstring for the fields)."""

    name: str  #: FMU variable name: array base name (``k_G``) or scalar (``enable_TVFB``, ``k_G[2]``)
    components: tuple[str, ...]  #: components it is set on
    label: str  #: column prefix in the results table (default: ``name``)
    elements: tuple[int, ...] | None = None  #: 1-based array elements; None: a scalar or all elements
    distribution: str | None = None  #: random: one of DISTRIBUTIONS; None for a grid variable
    relative: float | None = None  #: random: relative half-width / sigma (fraction of nominal)
    low: float | None = None  #: random, absolute: lower bound (unit of the FMU variable)
    high: float | None = None  #: random, absolute: upper bound
    sigma: float | None = None  #: random, absolute normal: standard deviation
    common: bool = False  #: random: one factor for all elements
    values: tuple[Any, ...] | None = None  #: grid: absolute values (a list value = the whole array)
    factors: tuple[float, ...] | None = None  #: grid: factors on the nominal value
    mean: float | None = None  #: random, absolute normal: mean (unit of the FMU variable)

    @property
    def random(self) -> bool:
        """True for a Monte-Carlo variable, False for a grid variable."""
        return self.distribution is not None

    @property
    def is_relative(self) -> bool:
        """True if the value is a factor on each component's nominal value."""
        return self.factors is not None or self.relative is not None


@dataclass(frozen=True)
class Variant:
    """One run of a sweep: its index, sample, seed and the values of every variable."""

    index: int  #: variant number v = grid_point · samples + sample
    grid_point: int  #: index of the grid point (0 without grid variables)
    sample: int  #: Monte-Carlo sample index (0 without random variables)
    seed: int  #: the spec's seed (the draws of the sample are SeedSequence(seed, spawn_key=(sample,)))
    #: per variable label: the value (grid) or the factor/value per element (random, tuple)
    values: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, validated sweep spec."""

    system: str  #: "closed-loop" or the path of an .ssp / .ssd
    experiment: str  #: "ptp" or "cp"
    stop_time: float | None  #: s; None: the default of the experiment / SSD
    parameters: dict[str, dict[str, Any]]  #: base overrides, component → {variable: value}
    variables: tuple[Variable, ...]
    figures: tuple[str, ...]
    samples: int  #: Monte-Carlo samples per grid point
    seed: int
    source: str = ""  #: the spec file (for messages)
    algorithm: str = "gauss-seidel"  #: master algorithm

    @property
    def grid_variables(self) -> list[Variable]:
        """The grid variables, in spec order."""
        return [v for v in self.variables if not v.random]

    @property
    def random_variables(self) -> list[Variable]:
        """The Monte-Carlo variables, in spec order."""
        return [v for v in self.variables if v.random]

    def grid_points(self) -> list[tuple[Any, ...]]:
        """Every combination of the grid variables' values (factors), in spec order."""
        axes = [v.values if v.values is not None else v.factors for v in self.grid_variables]
        return list(itertools.product(*axes)) if axes else [()]

    @property
    def n_samples(self) -> int:
        """Samples per grid point: ``samples`` if there is a random variable, else 1."""
        return self.samples if self.random_variables else 1

    def variants(self) -> list[Variant]:
        """All variants, in index order (module docstring)."""
        draws = [self.draw(s) for s in range(self.n_samples)]
        out = []
        for g, point in enumerate(self.grid_points()):
            for s in range(self.n_samples):
                values = {v.label: x for v, x in zip(self.grid_variables, point)}
                values.update(draws[s])
                out.append(Variant(g * self.n_samples + s, g, s, self.seed, values))
        return out

    def draw(self, sample: int) -> dict[str, tuple[float, ...]]:
        """The random variables' draws of one sample: label → one value per element (factors
        for relative variables). Depends only on (seed, sample) and the random variables."""
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(sample,)))
        out: dict[str, tuple[float, ...]] = {}
        for v in self.random_variables:
            n = 1 if v.common or v.elements is None else len(v.elements)
            x = _sample(rng, v, n)
            if v.common and v.elements is not None:
                x = np.repeat(x, len(v.elements))
            out[v.label] = tuple(float(a) for a in x)
        return out

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able form of the spec (what :func:`parse_spec` reads back)."""
        d = asdict(self)
        d.pop("source")
        return d


def _sample(rng: np.random.Generator, v: Variable, n: int) -> np.ndarray:
    """n draws of a random variable: factors (relative) or values (absolute)."""
    r = v.relative
    if v.distribution == "uniform":
        lo, hi = (1 - r, 1 + r) if r is not None else (v.low, v.high)
        return rng.uniform(lo, hi, n)
    if v.distribution == "normal":
        return rng.normal(1.0, r, n) if r is not None else rng.normal(v.mean, v.sigma, n)
    if v.distribution == "triangular":
        lo, hi = (1 - r, 1 + r) if r is not None else (v.low, v.high)
        return rng.triangular(lo, 0.5 * (lo + hi), hi, n)
    lo, hi = (1 / (1 + r), 1 + r) if r is not None else (v.low, v.high)  # loguniform
    return np.exp(rng.uniform(math.log(lo), math.log(hi), n))


def canonical_hash(obj: Any) -> str:
    """SHA-256 (hex) of the canonical JSON of obj (sorted keys, exact float reprs)."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


# ------------------------------------------------------------------------------- parsing


def load_spec(path: str | Path) -> SweepSpec:
    """Read a sweep spec from a ``.toml`` or ``.json`` file; relative system paths are taken
    relative to the spec file's folder if they exist there, else to the working directory."""
    path = Path(path)
    text = path.read_text()  # a missing or unreadable file: the OSError names the path
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as e:
        kind = "JSON" if path.suffix.lower() == ".json" else "TOML"
        raise SpecError(f"{path}: not valid {kind}: {e}") from None
    system = data.get("base", {}).get("system", "closed-loop") if isinstance(data.get("base"), dict) else None
    if isinstance(system, str) and system != "closed-loop" and not Path(system).is_absolute():
        near = path.parent / system
        if near.exists():
            data["base"]["system"] = str(near)
    return parse_spec(data, str(path))


def _get(d: Mapping[str, Any], key: str, kinds: type | tuple[type, ...], where: str,
         default: Any = None) -> Any:
    """d[key] checked to be of ``kinds`` (bool is never a number), or default if absent."""
    if key not in d:
        return default
    x = d[key]
    numeric = kinds in (int, float) or (isinstance(kinds, tuple) and (int in kinds or float in kinds))
    if (numeric and isinstance(x, bool)) or not isinstance(x, kinds):
        raise SpecError(f"{where}.{key}: {x!r} is not {_kind_name(kinds)}")
    return x


def _kind_name(kinds: type | tuple[type, ...]) -> str:
    ks = kinds if isinstance(kinds, tuple) else (kinds,)
    return " or ".join({int: "an integer", float: "a number", str: "a string", bool: "true/false",
                        list: "a list", dict: "a table"}.get(k, k.__name__) for k in ks)


def parse_spec(data: Mapping[str, Any], source: str = "<spec>") -> SweepSpec:
    """Validate a spec given as a dict (the TOML/JSON structure; module docstring)."""
    known = {"base", "sampling", "variable", "variables", "figures"}
    for k in data:
        if k not in known:
            raise SpecError(f"{source}: unknown field {k!r} (fields: {', '.join(sorted(known))})")
    base = _get(data, "base", dict, source, {})
    for k in base:
        if k not in ("system", "experiment", "stop_time", "parameters", "algorithm"):
            raise SpecError(f"{source}: base.{k}: unknown field (system, experiment, stop_time, "
                            "parameters, algorithm)")
    system = _get(base, "system", str, f"{source}: base", "closed-loop")
    experiment = _get(base, "experiment", str, f"{source}: base", "ptp")
    if experiment not in EXPERIMENTS:
        raise SpecError(f"{source}: base.experiment: {experiment!r} is not one of {', '.join(EXPERIMENTS)}")
    algorithm = _get(base, "algorithm", str, f"{source}: base", ALGORITHMS[0])
    if algorithm not in ALGORITHMS:
        raise SpecError(f"{source}: base.algorithm: {algorithm!r} is not {' or '.join(ALGORITHMS)}")
    stop = _get(base, "stop_time", (int, float), f"{source}: base")
    if stop is not None and not stop > 0:
        raise SpecError(f"{source}: base.stop_time: {stop} must be > 0")
    params = _get(base, "parameters", dict, f"{source}: base", {})
    for comp, vals in params.items():
        if not isinstance(vals, dict):
            raise SpecError(f"{source}: base.parameters.{comp}: expected a table of variable = value")
    sampling = _get(data, "sampling", dict, source, {})
    for k in sampling:
        if k not in ("samples", "seed"):
            raise SpecError(f"{source}: sampling.{k}: unknown field (samples, seed)")
    samples = _get(sampling, "samples", int, f"{source}: sampling", 16)
    seed = _get(sampling, "seed", int, f"{source}: sampling", 0)
    if samples < 1:
        raise SpecError(f"{source}: sampling.samples: {samples} must be >= 1")
    if seed < 0:
        raise SpecError(f"{source}: sampling.seed: {seed} must be >= 0")
    raw = data.get("variable", data.get("variables", []))
    if not isinstance(raw, list) or not raw:
        raise SpecError(f"{source}: no [[variable]]: a sweep needs at least one variable")
    variables = tuple(_variable(v, f"{source}: variable[{i}]") for i, v in enumerate(raw))
    labels = [v.label for v in variables]
    for lab in labels:
        if labels.count(lab) > 1:
            raise SpecError(f"{source}: variable label {lab!r} is used twice (give each a distinct label)")
    default_figs = ("residual_vibration", "tip_error", "settling_time", "peak_command") \
        if experiment == "ptp" else ("cp_path", "peak_command")
    figures = tuple(_get(data, "figures", list, source, list(default_figs)))
    for f in figures:
        if f not in FIGURES:
            raise SpecError(f"{source}: figures: {f!r} is not one of {', '.join(FIGURES)}")
        if experiment == "cp" and f in ("residual_vibration", "tip_error", "settling_time"):
            raise SpecError(f"{source}: figures: {f!r} is a PTP figure (experiment = 'cp': use cp_path)")
        if experiment == "ptp" and f == "cp_path":
            raise SpecError(f"{source}: figures: 'cp_path' needs experiment = 'cp'")
    return SweepSpec(system, experiment, float(stop) if stop is not None else None,
                     {c: dict(v) for c, v in params.items()}, variables, figures, samples, seed,
                     source, algorithm)


def _variable(d: Any, where: str) -> Variable:
    """One [[variable]] table, validated."""
    if not isinstance(d, dict):
        raise SpecError(f"{where}: expected a table")
    known = {"name", "label", "components", "component", "elements", "distribution", "relative", "low",
             "high", "sigma", "mean", "common", "values", "factors", "range", "steps", "relative_range"}
    for k in d:
        if k not in known:
            raise SpecError(f"{where}.{k}: unknown field (fields: {', '.join(sorted(known))})")
    name = _get(d, "name", str, where)
    if not name:
        raise SpecError(f"{where}.name: missing")
    comps = d.get("components", d.get("component"))
    if isinstance(comps, str):
        comps = [comps]
    if not isinstance(comps, list) or not comps or not all(isinstance(c, str) for c in comps):
        raise SpecError(f"{where}.components: expected a list of component names, "
                        "e.g. [\"ElasticJointRobot\"]")
    elements = _get(d, "elements", list, where)
    if elements is not None:
        if not elements or not all(isinstance(e, int) and not isinstance(e, bool) and e >= 1
                                   for e in elements):
            raise SpecError(f"{where}.elements: expected a list of 1-based element numbers")
        if len(set(elements)) != len(elements):
            raise SpecError(f"{where}.elements: {elements} lists an element twice")
    dist = _get(d, "distribution", str, where)
    grid_keys = [k for k in ("values", "factors", "range") if k in d]
    label = _get(d, "label", str, where, name)
    common = _get(d, "common", bool, where, False)
    if dist is not None:
        if grid_keys:
            raise SpecError(f"{where}: either a distribution (random) or {grid_keys[0]} (grid), not both")
        if dist not in DISTRIBUTIONS:
            raise SpecError(f"{where}.distribution: {dist!r} is not one of {', '.join(DISTRIBUTIONS)}")
        rel = _get(d, "relative", (int, float), where)
        low = _get(d, "low", (int, float), where)
        high = _get(d, "high", (int, float), where)
        sigma = _get(d, "sigma", (int, float), where)
        mean = _get(d, "mean", (int, float), where)
        if rel is not None:
            if low is not None or high is not None or sigma is not None or mean is not None:
                raise SpecError(f"{where}: relative excludes low/high/mean/sigma")
            if not 0 < rel < (10 if dist in ("normal", "loguniform") else 1):
                raise SpecError(f"{where}.relative: {rel} must be a fraction > 0 (and < 1 for {dist})")
        elif dist == "normal":
            if sigma is None or not sigma > 0 or mean is None or low is not None or high is not None:
                raise SpecError(f"{where}: a normal distribution needs relative, or mean and sigma > 0")
        else:
            if low is None or high is None or not high > low:
                raise SpecError(f"{where}: {dist} needs relative, or low < high")
            if dist == "loguniform" and not low > 0:
                raise SpecError(f"{where}.low: loguniform needs low > 0")
        if common and rel is None:
            raise SpecError(f"{where}.common: only for relative variables (one factor for all elements)")
        return Variable(name, tuple(comps), label, tuple(elements) if elements else None, dist,
                        float(rel) if rel is not None else None,
                        float(low) if low is not None else None, float(high) if high is not None else None,
                        float(sigma) if sigma is not None else None, common,
                        mean=float(mean) if mean is not None else None)
    if len(grid_keys) != 1:
        raise SpecError(f"{where}: give a distribution (random), or one of values, factors, range (grid)")
    key = grid_keys[0]
    if key == "range":
        rng = _get(d, "range", list, where)
        steps = _get(d, "steps", int, where)
        if len(rng) != 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in rng):
            raise SpecError(f"{where}.range: expected [low, high]")
        if steps is None or steps < 2:
            raise SpecError(f"{where}.steps: a range needs steps >= 2")
        grid = tuple(float(x) for x in np.linspace(rng[0], rng[1], steps))
        if _get(d, "relative_range", bool, where, False):
            return Variable(name, tuple(comps), label, tuple(elements) if elements else None, factors=grid)
        return Variable(name, tuple(comps), label, tuple(elements) if elements else None, values=grid)
    vals = _get(d, key, list, where)
    if not vals:
        raise SpecError(f"{where}.{key}: empty")
    if key == "factors":
        if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in vals):
            raise SpecError(f"{where}.factors: expected numbers")
        return Variable(name, tuple(comps), label, tuple(elements) if elements else None,
                        factors=tuple(float(x) for x in vals))
    return Variable(name, tuple(comps), label, tuple(elements) if elements else None,
                    values=tuple(tuple(x) if isinstance(x, list) else x for x in vals))


def override(spec: SweepSpec, **changes: Any) -> SweepSpec:
    """A copy of spec with some fields replaced (``samples``, ``seed``, ``stop_time``, …)."""
    from dataclasses import replace

    return replace(spec, **{k: v for k, v in changes.items() if v is not None})


def variables_from(specs: Sequence[Mapping[str, Any]], source: str = "<spec>") -> tuple[Variable, ...]:
    """Parse a list of variable tables (for tests and the library)."""
    return tuple(_variable(v, f"{source}: variable[{i}]") for i, v in enumerate(specs))
