"""SSP benchmark (part of ``make bench``): the 10 s closed loop of ``ssp/PTP.ssp`` in libcosim, Ecos
and the fmpy master, side by side (best of 3, wall time of set-up and of stepping; the same three
FMUs, the same recorded outputs theta_M, u, p_tip). Prints figures, asserts nothing."""

from __future__ import annotations

import sys
from pathlib import Path

from ejcosim import paths

STOP = 10.0


def _best(fn, n: int = 3) -> dict:
    best: dict | None = None
    for _ in range(n):
        t: dict = {}
        fn(t)
        if best is None or t["setup_s"] + t["loop_s"] < best["setup_s"] + best["loop_s"]:
            best = t
    assert best is not None
    return best


def main(ssp: Path | None = None) -> int:
    from ejcosim.master.libcosim import available, libcosim_version, run_libcosim
    from ejcosim.master.loader import run_ssp

    path = Path(ssp or paths.ssp_dir() / "PTP.ssp")
    if not path.is_file():
        print(f"{path} is missing: run `make ssp`")
        return 1
    rows = [("fmpy master, Gauss-Seidel", _best(lambda t: run_ssp(path, STOP, timing=t))),
            ("fmpy master, Jacobi (ns clock)", _best(lambda t: run_ssp(path, STOP, algorithm="jacobi",
                                                                        clock="ns", timing=t)))]
    why = available()
    if why is None:
        rows.append((f"libcosim fixed-step ({libcosim_version().split(' (')[0]})",
                     _best(lambda t: run_libcosim(path, STOP, timing=t))))
    from ejcosim.master.ecos import available as ecos_missing
    from ejcosim.master.ecos import ecos_version, run_ecos

    why_ecos = ecos_missing()
    if why_ecos is None:  # (Ecos: recorded through one ecospy get per value and step)
        rows.append((f"Ecos fixed-step ({ecos_version().split(' (')[0]})",
                     _best(lambda t: run_ecos(path, STOP, timing=t))))
    print(f"closed loop from {path.name}, {STOP:g} s simulated (40 000 steps of 0.25 ms), best of 3:")
    print(f"  {'':40s} {'total':>8s} {'set-up':>8s} {'stepping':>9s} {'real-time factor':>17s}")
    for label, t in rows:
        total = t["setup_s"] + t["loop_s"]
        print(f"  {label:40s} {total:7.2f}s {t['setup_s']:7.2f}s {t['loop_s']:8.2f}s {STOP / total:16.1f}x")
    for tool, missing in (("libcosim", why), ("Ecos", why_ecos)):
        if missing is not None:
            print(f"  {tool}: not run ({missing})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
