"""The command line, the top layer: ``ejcosim`` (:mod:`.main`) and its sub-commands
(:mod:`.ssp`, :mod:`.identification`, :mod:`.sweep`), thin over the library functions."""
