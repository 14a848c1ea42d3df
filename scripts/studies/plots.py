"""Plots of a study's table: heat maps over two grid axes, histograms of a sample."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

# metric -> (title, unit, factor from SI)
PLOTTED = {
    "pass_end_s": ("end of the first pass", "s", 1.0),
    "p1_max_Pa": ("peak inlet pressure p1 (start transient)", "MPa", 1e-6),
    "p1_pass_max_Pa": ("peak inlet pressure p1 in the pass", "MPa", 1e-6),
}
# Line plots over one input show every metric.
LINES = dict(PLOTTED, **{
    "p_min_Pa": ("lowest line pressure (cavitation margin)", "MPa", 1e-6),
    "v_max_m_s": ("peak conveyor velocity", "m/s", 1.0),
    "M_M_absmax_Nm": ("peak |motor torque|", "N·m", 1.0),
    "E_hyd_J": ("hydraulic energy per pass", "J", 1.0),
})
QUANTILES = (0.05, 0.5, 0.95)


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _label(table: pa.Table, name: str) -> str:
    unit = (table.schema.field(name).metadata or {}).get(b"unit", b"").decode()
    return f"{name} [{unit}]" if unit and unit != "1" else name


def heatmaps(table: pa.Table, x: str, y: str, out: Path) -> list[Path]:
    """Per metric, a heat map over (x, y): in each cell the worst (largest) value over
    all other axes' runs; cells whose runs all failed are left blank and marked."""
    plt = _pyplot()
    data = table.to_pydict()
    xs, ys = sorted(set(data[x])), sorted(set(data[y]))
    # Inputs that vary within a cell are the ones each cell's worst value is taken over.
    cells: dict = {}
    for k in range(table.num_rows):
        cells.setdefault((data[x][k], data[y][k]), []).append(k)
    others = [n for n in _input_columns(table) if n not in (x, y)
              and any(len({data[n][k] for k in ks}) > 1 for ks in cells.values())]
    written = []
    for metric, (title, unit, factor) in PLOTTED.items():
        grid = np.full((len(ys), len(xs)), np.nan)
        for xv, yv, value, ok in zip(data[x], data[y], data[metric], data["ok"]):
            if ok and value is not None and np.isfinite(value):
                i, j = ys.index(yv), xs.index(xv)
                grid[i, j] = value * factor if np.isnan(grid[i, j]) else max(grid[i, j], value * factor)
        fig, ax = plt.subplots(figsize=(1.2 + 0.75 * len(xs), 1.6 + 0.55 * len(ys)))
        mesh = ax.pcolormesh(np.arange(len(xs) + 1), np.arange(len(ys) + 1),
                             np.ma.masked_invalid(grid), cmap="viridis", shading="flat")
        fig.colorbar(mesh, ax=ax, label=f"{title} [{unit}]")
        for i in range(len(ys)):
            for j in range(len(xs)):
                v = grid[i, j]
                text = "×" if np.isnan(v) else f"{v:.3g}"
                ax.text(j + 0.5, i + 0.5, text, ha="center", va="center", fontsize=7,
                        color="w" if np.isnan(v) or v < np.nanmean(grid) else "k")
        ax.set_xticks(np.arange(len(xs)) + 0.5, [f"{v:.4g}" for v in xs], rotation=45, fontsize=8)
        ax.set_yticks(np.arange(len(ys)) + 0.5, [f"{v:.4g}" for v in ys], fontsize=8)
        ax.set_xlabel(_label(table, x))
        ax.set_ylabel(_label(table, y))
        worst = f"worst over {', '.join(others)}" if others else "one run per cell"
        ax.set_title(f"{title}\n({worst}; × = no completed pass or failed)", fontsize=9)
        written.append(_save(plt, fig, out / f"heatmap_{metric}.png"))
    return written


def histograms(table: pa.Table, out: Path, quantiles=QUANTILES) -> list[Path]:
    """Per metric, the histogram of the completed runs with the quantiles marked."""
    plt = _pyplot()
    data = table.to_pydict()
    written = []
    for metric, (title, unit, factor) in PLOTTED.items():
        values = np.array([v * factor for v, ok in zip(data[metric], data["ok"])
                           if ok and v is not None and np.isfinite(v)])
        fig, ax = plt.subplots(figsize=(7, 4))
        if len(values):
            ax.hist(values, bins=min(50, max(5, len(values) // 20)), color="tab:blue", alpha=0.8)
            for q, value in zip(quantiles, np.quantile(values, quantiles)):
                ax.axvline(value, color="k", ls="--", lw=1)
                ax.text(value, ax.get_ylim()[1] * 0.95, f" {q:.0%}: {value:.4g}", rotation=90,
                        va="top", ha="right", fontsize=8)
        ax.set_xlabel(f"{title} [{unit}]")
        ax.set_ylabel("runs")
        ax.set_title(f"{title}: {len(values)} of {table.num_rows} runs with a completed pass",
                     fontsize=10)
        written.append(_save(plt, fig, out / f"hist_{metric}.png"))
    return written


def _groups(x: np.ndarray, sample: bool) -> list[np.ndarray]:
    """Run indices per point of the x axis: each grid value, or for a sample bins of
    about equal count (at least 10 runs each, at most 20 bins)."""
    if not sample:
        return [np.flatnonzero(x == v) for v in np.unique(x)]
    order = np.argsort(x, kind="stable")
    n_bins = max(1, min(20, len(x) // 10))
    return [b for b in np.array_split(order, n_bins) if len(b)]


def lines(table: pa.Table, x: str, out: Path, sample: bool) -> list[Path]:
    """Per metric, the metric over one input: a line through the runs of a one-axis grid;
    where several runs share a point (a sample, or other inputs varying) the median with
    the 5-95 % band of those runs, and the runs as dots."""
    plt = _pyplot()
    data = table.to_pydict()
    ok = np.array(data["ok"], dtype=bool)
    xs = np.array(data[x], dtype=float)
    written = []
    for metric, (title, unit, factor) in LINES.items():
        y = np.array([v * factor if v is not None else np.nan for v in data[metric]])
        good = ok & np.isfinite(y)
        fig, ax = plt.subplots(figsize=(7, 4))
        groups = [g[good[g]] for g in _groups(xs, sample)]
        groups = [g for g in groups if len(g)]
        if groups:
            centre = np.array([np.median(xs[g]) for g in groups])
            q = np.array([np.quantile(y[g], QUANTILES) for g in groups])
            if max(len(g) for g in groups) > 1:
                ax.plot(xs[good], y[good], ".", ms=3, color="tab:gray", alpha=0.5, label="runs")
                ax.fill_between(centre, q[:, 0], q[:, 2], color="tab:blue", alpha=0.25,
                                label="5–95 %")
                ax.plot(centre, q[:, 1], "-o", ms=3, color="tab:blue", label="median")
                ax.legend(fontsize=8)
            else:
                ax.plot(centre, q[:, 1], "-o", ms=3, color="tab:blue")
        ax.set_xlabel(_label(table, x))
        ax.set_ylabel(f"{title} [{unit}]")
        failed = int((~good).sum())
        ax.set_title(f"{title} over {x}" + (f" ({failed} runs without a value)" if failed else ""),
                     fontsize=10)
        ax.grid(alpha=0.3)
        written.append(_save(plt, fig, out / f"line_{metric}.png"))
    return written


def varying_inputs(table: pa.Table) -> list[str]:
    """The inputs with more than one value in the table."""
    return [n for n in _input_columns(table) if len(set(table.column(n).to_pylist())) > 1]


def plot_study(table: pa.Table, kind: str, axes: tuple | None, out: Path) -> tuple[list[Path], str]:
    """The study's plots and, where some or all cannot be drawn, why.

    Grid: heat maps over two axes (given, or the first two varying inputs), a
    line per metric over one. Sample: histograms, and lines with their band over
    the one varying input (or the one given as --axes).
    """
    if not any(table.column("ok").to_pylist()):
        return [], "no plots: no run completed"
    varying = varying_inputs(table)
    if kind == "monte_carlo":
        written = histograms(table, out)
        x = axes[0] if axes else (varying[0] if len(varying) == 1 else None)
        if x is None:
            return written, ("no line plots: a sample of several inputs plots over the one "
                             "given as --axes NAME")
        return written + lines(table, x, out, sample=True), ""
    axes = tuple(axes) if axes else tuple(varying[:2])
    if len(axes) == 2:
        return heatmaps(table, axes[0], axes[1], out), ""
    if len(axes) == 1:
        return lines(table, axes[0], out, sample=False), ""
    return [], "no plots: no input varies (one run), nothing to plot against"


def _input_columns(table: pa.Table) -> list[str]:
    """The FMU inputs of the table: the columns between `run` and the metrics."""
    names = table.column_names
    return names[1:names.index("pass_end_s")]
