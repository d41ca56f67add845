"""The compile-and-cache helper (ejcosim.master.cbuild): one build per source, a cache hit without the
compiler, and the most recently used libraries of a prefix kept when sources change (checkouts
sharing the cache do not evict each other's)."""

from __future__ import annotations

import ctypes
import os
import time

import pytest
from ejcosim.master import cbuild

pytestmark = pytest.mark.skipif(cbuild.compiler() is None, reason="needs a C compiler (gcc or cc)")


def _source(value: int):
    calls = []

    def src() -> str:
        calls.append(1)
        return f"int answer(void) {{ return {value}; }}\n"

    return src, calls


def test_builds_once_then_hits_the_cache(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("EJCOSIM_CACHE_DIR", str(tmp_path))
    src, calls = _source(42)
    lib = cbuild.cached_library("t", "k1", src)
    assert ctypes.CDLL(str(lib)).answer() == 42 and len(calls) == 1
    assert cbuild.cached_library("t", "k1", src) == lib and len(calls) == 1  # not compiled again
    assert not list(tmp_path.glob("*.c")) and not list(tmp_path.glob("*.tmp"))  # no leftovers


def test_keeps_the_most_recently_used_libraries_of_a_prefix(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("EJCOSIM_CACHE_DIR", str(tmp_path))
    libs = []
    for i in range(cbuild.KEEP):
        libs.append(cbuild.cached_library("t", f"k{i}", _source(i)[0]))
        os.utime(libs[-1], ns=(time.time_ns(), (i + 1) * 10**9))  # distinct ages, k0 the oldest
    other = cbuild.cached_library("u", "k0", _source(7)[0])  # another prefix is never evicted
    os.utime(other, ns=(time.time_ns(), 10**9))
    cbuild.cached_library("t", "k0", _source(0)[0])  # a hit: k0 is now the most recent
    cbuild.cached_library("t", "new", _source(9)[0])  # a build: the least recently used goes
    kept = sorted(p.name for p in tmp_path.glob("t_*.so"))
    assert len(kept) == cbuild.KEEP and "t_k1.so" not in kept, kept
    assert {"t_k0.so", "t_new.so"} <= set(kept) and other.is_file()


def _build_in_process(cache: str, calls: str, start: float) -> str:
    """In a separate process: the library "t"/"shared", whose source (a second to generate)
    records each generation in ``calls``."""
    os.environ["EJCOSIM_CACHE_DIR"] = cache

    def src() -> str:
        with open(calls, "a") as f:
            f.write(f"{os.getpid()}\n")
        time.sleep(1.0)
        return "int answer(void) { return 5; }\n"

    time.sleep(max(0.0, start - time.time()))  # both processes ask at the same moment
    return str(cbuild.cached_library("t", "shared", src))


def test_processes_that_need_the_same_library_build_it_once(tmp_path) -> None:
    """Two processes asking at once for a library not yet cached: one builds it, the other waits
    for it (the lock file beside it) instead of compiling it a second time."""
    import multiprocessing

    calls = tmp_path / "calls"
    start = time.time() + 1.0
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        libs = pool.starmap(_build_in_process, [(str(tmp_path), str(calls), start)] * 2)
    assert libs[0] == libs[1] and ctypes.CDLL(libs[0]).answer() == 5
    assert len(calls.read_text().split()) == 1, calls.read_text()
