"""The package's exception base: every error ejcosim raises on purpose derives from
:class:`EjcosimError`, so a caller can catch them all with one ``except``."""

from __future__ import annotations

__all__ = ["EjcosimError"]


class EjcosimError(Exception):
    """Base of ejcosim's own errors (FMU calls, the master, SSP files, paths, identification
    data); the message names the file, the component or the field concerned."""
