"""``make bench``: the figures of speed and cost (:mod:`.main`: the FMUs and the master;
:mod:`.engines`: the PTP archive in libcosim, Ecos and the fmpy master). Prints, asserts nothing."""
