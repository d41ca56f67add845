"""The paper's experiments and their figures: the closed-loop runs (:mod:`.runs`), the elastic
feedforward (:mod:`.elastic`), the workspace campaign (:mod:`.workspace`), the tip measurement
(:mod:`.tip`), the plant's small-signal analysis (:mod:`.plant`), the figures (:mod:`.plotting`)
and the whole set (:mod:`.paper`, ``ejcosim experiments``)."""

#: The experiment groups of ``ejcosim experiments --only`` (:func:`.paper.run_all`), here so that the
#: command line lists them without importing the experiments.
GROUPS: tuple[str, ...] = ("step", "ptp", "cp", "elastic", "workspace")
