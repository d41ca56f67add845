"""Command-line interface: ``python -m ejcosim COMMAND`` — a thin layer over the library."""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def plant_report(out: Path, fmu: Path) -> int:
    """Resonances of the plant at the identification posture vs the paper: CSV, Markdown, PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from .plant_analysis import linearised_frequencies, resonance_table, simulated_frf

    out.mkdir(parents=True, exist_ok=True)
    rows = resonance_table(fmu)
    tmp = out / "plant_resonances.csv.tmp"
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    tmp.replace(out / "plant_resonances.csv")
    lines = ["| frequency | paper (Hz) | linearised FMU (Hz) | simulated FMU FRF (Hz) | vs paper |",
             "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['name']} | {r['paper_Hz']:.0f} | {r['linearised_Hz']:.2f} | "
                     f"{r['simulated_Hz']:.2f} | {r['deviation_percent']:+.1f} % |")
    (out / "plant_resonances.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    lin = linearised_frequencies(fmu)
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    for ax, j in zip(axes.flat, (1, 2, 3, 5), strict=True):
        frf = simulated_frf(fmu, j)
        sel = (frf.freq > 1) & (frf.freq < 200)
        ax.loglog(frf.freq[sel], np.abs(frf.frf[sel]), lw=1)
        for key, f in lin.items():
            if key.endswith(str(j)):
                ax.axvline(f, ls="--", c="r" if key.startswith("f_P") else "g", lw=0.8)
        ax.set_title(f"joint {j}: u{j} → motor velocity (others braked)")
        ax.set_ylabel("|FRF| (rad/s per V)")
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("frequency (Hz)")
    fig.suptitle("ElasticJointRobot FRFs at the identification posture (dashed: linearisation)")
    fig.tight_layout()
    fig.savefig(out / "plant_frf.png", dpi=120)
    print(f"wrote {out / 'plant_resonances.csv'}, {out / 'plant_resonances.md'}, {out / 'plant_frf.png'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Parse the command line and run the command."""
    p = argparse.ArgumentParser(prog="python -m ejcosim", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("plant-report", help="plant resonances at the identification posture vs the paper")
    r.add_argument("--out", type=Path, default=Path("out"), help="output folder (default: out)")
    r.add_argument("--fmu", type=Path, default=ROOT / "fmus" / "ElasticJointRobot.fmu",
                   help="the plant FMU (default: fmus/ElasticJointRobot.fmu)")
    a = p.parse_args(argv)
    if a.command == "plant-report":
        return plant_report(a.out, a.fmu)
    return 2


if __name__ == "__main__":
    sys.exit(main())
