"""Plots of a sweep's results table (PNG, into ``<out>/plots``), drawn from the table only.

- ``scatter_<figure>.png``: the figure against each variable column (one panel per column),
  coloured by grid case;
- ``tornado.png`` (Monte-Carlo sweeps): Spearman rank correlation of each figure with each random
  variable, one bar per grid case, sorted by the largest |ρ|;
- ``distribution.png`` (Monte-Carlo sweeps): histograms of each figure per grid case, with median
  and 5-95 % range in the legend;
- ``heatmap_<figure>.png`` (sweeps with two grid variables): the figure's mean over the samples on
  the grid.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ejcosim.sweep.figures import COLUMNS, UNITS
from ejcosim.sweep.table import read_table

__all__ = ["distribution", "grid_cases", "plot_all", "summary", "tornado"]


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _meta(out: Path) -> dict[str, Any]:
    return json.loads((out / "sweep.json").read_text())


def _value_label(x: Any) -> str:
    if isinstance(x, bool):
        return "on" if x else "off"
    if isinstance(x, float):
        return f"{x:.4g}"
    if isinstance(x, list):
        return "[" + ", ".join(f"{v:.3g}" for v in x) + "]"
    return str(x)


def grid_cases(table: Mapping[str, Sequence[Any]], grid_labels: Sequence[str]) -> list[str]:
    """A readable label of each row's grid case, e.g. ``enable_TVFB=on`` ('all' without a grid)."""
    n = len(table["variant"])
    if not grid_labels:
        return ["all"] * n
    return [", ".join(f"{g}={_value_label(table[g][i])}" for g in grid_labels) for i in range(n)]


def _figure_columns(meta: Mapping[str, Any], table: Mapping[str, Sequence[Any]]) -> list[str]:
    cols = [c for f in meta["spec"]["figures"] for c in COLUMNS[f] if c != "u_peak_joint"]
    return [c for c in cols if c in table]


def _random_columns(meta: Mapping[str, Any]) -> list[str]:
    out = []
    for v in meta["spec"]["variables"]:
        if v["distribution"] is None:
            continue
        if v["elements"]:
            out += [f"{v['label']}[{i}]" for i in v["elements"]]
        else:
            out.append(v["label"])
    return out


def _grid_labels(meta: Mapping[str, Any]) -> list[str]:
    return [v["label"] for v in meta["spec"]["variables"] if v["distribution"] is None]


def _axis(col: str) -> str:
    u = UNITS.get(col, "")
    return f"{col} ({u})" if u else col


def _ok(table: Mapping[str, Sequence[Any]]) -> np.ndarray:
    return np.array([s == "ok" for s in table["status"]])


def summary(out: str | Path) -> dict[str, dict[str, dict[str, float]]]:
    """Per grid case and figure column: n, median, mean, 5 % and 95 % quantiles, min, max of the
    runs with status ok (NaN values, e.g. not settled, counted in ``n_nan``)."""
    out = Path(out)
    meta, table = _meta(out), read_table(out)
    cases = np.array(grid_cases(table, _grid_labels(meta)))
    ok = _ok(table)
    res: dict[str, dict[str, dict[str, float]]] = {}
    for case in dict.fromkeys(cases):
        res[case] = {}
        for col in _figure_columns(meta, table):
            x = np.array(table[col], dtype=float)[(cases == case) & ok]
            fin = x[np.isfinite(x)]
            q = np.quantile(fin, [0.05, 0.5, 0.95]) if len(fin) else [math.nan] * 3
            res[case][col] = {"n": int(len(x)), "n_nan": int(len(x) - len(fin)), "median": float(q[1]),
                              "mean": float(fin.mean()) if len(fin) else math.nan, "q05": float(q[0]),
                              "q95": float(q[2]), "min": float(fin.min()) if len(fin) else math.nan,
                              "max": float(fin.max()) if len(fin) else math.nan}
    return res


def plot_all(out: str | Path, spec: Any = None) -> list[Path]:
    """Draw every plot that applies to the sweep in ``out`` (module docstring); returns the files.
    ``spec`` is not needed (the folder's ``sweep.json`` says what was swept); kept for callers
    that have it."""
    out = Path(out)
    plt = _plt()
    meta, table = _meta(out), read_table(out)
    d = out / "plots"
    d.mkdir(exist_ok=True)
    figs = _figure_columns(meta, table)
    rand = _random_columns(meta)
    grid = _grid_labels(meta)
    cases = np.array(grid_cases(table, grid))
    ok = _ok(table)
    files: list[Path] = []
    case_list = list(dict.fromkeys(cases))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    xcols = rand + [g for g in grid if _numeric(table[g])]
    for f in figs:
        y = np.array(table[f], dtype=float)
        if not xcols or not np.isfinite(y[ok]).any():
            continue
        n = len(xcols)
        ncol = min(n, 4)
        nrow = math.ceil(n / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 2.6 * nrow), squeeze=False, sharey=True)
        for ax, xc in zip(axes.flat, xcols):
            x = np.array(table[xc], dtype=float)
            for k, case in enumerate(case_list):
                sel = (cases == case) & ok
                ax.scatter(x[sel], y[sel], s=10, color=colors[k % len(colors)], label=case, alpha=0.8)
            ax.set_xlabel(_axis(xc), fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(True, alpha=0.3)
        for ax in axes[:, 0]:
            ax.set_ylabel(_axis(f), fontsize=8)
        for ax in list(axes.flat)[n:]:
            ax.set_visible(False)
        if len(case_list) > 1:
            axes.flat[0].legend(fontsize=7)
        fig.suptitle(f"{f} against each variable ({int(ok.sum())} runs)", fontsize=10)
        fig.subplots_adjust(left=0.08, right=0.98, bottom=0.7 / (2.6 * nrow), top=1 - 0.4 / (2.6 * nrow),
                            hspace=0.5, wspace=0.1)
        files.append(_save(fig, d / f"scatter_{f}.png", plt))
    if rand and figs:
        files.append(_tornado(table, figs, rand, cases, case_list, ok, d, plt, colors))
        files.append(_distribution(table, figs, cases, case_list, ok, d, plt, colors))
    if len(grid) == 2:
        for f in figs:
            files.append(_heatmap(table, f, grid, ok, d, plt))
    return files


def tornado(out: str | Path, columns: Sequence[str], path: str | Path) -> Path:
    """The tornado plot of the chosen figure columns against the random variables, at ``path``."""
    out = Path(out)
    plt = _plt()
    meta, table = _meta(out), read_table(out)
    cases = np.array(grid_cases(table, _grid_labels(meta)))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    return _tornado(table, list(columns), _random_columns(meta), cases, list(dict.fromkeys(cases)),
                    _ok(table), Path(path).parent, plt, colors, Path(path).name)


def distribution(out: str | Path, columns: Sequence[str], path: str | Path, title: str | None = None) -> Path:
    """Histograms of the chosen figure columns per grid case, as one PNG at ``path``."""
    out = Path(out)
    plt = _plt()
    meta, table = _meta(out), read_table(out)
    cases = np.array(grid_cases(table, _grid_labels(meta)))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    return _distribution(table, list(columns), cases, list(dict.fromkeys(cases)), _ok(table),
                         Path(path).parent, plt, colors, Path(path).name, title)


def _numeric(vals: Sequence[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals if v is not None)


def _save(fig: Any, path: Path, plt: Any) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _tornado(table: Mapping[str, Sequence[Any]], figs: list[str], rand: list[str], cases: np.ndarray,
             case_list: list[str], ok: np.ndarray, d: Path, plt: Any, colors: list[str],
             name: str = "tornado.png") -> Path:
    from scipy.stats import spearmanr

    ncol = 2 if len(figs) == 4 else min(len(figs), 3)
    nrow = math.ceil(len(figs) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 0.28 * len(rand) * nrow + 1.2 * nrow),
                             squeeze=False)
    for ax, f in zip(axes.flat, figs):
        y = np.array(table[f], dtype=float)
        rho = np.zeros((len(case_list), len(rand)))
        for k, case in enumerate(case_list):
            sel = (cases == case) & ok & np.isfinite(y)
            for j, xc in enumerate(rand):
                x = np.array(table[xc], dtype=float)[sel]
                rho[k, j] = spearmanr(x, y[sel]).statistic if sel.sum() >= 8 and np.ptp(y[sel]) > 0 else 0.0
        order = np.argsort(np.abs(rho).max(axis=0))
        hgt = 0.8 / len(case_list)
        for k, case in enumerate(case_list):
            ax.barh(np.arange(len(rand)) + (k - (len(case_list) - 1) / 2) * hgt, rho[k, order], height=hgt,
                    color=colors[k % len(colors)], label=case)
        ax.set_yticks(np.arange(len(rand)), [rand[j] for j in order], fontsize=7)
        ax.axvline(0, color="k", lw=0.6)
        ax.set_xlim(-1, 1)
        ax.set_title(f, fontsize=9)
        ax.set_xlabel("Spearman ρ", fontsize=8)
        ax.tick_params(axis="x", labelsize=7)
    for ax in list(axes.flat)[len(figs):]:
        ax.set_visible(False)
    if len(case_list) > 1:
        axes.flat[0].legend(fontsize=7)
    fig.suptitle("tornado: rank correlation of each figure with each variable", fontsize=10)
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.08, top=0.9, hspace=0.5, wspace=0.45)
    return _save(fig, d / name, plt)


def _distribution(table: Mapping[str, Sequence[Any]], figs: list[str], cases: np.ndarray,
                  case_list: list[str], ok: np.ndarray, d: Path, plt: Any, colors: list[str],
                  name: str = "distribution.png", title: str | None = None) -> Path:
    ncol = 2 if len(figs) == 4 else min(len(figs), 3)
    nrow = math.ceil(len(figs) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.8 * ncol, 3.2 * nrow), squeeze=False)
    for ax, f in zip(axes.flat, figs):
        y = np.array(table[f], dtype=float)
        fin = y[ok & np.isfinite(y)]
        if not len(fin):
            ax.set_title(f"{f}: no finite values", fontsize=9)
            continue
        bins = np.linspace(fin.min(), fin.max(), 21) if np.ptp(fin) > 0 else 10
        for k, case in enumerate(case_list):
            x = y[(cases == case) & ok]
            x = x[np.isfinite(x)]
            if not len(x):
                continue
            q05, q50, q95 = np.quantile(x, [0.05, 0.5, 0.95])
            ax.hist(x, bins=bins, alpha=0.55, color=colors[k % len(colors)],
                    label=f"{case}: median {q50:.3g}, 5-95 % {q05:.3g}-{q95:.3g}")
        ax.set_xlabel(_axis(f), fontsize=8)
        ax.set_ylabel("runs", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6)
    for ax in list(axes.flat)[len(figs):]:
        ax.set_visible(False)
    fig.suptitle(title or "distribution of the figures over the samples", fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.1 if nrow > 1 else 0.16,
                        top=0.9 if nrow > 1 else 0.84, hspace=0.45, wspace=0.25)
    return _save(fig, d / name, plt)


def _heatmap(table: Mapping[str, Sequence[Any]], f: str, grid: list[str], ok: np.ndarray, d: Path,
             plt: Any) -> Path:
    gx, gy = grid
    xs = list(dict.fromkeys(_value_label(v) for v in table[gx]))
    ys = list(dict.fromkeys(_value_label(v) for v in table[gy]))
    z = np.full((len(ys), len(xs)), np.nan)
    y = np.array(table[f], dtype=float)
    for i, yl in enumerate(ys):
        for j, xl in enumerate(xs):
            sel = np.array([_value_label(a) == xl and _value_label(b) == yl
                            for a, b in zip(table[gx], table[gy])])
            vals = y[sel & ok]
            vals = vals[np.isfinite(vals)]
            if len(vals):
                z[i, j] = vals.mean()
    fig, ax = plt.subplots(figsize=(1.0 + 0.9 * len(xs), 1.0 + 0.6 * len(ys)))
    im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), xs, fontsize=7, rotation=45)
    ax.set_yticks(range(len(ys)), ys, fontsize=7)
    for i in range(len(ys)):
        for j in range(len(xs)):
            if np.isfinite(z[i, j]):
                ax.text(j, i, f"{z[i, j]:.3g}", ha="center", va="center", fontsize=6, color="w")
    ax.set_xlabel(gx, fontsize=8)
    ax.set_ylabel(gy, fontsize=8)
    fig.colorbar(im, ax=ax, label=_axis(f))
    ax.set_title(f"{f} (mean over samples)", fontsize=9)
    fig.tight_layout()
    return _save(fig, d / f"heatmap_{f}.png", plt)
