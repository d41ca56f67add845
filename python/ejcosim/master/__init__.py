"""The FMU wrapper and the fixed-step master, the layer above the file formats.

- :mod:`.fmu` — one FMU (FMI 2.0 or 3.0) over fmpy: its variables, calls and errors;
- :mod:`.execution` — :class:`Master`: loads components, wires them by name, steps them, over
  :mod:`.clock` (step and clocks), :mod:`.algorithm` (Gauss–Seidel, Jacobi, the step order),
  :mod:`.wiring` and :mod:`.units` (connections, their checks and unit conversions),
  :mod:`.recording` (result columns and the plan of calls), :mod:`.loops` (Python and compiled
  loop), :mod:`.observers` (progress, CSV) and :mod:`.harness` (the C harness's plan);
- :mod:`._loop`, :mod:`.cbuild` — the compiled stepping loop and its build;
- :mod:`.check`, :mod:`.loader` — an SSP archive checked against its FMUs and run by the master;
- :mod:`.libcosim`, :mod:`.ecos` — the same archive in libcosim and Ecos.
"""

from ejcosim.master.algorithm import ALGORITHMS
from ejcosim.master.clock import CLOCKS, communication_points
from ejcosim.master.execution import Master
from ejcosim.master.loops import LOOPS
from ejcosim.master.wiring import Connection, MasterError

__all__ = ["ALGORITHMS", "CLOCKS", "LOOPS", "Connection", "Master", "MasterError", "communication_points"]
