"""The package's exception base: every error ejcosim raises on purpose derives from
:class:`EjcosimError`, so a caller can catch them all with one ``except``; the command line turns
them into one ``error:`` line (:mod:`ejcosim.cli.main`: exit code 1, or 2 for a
:class:`UsageError`)."""

from __future__ import annotations

__all__ = ["EjcosimError", "UsageError"]


class EjcosimError(Exception):
    """Base of ejcosim's own errors (FMU calls, the master, SSP files, paths, identification
    data, sweeps); the message names the file, the component or the field concerned."""


class UsageError(EjcosimError, ValueError):
    """A value or a combination of options the caller gave is not valid (an argument out of its
    range, options that exclude each other); the message names the option and what it accepts."""
