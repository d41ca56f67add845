"""The file formats, the bottom layer: bounded reading of untrusted archives (:mod:`.limits`),
SSP 1.0 parameter sets (:mod:`.ssv`), system structures (:mod:`.ssd`), their schema check
(:mod:`.schema`) and ``.ssp`` archives (:mod:`.ssp`), closed-loop results (:mod:`.results`) and
the FMU packer (:mod:`.fmu_pack`). Parsers and writers of plain data, importing no other layer."""
