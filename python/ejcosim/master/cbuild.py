"""Compile C code into a shared library once, cached in :func:`ejcosim.paths.cache_dir`.

The one compile-and-cache helper of the package: the identification's closed-loop simulator
(:mod:`ejcosim.identification.simulator`) and the master's compiled stepping loop
(:mod:`ejcosim.master._loop`) are both built at first use on the user's machine (a user who
pip-installs the package has a C compiler, not necessarily a checkout or ``make``). A library is
named ``<prefix>_<key>.so``; ``key`` is a hash of everything the binary depends on, computed by the
caller, so that a changed source builds a new library. The :data:`KEEP` most recently used
libraries of a prefix stay cached (several checkouts or versions sharing the cache each keep
theirs), older ones are removed after a build. Compilation writes to a per-process temporary
file that is renamed into place, under a lock file beside it (``flock``), so that several processes
(sweep workers, test workers) that need the same library build it once: the others wait for it.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

try:
    import fcntl
except ImportError:  # not POSIX: builds in parallel processes each compile (still correct)
    fcntl = None  # type: ignore[assignment]

from ejcosim import paths
from ejcosim.errors import EjcosimError

__all__ = ["CompilerError", "cached_library", "compiler", "library_path"]

#: Serialises builds within one process (another process builds into its own temporary file).
_LOCK = threading.Lock()
#: Libraries kept per prefix: the most recently used ones (a use touches the file's time).
KEEP = 4


class CompilerError(EjcosimError, RuntimeError):
    """No C compiler was found, or compiling failed: the message says which compiler, which
    source and why."""


def compiler() -> str | None:
    """The C compiler: ``$CC`` if set and found, else ``gcc``, else ``cc``; None if none is found."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name:
            found = shutil.which(name)
            if found:
                return found
    return None


def library_path(prefix: str, key: str) -> Path:
    """Where the library ``prefix`` built from sources hashed to ``key`` is (or will be) cached."""
    return paths.cache_dir() / f"{prefix}_{key}.so"


def cached_library(prefix: str, key: str, source: Callable[[], str], flags: Sequence[str] = ("-O1",),
                   what: str = "", progress: Callable[[str], None] | None = None) -> Path:
    """The shared library ``<cache>/<prefix>_<key>.so``, compiled from the C text ``source()``
    (called only when the library is not cached yet) with ``flags`` plus ``-shared -fPIC``.
    ``what`` names the library in messages; ``progress``: optional callable for a status message
    before a compilation. Raises :class:`CompilerError` without a compiler or when it fails."""
    lib = library_path(prefix, key)
    with _LOCK:
        if lib.is_file():
            _touch(lib)
            return lib
        with _build_lock(lib):
            if lib.is_file():  # another process built it while this one waited
                _touch(lib)
                return lib
            _build(lib, prefix, source, flags, what, progress)
    return lib


@contextlib.contextmanager
def _build_lock(lib: Path) -> Iterator[None]:
    """Held by one process at a time while ``lib`` is built: ``flock`` on ``.<lib name>.lock``
    beside it (removed by nobody: an empty file, reused by the next build)."""
    if fcntl is None:
        yield
        return
    try:
        lib.parent.mkdir(parents=True, exist_ok=True)
        f = open(lib.parent / f".{lib.name}.lock", "a")  # noqa: SIM115 - closed by the with below
    except OSError as e:
        raise CompilerError(f"cannot build {lib} in the cache folder: {e}") from e
    with f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _build(lib: Path, prefix: str, source: Callable[[], str], flags: Sequence[str], what: str,
           progress: Callable[[str], None] | None) -> None:
    """Compiles ``source()`` into ``lib`` through a per-process temporary file."""
    cc = compiler()
    if cc is None:
        raise CompilerError(f"no C compiler found ($CC, gcc, cc) to build {what or prefix}: "
                            "install one, e.g. `apt-get install gcc`")
    src = source()
    if progress:
        progress(f"compiling {what or prefix} ({len(src) // 1000} kB of C, {Path(cc).name} "
                 f"{' '.join(flags)}; cached as {lib})")
    c_file = lib.with_suffix(f".{os.getpid()}.c")
    tmp_lib = lib.with_suffix(f".{os.getpid()}.tmp")
    try:
        c_file.write_text(src)
        r = subprocess.run([cc, "-shared", "-fPIC", *flags, "-o", str(tmp_lib), str(c_file)],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise CompilerError(f"{cc} failed to build {what or prefix} from {c_file} "
                                f"(exit {r.returncode}): {r.stderr.strip()[-2000:]}")
        os.replace(tmp_lib, lib)
        _evict(lib.parent, prefix)
    finally:
        c_file.unlink(missing_ok=True)
        tmp_lib.unlink(missing_ok=True)


def _touch(lib: Path) -> None:
    """Mark ``lib`` as used now (its modification time), for :func:`_evict`; a read-only cache
    is left as it is."""
    try:
        os.utime(lib)
    except OSError:
        pass


def _evict(folder: Path, prefix: str) -> None:
    """Remove the libraries of ``prefix`` in ``folder`` beyond the :data:`KEEP` most recently used
    (a process that has one loaded keeps its mapping: removing the file does not unmap it)."""
    libs = []
    for f in folder.glob(f"{prefix}_*.so"):
        try:
            libs.append((f.stat().st_mtime_ns, f))
        except OSError:  # removed meanwhile by another process
            continue
    for _, f in sorted(libs, reverse=True)[KEEP:]:
        f.unlink(missing_ok=True)
