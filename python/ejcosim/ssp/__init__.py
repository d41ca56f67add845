"""SSP 1.0: the system structure (``.ssd``), parameter sets (``.ssv``) and ``.ssp`` archives.

Parser separate from loader, as in libcosim:

- :mod:`~ejcosim.ssp.ssv`, :mod:`~ejcosim.ssp.ssd` — XML ↔ plain data classes
  (:class:`ParameterSet`, :class:`SystemStructure`, …), written with explicit prefixes;
- :mod:`~ejcosim.ssp.archive` — :func:`read_ssp` / :func:`write_ssp` of an archive, folder or
  ``.ssd`` (round trip: read → write → read is the identity);
- :mod:`~ejcosim.ssp.schema` — the SSP 1.0 XSD check (fmpy's copy of the schemas);
- :mod:`~ejcosim.ssp.check` — consistency with the FMUs, supplier validation of a set;
- :mod:`~ejcosim.ssp.run` — run with the fmpy master (bindings, extra sets, overrides);
- :mod:`~ejcosim.ssp.cosim` — run in libcosim (libcosimpy);
- :mod:`~ejcosim.ssp.build` — the sources under ``ssp/`` and ``make ssp``;
- :mod:`~ejcosim.ssp.fmu_sources` — rebuilding an FMU from its ``sources/``, DLL export checks;
- :mod:`~ejcosim.ssp.cli` — ``simulate SSP_PATH``, ``validate-ssv``, ``export-ssv``.

Malformed or inconsistent input raises :class:`SSPError` naming the file, element and name.
"""

from .archive import SSP, read_ssp, write_ssp
from .check import check_ssp, validate_parameter_set
from .run import run_ssp
from .ssd import Component, Connection, Connector, DefaultExperiment, ParameterBinding, SystemStructure
from .ssv import Parameter, ParameterSet, SSPError, Unit, read_ssv, write_ssv

__all__ = [
    "SSP", "Component", "Connection", "Connector", "DefaultExperiment", "Parameter", "ParameterBinding",
    "ParameterSet", "SSPError", "SystemStructure", "Unit", "check_ssp", "read_ssp", "read_ssv", "run_ssp",
    "validate_parameter_set", "write_ssp", "write_ssv",
]
