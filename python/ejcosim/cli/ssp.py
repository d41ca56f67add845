"""The parameter-set commands, wired into ``python -m ejcosim`` by :mod:`ejcosim.cli.main` (running
an SSP is ``simulate SSP_PATH``, :mod:`ejcosim.cli.simulate`):

- ``validate-ssv FILE.ssv [--ssp SSP | --fmu FMU] [--component COMP]`` — check a parameter set
  against an FMU: SSP 1.0 schema, names, types, units, the FMU's [min, max], then the FMU's own
  initialisation with it (physical refusals); warnings for values far from the reference.
- ``export-ssv --ssp SSP --component COMP --out FILE.ssv [--names k_G,d_G]`` — a component's
  effective parameter set (FMU defaults overridden by the SSP's bindings) as an ``.ssv`` file
  with units and metadata, e.g. the plant's set for a gear supplier.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any

from ejcosim.errors import UsageError
from ejcosim.names import EJR

__all__ = ["COMMANDS", "add_arguments", "run"]

#: The sub-commands this module adds (running an SSP is :mod:`ejcosim.cli.simulate`).
COMMANDS = ("validate-ssv", "export-ssv")






def add_arguments(sub: Any) -> None:
    """Add ``validate-ssv`` and ``export-ssv`` to the sub-parsers object of the main parser."""
    v = sub.add_parser("validate-ssv", help="check a parameter set (.ssv) against an FMU: names, units, "
                                            "limits, the FMU's own initialisation")
    v.add_argument("ssv", type=Path, help="the .ssv file")
    v.add_argument("--ssp", type=Path, default=None,
                   help="check it on top of this SSP's bindings, against the SSP's FMU")
    v.add_argument("--fmu", type=Path, default=None, help="the FMU (default: the SSP's, or fmus/COMP.fmu)")
    v.add_argument("--component", default=None,
                   help="component it is for (default: the one whose FMU knows all its names)")
    v.add_argument("--no-init", action="store_true", help="skip the FMU initialisation check")
    v.add_argument("--factor", type=float, default=3.0,
                   help="warn where a value is more than this factor from the reference (default 3)")
    e = sub.add_parser("export-ssv", help="write a component's effective parameter set as .ssv")
    e.add_argument("--ssp", type=Path, required=True, help="the SSP (archive, folder or .ssd)")
    e.add_argument("--component", default=EJR, help=f"component (default: {EJR})")
    e.add_argument("--names", default=None,
                   help="comma-separated parameter names or array base names (default: all parameters)")
    e.add_argument("--out", type=Path, required=True, help="the .ssv file to write")
    e.add_argument("--author", default="ejcosim export-ssv", help="author written into the file")
    e.add_argument("--description", default=None, help="description written into the file")






def validate(a: argparse.Namespace) -> int:
    """``validate-ssv``: 0 if the set is accepted, 1 if refused."""
    if not a.factor > 1:
        raise UsageError(f"--factor {a.factor}: expected > 1 (the ratio to the reference value that warns)")
    from ejcosim.formats.limits import LIMITS, read_file
    from ejcosim.formats.schema import validate_ssv
    from ejcosim.formats.ssp import read_ssp
    from ejcosim.formats.ssv import SSPError, parse_ssv
    from ejcosim.master.check import check_ssp, model_info, validate_parameter_set
    from ejcosim.master.loader import ssp_parameters

    data = read_file(a.ssv, LIMITS.xml_bytes, "an .ssv file")
    validate_ssv(data, str(a.ssv))
    ps = parse_ssv(data, str(a.ssv))
    with tempfile.TemporaryDirectory(prefix="ejcosim_ssv_") as tmp:
        base: dict[str, Any] | None = None
        if a.ssp is not None:
            ssp = read_ssp(a.ssp)
            models = check_ssp(ssp)
            comp = a.component or _only_fit(ps, models, str(a.ssv))
            if comp not in models:
                raise SSPError(f"{a.ssp}: no component {comp!r}")
            fmu = a.fmu or Path(tmp) / f"{comp}.fmu"
            if a.fmu is None:
                fmu.write_bytes(ssp.resource(ssp.ssd.component(comp).source))
            base = ssp_parameters(ssp, models)[comp]
        else:
            from ejcosim import paths

            if a.fmu is None and a.component is None:
                cands = {p.stem: p for p in sorted(paths.fmu_dir().glob("*.fmu"))}
                comp = _only_fit(ps, {n: model_info(p) for n, p in cands.items()}, str(a.ssv))
            else:
                comp = a.component or model_info(a.fmu).identifier
            fmu = a.fmu or paths.fmu_path(comp)
        rep = validate_parameter_set(ps, fmu, str(a.ssv), comp, base=base, initialize=not a.no_init,
                                     factor=a.factor)
    print(rep.text())
    return 0 if rep.ok else 1


def _only_fit(ps: Any, models: dict, label: str) -> str:
    from ejcosim.formats.ssv import SSPError

    fits = [c for c, m in models.items() if all(p.name in m.variables for p in ps.parameters)]
    if len(fits) == 1:
        return fits[0]
    # a set for the plant also fits the controller's model copy: prefer the plant, which is what
    # physical parameters (a supplier's gear) describe
    if EJR in fits:
        return EJR
    raise SSPError(f"{label}: its names fit {' and '.join(fits) or 'no component'}; give --component")


def export(a: argparse.Namespace) -> int:
    """``export-ssv``."""
    from ejcosim.formats.ssp import read_ssp
    from ejcosim.formats.ssv import ParameterSet, SSPError, write_ssv
    from ejcosim.master.check import check_ssp
    from ejcosim.master.loader import ssp_parameters

    ssp = read_ssp(a.ssp)
    models = check_ssp(ssp)
    if a.component not in models:
        raise SSPError(f"{a.ssp}: no component {a.component!r} (components: {', '.join(models)})")
    m = models[a.component]
    bound = ssp_parameters(ssp, models)[a.component]
    wanted = None
    if a.names:
        wanted = set()
        for n in (x.strip() for x in a.names.split(",") if x.strip()):
            if n in m.variables:
                wanted.add(n)
                continue
            arr = [v for v in m.variables if v.startswith(n + "[")]
            if not arr:
                raise SSPError(f"--names: {a.component} has no parameter {n!r}")
            wanted.update(arr)
    params = []
    for name, v in m.variables.items():
        if v.causality != "parameter" or v.variability == "constant":
            continue
        if wanted is not None and name not in wanted:
            continue
        value = bound.get(name, m.default(name))
        params.append(m.parameter(name, value, v.description))
    ps = ParameterSet(
        name=f"{a.component}_parameters", parameters=params, units=m.units_for(params),
        description=a.description or f"Parameters of {a.component} as {a.ssp} runs it (FMU defaults "
                                     "overridden by its parameter bindings); units are the FMU's.",
        author=a.author, fileversion="1.0", generation_tool="ejcosim export-ssv")
    write_ssv(ps, a.out)
    print(f"wrote {a.out}: {len(params)} parameters of {a.component}")
    return 0


def run(a: argparse.Namespace) -> int:
    """Run a parsed command (``simulate`` with an SSP path, ``validate-ssv``, ``export-ssv``);
    returns the exit code (errors go through :func:`ejcosim.cli.main.guarded`)."""
    if a.command == "validate-ssv":
        return validate(a)
    if a.command == "export-ssv":
        return export(a)
    raise AssertionError(f"not an SSP command: {a.command}")
