"""Command-line interface: ``python -m ejcosim COMMAND`` — a thin layer over the library.

Every command ends through one error path (:func:`main`): the package's own errors
(:class:`~ejcosim.errors.EjcosimError`: FMU calls, the master, SSP and parameter files, paths,
identification, sweeps) and a file that is missing or cannot be read or written print one line
``error: …`` naming the file or the field, and the exit code says what happened
(:data:`EXIT_CODES`). Only an internal bug prints a traceback."""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path
from typing import Any

from ejcosim import paths
from ejcosim.errors import EjcosimError, UsageError
from ejcosim.experiments import GROUPS
from ejcosim.names import EJR

#: The exit codes of every command.
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
EXIT_CODES: dict[int, str] = {
    EXIT_OK: "success",
    EXIT_FAILED: "the run failed: the package's error, or a file missing, unreadable or unwritable",
    EXIT_USAGE: "bad usage: an unknown option, or a value out of its range",
    3: "ejcosim stability only: the loop is unstable at a posture",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C)",
}


class _Parser(argparse.ArgumentParser):
    """argparse with the package's error line: ``error: PROG: message`` and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USAGE, f"error: {self.prog}: {message} (see {self.prog} --help)\n")


def _os_message(e: OSError) -> str:
    """``path: reason`` of a failed file operation (the second path of a rename too)."""
    where = " -> ".join(str(f) for f in (e.filename, e.filename2) if f is not None)
    return f"{where}: {e.strerror or e}" if where else str(e)


def guarded(command: Any, *args: Any) -> int:
    """Run ``command(*args)`` and return its exit code; the package's errors and failed file
    operations become one ``error:`` line on stderr and their exit code (:data:`EXIT_CODES`)."""
    try:
        return int(command(*args))
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except EjcosimError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_FAILED
    except OSError as e:
        print(f"error: {_os_message(e)}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def plant_report(out: Path, fmu: Path) -> int:
    """Resonances of the plant at the identification posture vs the paper: CSV, Markdown, PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ejcosim.experiments.plant import linearised_frequencies, resonance_table, simulated_frf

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




def robustness_command(identified: Path, out: Path) -> int:
    """``ejcosim robustness``: run :func:`ejcosim.experiments.elastic.run_robustness`, replace its
    section of ``out/summary.md`` (or start the file) and print the section."""
    from ejcosim.experiments.elastic import robustness_markdown, run_robustness

    out.mkdir(parents=True, exist_ok=True)
    res = run_robustness(identified, out, print)
    text = "\n".join(robustness_markdown(res))
    summary = out / "summary.md"
    old = summary.read_text() if summary.is_file() else ""
    head = old.split("## Elastic-joint feedforward: robustness")[0].rstrip("\n")
    summary.write_text((head + "\n\n" if head else "") + text)
    print(text)
    return 0


class _Version(argparse.Action):
    """``--version``: the version and each FMU's GUID (:func:`ejcosim.system.export.version_text`)."""

    def __call__(self, parser: argparse.ArgumentParser, *_: object) -> None:
        from ejcosim.system.export import version_text

        print(version_text())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    """The ``ejcosim`` parser with every subcommand."""
    from ejcosim.cli import identification as identify_cli
    from ejcosim.cli import simulate as simulate_cli
    from ejcosim.cli import ssp as ssp_cli
    from ejcosim.cli import stability as stability_cli
    from ejcosim.cli import sweep as sweep_cli

    p = _Parser(prog="python -m ejcosim", description=__doc__.split("\n\n")[0])
    p.add_argument("--version", action=_Version, nargs=0, help="print the version and each FMU's GUID")
    sub = p.add_subparsers(dest="command", required=True)
    x = sub.add_parser("export", help="write the FMUs, the .ssp archives and the parameter sets to a folder")
    x.add_argument("--out", type=Path, required=True, help="the folder (created; files there are replaced)")
    x.add_argument("--fmu-dir", type=Path, default=None,
                   help="the built FMUs (default: the installed package's, else the checkout's fmus/)")
    r = sub.add_parser("plant-report", help="plant resonances at the identification posture vs the paper")
    r.add_argument("--out", type=Path, default=Path("out"), help="output folder (default: out)")
    r.add_argument("--fmu", type=Path, default=None,
                   help="the plant FMU (default: ElasticJointRobot.fmu in fmus/ or $EJCOSIM_FMU_DIR)")
    e = sub.add_parser("experiments", help="run the paper's experiments: figures, CSV and summary.md")
    e.add_argument("--out", type=Path, default=Path("out"), help="output folder (default: out)")
    e.add_argument("--only", action="append", choices=list(GROUPS),
                   help="run only this group (repeatable): step = Figs. 6/7, ptp = Figs. 8-10 and the "
                        "linearised loop, cp = Figs. 11-15, elastic = rigid vs elastic-joint feedforward, "
                        "workspace = the elastic FF over random moves and squares in every master ordering")
    rb = sub.add_parser("robustness", help="feedforward robustness: identified controller model, k_G / mass "
                                           "sensitivity; appended to summary.md")
    rb.add_argument("--identified", type=Path, default=Path("out/identification/TV800_identified.ssv"),
                    help="the identified set (default: out/identification/TV800_identified.ssv)")
    rb.add_argument("--out", type=Path, default=Path("out"),
                    help="output folder with summary.md (default: out)")
    simulate_cli.add_arguments(sub.add_parser("simulate", help=simulate_cli.HELP))
    ssp_cli.add_arguments(sub)
    identify_cli.add_arguments(sub.add_parser("identify", help=identify_cli.HELP))
    pr = sub.add_parser("perturb-robot",
                        help="write a seeded, physically consistent variant of the nominal robot")
    pr.add_argument("--seed", type=int, required=True, help="seed of the variant")
    pr.add_argument("--out", type=Path, required=True,
                    help="the variant's .ssv (its description: .json beside)")
    pr.add_argument("--ssp-dir", type=Path, default=None, help="folder of the SSP sources (nominal set)")
    sweep_cli.add_arguments(sub.add_parser("sweep", help=sweep_cli.HELP))
    stability_cli.add_arguments(sub.add_parser("stability", help=stability_cli.HELP))
    return p


def main(argv: list[str] | None = None) -> int:
    """Parse the command line and run the command; returns its exit code (:data:`EXIT_CODES`)."""
    import warnings

    # a warning (a unit missing on one side of a connection, say) is one line, like an error
    warnings.formatwarning = lambda message, *_a, **_k: f"warning: {message}\n"
    return guarded(_run, build_parser().parse_args(argv))


def _run(a: argparse.Namespace) -> int:
    """Run the parsed command (errors go through :func:`guarded`)."""
    from ejcosim.cli import identification as identify_cli
    from ejcosim.cli import simulate as simulate_cli
    from ejcosim.cli import ssp as ssp_cli
    from ejcosim.cli import stability as stability_cli
    from ejcosim.cli import sweep as sweep_cli

    if a.command == "plant-report":
        return plant_report(a.out, a.fmu or paths.fmu_path(EJR))
    if a.command == "experiments":
        from ejcosim.experiments.paper import run_all

        a.out.mkdir(parents=True, exist_ok=True)
        run_all(a.out, only=tuple(a.only) if a.only else GROUPS)
        print((a.out / "summary.md").read_text())
        return 0
    if a.command == "export":
        from ejcosim.system.export import export

        print(f"wrote {len(export(a.out, a.fmu_dir))} files into {a.out}")
        return 0
    if a.command == "robustness":
        return robustness_command(a.identified, a.out)
    if a.command == "identify":
        return identify_cli.run(a)
    if a.command == "perturb-robot":
        from ejcosim.model.perturb import main_perturb

        return main_perturb(a.seed, a.out, a.ssp_dir)
    if a.command == "sweep":
        return sweep_cli.run(a)
    if a.command == "stability":
        return stability_cli.run(a)
    if a.command == "simulate":
        return simulate_cli.run(a)
    if a.command in ssp_cli.COMMANDS:
        return ssp_cli.run(a)
    raise AssertionError(f"command {a.command!r} has no handler")


if __name__ == "__main__":
    sys.exit(main())
