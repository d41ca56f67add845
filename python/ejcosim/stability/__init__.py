"""Stability of the sampled closed loop over the workspace and the model's uncertainty.

* :mod:`.analysis` — the loop linearised about rest at a batch of postures (the one-sample map
  of :mod:`ejcosim.model.closed_loop`, built for many postures at once), spectral radius, least-damped
  modes, gain margins of the TVFB and servo loops, the workspace grid and its refinement;
* :mod:`.setup` — the loop from the FMUs' defaults, ``--ssv`` sets and ``--set`` values;
* :mod:`.uncertainty` — the identified set's step-4 covariance sampled, the robustness bands;
* :mod:`.certificate` — a common quadratic Lyapunov function over the grid (an LMI);
* :mod:`.design` — robust TVFB gains and their co-simulated comparison with Table 2;
* :mod:`.report` — the command ``ejcosim stability``: text, Markdown, the workspace map.
"""

#: The workspace grid's joints (0-based): M_L and g_L do not depend on q1 (a rotation about the
#: vertical) and joint 6's effect is small (the refinement varies it). Here, with the grid's default
#: shape, so that the command line offers them without importing the analysis.
GRID_JOINTS: tuple[int, ...] = (1, 2, 3, 4)
#: Grid points over the joints of :data:`GRID_JOINTS` (``ejcosim stability --grid``).
DEFAULT_SHAPE: tuple[int, ...] = (9, 9, 4, 4)
