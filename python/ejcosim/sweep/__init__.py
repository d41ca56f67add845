"""Parameter sweeps of the co-simulation on Dask distributed (``python -m ejcosim sweep``).

A sweep (:mod:`.spec`) is a base system (the built-in closed loop or an SSP), variables with
ranges (a grid, or seeded Monte Carlo with named distributions) and figures of merit per run
(:mod:`.figures`: the experiments' functions). :func:`run_sweep` runs it on a Dask cluster
(:mod:`.run`), records every variant exactly once (:mod:`.table`: journal, Parquet, CSV) and
resumes an interrupted sweep; :mod:`.plots` draws scatter, tornado, distribution and heat-map plots.
"""

from ejcosim.sweep.run import SweepError, SweepResult, cluster, plan, run_local, run_sweep
from ejcosim.sweep.spec import SpecError, SweepSpec, Variable, Variant, load_spec, parse_spec
from ejcosim.sweep.table import read_table

__all__ = ["SpecError", "SweepError", "SweepResult", "SweepSpec", "Variable", "Variant", "cluster",
           "load_spec", "parse_spec", "plan", "read_table", "run_local", "run_sweep"]
