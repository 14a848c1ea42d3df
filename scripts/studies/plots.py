"""Plots of a study's table: heat maps over two grid axes, histograms of a sample."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

# metric -> (title, unit, factor from SI)
PLOTTED = {
    "pass_end_s": ("end of the first pass", "s", 1.0),
    "p1_max_Pa": ("peak inlet pressure p1", "MPa", 1e-6),
}


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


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
        fig.tight_layout()
        path = out / f"heatmap_{metric}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    return written


def histograms(table: pa.Table, out: Path, quantiles=(0.05, 0.5, 0.95)) -> list[Path]:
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
        fig.tight_layout()
        path = out / f"hist_{metric}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    return written


def _input_columns(table: pa.Table) -> list[str]:
    """The FMU inputs of the table: the columns between `run` and the metrics."""
    names = table.column_names
    return names[1:names.index("pass_end_s")]


def default_axes(table: pa.Table) -> tuple[str, str] | None:
    """The first two inputs with more than one value, or None."""
    varying = [n for n in _input_columns(table) if len(set(table.column(n).to_pylist())) > 1]
    return (varying[0], varying[1]) if len(varying) >= 2 else None
