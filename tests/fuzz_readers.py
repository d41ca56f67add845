"""Property-based fuzzing of the Python readers: the SSD, SSV, SSP-archive and CSV-log readers and
``validate-ssv``, driven with mutated bytes of real files (Hypothesis).

Seeds, per reader: the SSD reduced from ``ssp/SystemStructure.ssd`` (its components with their
first connectors and the connections between them: the real file's structure at a twentieth of
its parse time); ``ssp/parameters/PTP.ssv`` and ``CP_start_posture.ssv``; an ``.ssp`` archive of
that SSD, those sets and small stand-in FMUs (read_ssp checks an FMU's ZIP directory, nothing
more); a CSV log written by ``identification.data.write_csv``; for ``validate-ssv`` the two sets
again, checked against ``fmus/ElasticJointRobot.fmu`` with the FMU's initialisation.

Hypothesis draws, per example, a 64-bit seed; the example expands it into a batch of inputs, each
a seed file mutated 1-6 times (bit flips, bytes set to XML/CSV/ZIP-significant values, ranges
deleted, duplicated or spliced from another seed, truncation, inserted tokens such as entity
declarations, ``1e999``, ``nan``, 0xFFFFFFFF). A batch keeps Hypothesis's per-example cost
(milliseconds on this machine) off the per-input cost, so that 10^4 inputs per reader fit the
suite. Every input must end in a result or an ``EjcosimError`` with a message: any other
exception, an input taking more than 2 s (a SIGALRM timer), or a peak RSS over 500 MB is an
escape. The failing input is written to ``<workdir>/escape_<reader>.bin``; the inputs themselves
are written to a scratch folder in /dev/shm (memory) where there is one.

usage: python tests/fuzz_readers.py [--inputs N] [--batch B] [--seed S] [--readers a,b] WORKDIR
Prints one JSON line per reader and a summary; exits 1 on any escape.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import io
import json
import os
import random
import shutil
import signal
import sys
import tempfile
import time
import zipfile
from argparse import Namespace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))

from ejcosim.errors import EjcosimError  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from hypothesis import HealthCheck, Phase, given, seed, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from peak_rss import peak_rss_mb  # noqa: E402

#: Seconds one input may take.
HANG_S = 2.0
#: Peak resident memory of the campaign's process allowed (MB).
RSS_LIMIT_MB = 500
#: Inserted tokens: XML, numbers, CSV and ZIP fields that readers treat specially.
TOKENS = (b"<!DOCTYPE x [<!ENTITY a 'aaaaaaaaaa'><!ENTITY b '&a;&a;&a;&a;'>]>", b"&b;", b"&a;", b"&#0;",
          b'<!ENTITY e SYSTEM "file:///etc/passwd">', b"&e;", b"<![CDATA[", b"]]>", b"<?xml version='1.0'?>",
          b"1e999", b"-1e999", b"nan", b"inf", b"-0", b"99999999999999999999999", b"0x1p-1074",
          b"\xef\xbb\xbf",
          b"\x00", b"\xff\xfe", b'"', b"'", b"<", b">", b"/>", b"</", b"=", b",", b"\n", b"\r\n", b",,,,",
          b"\xff\xff\xff\xff", b"\x00\x00\x00\x00", b"PK\x03\x04", b"PK\x05\x06", b"PK\x01\x02",
          b'{"Ts": 1e309}', b'{"Ts": [1]}', b"[[[[[[[[[[", b"{" * 64, b"# ejcosim-log ")
#: Single bytes that separate or start syntax.
SPECIAL = b"<>&\"'=/\\\0\xff0123456789-+.eE,\n\r \t:;#{}[]"


# ------------------------------------------------------------------------------------ seeds


def _reduced_ssd() -> bytes:
    """The real SSD with each component's first three connectors and the connections between
    them (bindings, units and the experiment kept)."""
    from ejcosim.formats.ssd import parse_ssd, ssd_string

    s = parse_ssd((ROOT / "ssp" / "SystemStructure.ssd").read_bytes(), "SystemStructure.ssd")
    for c in s.components:
        c.connectors = c.connectors[:3]
    kept = {(c.name, k.name) for c in s.components for k in c.connectors}
    s.connections = [k for k in s.connections if (k.start_element, k.start_connector) in kept
                     and (k.end_element, k.end_connector) in kept]
    return ssd_string(s).encode()


def _stand_in_fmu() -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", b'<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0"/>')
        z.writestr("binaries/linux64/model.so", b"\x7fELF" + bytes(64))
    return buf.getvalue()


def _archive(ssd: bytes) -> bytes:
    from ejcosim.formats.ssd import parse_ssd

    s = parse_ssd(ssd, "SystemStructure.ssd")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        for c in s.components:
            z.writestr(c.source, _stand_in_fmu(), compress_type=zipfile.ZIP_STORED)
            for b in c.bindings:
                if b.source:
                    z.writestr(b.source, (ROOT / "ssp" / b.source).read_bytes())
    return buf.getvalue()


def _log() -> bytes:
    import numpy as np
    from ejcosim.identification.data import Log, write_csv

    rng = np.random.default_rng(1)
    log = Log(0.00025, {s: rng.normal(size=(20, 6)) for s in ("u", "theta_M", "q_ref")},
              {"kind": "step", "joint": 1, "velocity": 2.0, "n_G": [50.0] * 6})
    with tempfile.TemporaryDirectory() as d:
        return write_csv(log, Path(d) / "log.csv").read_bytes()


def seed_files() -> dict[str, list[bytes]]:
    """The seeds of each reader (module docstring)."""
    ssd = _reduced_ssd()
    sets = [(ROOT / "ssp" / "parameters" / n).read_bytes() for n in ("PTP.ssv", "CP_start_posture.ssv")]
    return {"ssd": [ssd], "ssv": sets, "archive": [_archive(ssd)], "csv": [_log()], "validate-ssv": sets}


# ------------------------------------------------------------------------------------ mutations


def mutate(data: bytes, others: list[bytes], rng: random.Random) -> bytes:
    """``data`` with 1-6 random mutations (module docstring)."""
    b = bytearray(data)
    for _ in range(1 + min(int(rng.expovariate(0.7)), 5)):
        n = len(b)
        op = rng.randrange(9)
        at = rng.randrange(n + 1) if n else 0
        if op == 0 and n:
            b[at % n] ^= 1 << rng.randrange(8)
        elif op == 1 and n:
            b[at % n] = rng.choice(SPECIAL)
        elif op == 2 and n:
            b[at % n] = rng.randrange(256)
        elif op == 3:
            del b[at:at + rng.randint(1, 64)]
        elif op == 4 and n:
            i = rng.randrange(n)
            b[at:at] = b[i:i + rng.randint(1, 256)]
        elif op == 5:
            b[at:at] = rng.choice(TOKENS)
        elif op == 6:
            del b[at:]
        elif op == 7:
            other = rng.choice(others)
            i = rng.randrange(len(other) + 1)
            b[at:] = other[i:]
        else:  # a 1-, 2-, 4- or 8-byte little-endian field overwritten (ZIP headers, numbers)
            w = rng.choice((1, 2, 4, 8))
            v = rng.choice((0, 1, 2**(8 * w) - 1, 2**(8 * w - 1), rng.getrandbits(8 * w)))
            b[at:at + w] = v.to_bytes(w, "little")
    return bytes(b)


# ------------------------------------------------------------------------------------ readers


def readers(workdir: Path) -> dict:
    """reader name -> function(bytes) -> result; each writes its input where a file is read."""
    from ejcosim.cli import ssp as cli
    from ejcosim.formats import schema
    from ejcosim.formats.ssd import parse_ssd
    from ejcosim.formats.ssp import read_ssp
    from ejcosim.formats.ssv import read_ssv
    from ejcosim.identification.data import read_csv
    from ejcosim.master import check

    # validate-ssv reads the (unmutated) FMU's model description twice per call: read it once
    real_model_info = check.model_info
    cached = functools.cache(real_model_info)
    check.model_info = lambda f, source="": (cached(Path(f)) if isinstance(f, (str, Path)) and not source
                                             else real_model_info(f, source))
    fmu = ROOT / "fmus" / "ElasticJointRobot.fmu"

    def write(name: str, data: bytes) -> Path:
        p = workdir / name
        p.write_bytes(data)
        return p

    def ssd(data: bytes) -> object:
        schema.validate_ssd(data, "SystemStructure.ssd")
        return parse_ssd(data, "SystemStructure.ssd")

    def ssv(data: bytes) -> object:
        p = write("input.ssv", data)
        schema.validate_ssv(data, str(p))
        return read_ssv(p)

    def archive(data: bytes) -> object:
        return read_ssp(write("input.ssp", data))

    def csv(data: bytes) -> object:
        return read_csv(write("input.csv", data))

    def validate(data: bytes) -> object:
        a = Namespace(ssv=write("supplier.ssv", data), ssp=None, fmu=fmu, component=None, no_init=False,
                      factor=3.0)
        with contextlib.redirect_stdout(io.StringIO()):
            return cli.validate(a)

    return {"ssd": ssd, "ssv": ssv, "archive": archive, "csv": csv, "validate-ssv": validate}


# ------------------------------------------------------------------------------------ campaign


class Hang(BaseException):
    """An input took more than HANG_S (a BaseException: no reader's `except Exception` hides it)."""


def _alarm(signum: int, frame: object) -> None:
    raise Hang


class Escape(AssertionError):
    """An input ended in something other than a result or an EjcosimError with a message."""


def campaign(name: str, fn, seeds: list[bytes], n_inputs: int, batch: int, rng_seed: int | None,
             workdir: Path) -> dict:
    """Runs ``n_inputs`` mutated inputs through reader ``fn``; returns the counts."""
    stats = {"reader": name, "inputs": 0, "results": 0, "refused": 0, "escapes": 0, "max_input_s": 0.0}
    examples = -(-n_inputs // batch)

    def one(data: bytes) -> None:
        t = time.perf_counter()
        signal.setitimer(signal.ITIMER_REAL, HANG_S)
        try:
            fn(data)
            stats["results"] += 1
        except EjcosimError as e:
            if not str(e).strip():
                raise Escape(f"{name}: {type(e).__name__} without a message") from e
            stats["refused"] += 1
        except Hang:
            raise Escape(f"{name}: an input took more than {HANG_S} s") from None
        except Exception as e:  # noqa: BLE001 - exactly what the campaign looks for
            raise Escape(f"{name}: {type(e).__name__}: {e}") from e
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        stats["inputs"] += 1
        stats["max_input_s"] = max(stats["max_input_s"], time.perf_counter() - t)

    @settings(max_examples=examples, deadline=None, database=None, derandomize=rng_seed is None,
              suppress_health_check=list(HealthCheck), phases=[Phase.generate, Phase.shrink])
    @given(st.integers(0, 2**64 - 1))
    def property_(s: int) -> None:
        rng = random.Random(s)
        for _ in range(batch):
            if stats["inputs"] >= n_inputs:
                return
            data = mutate(rng.choice(seeds), seeds, rng)
            try:
                one(data)
            except Escape:
                (workdir / f"escape_{name}.bin").write_bytes(data)
                raise

    if rng_seed is not None:
        property_ = seed(rng_seed)(property_)
    signal.signal(signal.SIGALRM, _alarm)
    t = time.perf_counter()
    try:
        property_()
    except Escape as e:
        stats["escapes"] = 1
        stats["escape"] = str(e)
    except Exception as g:  # noqa: BLE001 - an ExceptionGroup: Hypothesis found several distinct escapes
        found = getattr(g, "exceptions", [g])
        stats["escapes"] = len(found)
        stats["escape"] = "; ".join(f"{type(e).__name__}: {e}" for e in found)
    stats["seconds"] = round(time.perf_counter() - t, 2)
    stats["max_input_s"] = round(stats["max_input_s"], 3)
    return stats


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("workdir", type=Path)
    p.add_argument("--inputs", type=int, default=10_000, help="inputs per reader")
    p.add_argument("--batch", type=int, default=100, help="inputs per Hypothesis example")
    p.add_argument("--seed", type=int, default=None, help="Hypothesis seed (default: derandomized)")
    p.add_argument("--readers", default=None, help="comma-separated subset")
    a = p.parse_args(argv)
    a.workdir.mkdir(parents=True, exist_ok=True)
    seeds = seed_files()
    # the inputs' files in memory where possible: on a disk shared by many jobs, opening a file
    # for writing can take milliseconds, 100 times the reading
    shm = "/dev/shm" if os.path.isdir("/dev/shm") else None
    scratch = Path(tempfile.mkdtemp(prefix="ejcosim_fuzz_", dir=shm))
    fns = readers(scratch)
    names = a.readers.split(",") if a.readers else list(fns)
    total = {"escapes": 0}
    try:
        for name in names:
            s = campaign(name, fns[name], seeds[name], a.inputs, a.batch, a.seed, a.workdir)
            s["rss_mb"] = round(peak_rss_mb(), 1)
            print(json.dumps(s), flush=True)
            total["escapes"] += s["escapes"]
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    total["rss_mb"] = round(peak_rss_mb(), 1)
    total["rss_ok"] = total["rss_mb"] < RSS_LIMIT_MB
    print(json.dumps({"summary": total}), flush=True)
    return 0 if total["escapes"] == 0 and total["rss_ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
