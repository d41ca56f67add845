"""Generate the C code of the model's time derivatives (the elastic-joint feedforward's).

Kept apart from :mod:`ejcosim.model.codegen` (which generates the dynamics the plant and the
observer step) in its own files, ``tv800_derivatives_gen.c`` / ``.h`` in ``fmu_src/robot_model``,
with the same post-processing (banner, static helpers, no NULL tests, void-cast unused parameters,
checked for mutable data and unprefixed symbols, work-array size defines). ``python -m
ejcosim.model.codegen`` writes these files too; the API is ``rnea_derivatives.h``.
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import casadi as ca

from . import codegen
from .symbolic import derivative_functions

#: Base name of the generated files.
GEN_NAME: str = "tv800_derivatives_gen"

#: Functions generated, in this order (keys of :func:`ejcosim.model.symbolic.derivative_functions`).
GENERATED: tuple[str, ...] = ("rnea_derivatives",)


def _header(header: str, fns: dict[str, ca.Function]) -> str:
    """Include guard and the upper-case work-size defines ``TV800_<NAME>_SZ_*``."""
    found = {
        (m.group(1), m.group(2)): int(m.group(3))
        for m in re.finditer(r"^#define (\w+)_SZ_(ARG|RES|IW|W) (\d+)$", header, flags=re.MULTILINE)
    }
    defines = ["", "/* Work-array sizes fixed at generation time, in elements (see tv800_dynamics_gen.h). */"]
    for key in GENERATED:
        name = fns[key].name()
        for k in ("ARG", "RES", "IW", "W"):
            if (name, k) not in found:
                raise RuntimeError(f"CasADi header lacks the work size {k} of {name}")
            defines.append(f"#define {name.upper()}_SZ_{k} {found[(name, k)]}")
    guard = GEN_NAME.upper() + "_H"
    tail = '#ifdef __cplusplus\n} /* extern "C" */\n#endif'
    body = header.rstrip("\n")
    body = (
        (body[: -len(tail)] + "\n".join(defines) + "\n" + tail)
        if body.endswith(tail)
        else body + "\n" + "\n".join(defines)
    )
    return f"#ifndef {guard}\n#define {guard}\n\n{body}\n\n#endif /* {guard} */\n"


def generate_sources() -> dict[str, str]:
    """The post-processed generated sources: ``{file name: text}`` (``.c`` and ``.h``)."""
    fns = derivative_functions(codegen.PREFIX)
    cg = ca.CodeGenerator(GEN_NAME + ".c", codegen.CODEGEN_OPTIONS)
    for key in GENERATED:
        cg.add(fns[key])
    with tempfile.TemporaryDirectory() as tmp:
        cg.generate(tmp + "/")
        code = (Path(tmp) / (GEN_NAME + ".c")).read_text()
        header = (Path(tmp) / (GEN_NAME + ".h")).read_text()
    banner = (
        codegen.BANNER.format(version=ca.__version__)
        .replace(
            "TV800 link-side rigid-body dynamics and tool\n * kinematics",
            "time derivatives of the TV800 link torque\n * (elastic-joint feedforward)",
        )
        .replace("The API to use is robot_model.h.", "The API to use is rnea_derivatives.h.")
    )
    code = codegen._make_helpers_static(code)
    if codegen.ASSUME_NONNULL:
        code = codegen._drop_null_checks(code)
    code = codegen._void_unused_parameters(code)
    code = code.replace("#include <math.h>", f'#include <math.h>\n\n#include "{GEN_NAME}.h"', 1)
    codegen._check_code(code)
    header = _header(header, fns)
    codegen._check_code(header)
    return {GEN_NAME + ".c": banner + code, GEN_NAME + ".h": banner + header}


def generate(outdir: Path | str) -> list[Path]:
    """Write the generated ``.c`` and ``.h`` into ``outdir``; returns the paths written."""
    return codegen.write_sources(generate_sources(), Path(outdir))
