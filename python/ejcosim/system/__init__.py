"""The paper's system: the three (or four) FMUs wired as the closed loop (:mod:`.paper`), its
start states (:mod:`.postures`), the SSP archives built from it (:mod:`.archives`), the partner's
rebuild of an FMU from its sources (:mod:`.fmu_sources`)."""
