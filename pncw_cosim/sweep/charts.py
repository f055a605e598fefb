"""The charts of a study, from its table: a contour map over two grid axes, a histogram of a
Monte Carlo metric with the probability of exceeding a level, or maps of several metrics."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..report.plots import pyplot, save_figure
from .study import Study

LABELS = {
    "peak_kPa": "peak pressure variation [kPa]",
    "limit_cycle_kPa": "limit cycle at rest, peak to peak [kPa]",
}


def _label(metric: str) -> str:
    return LABELS.get(metric, metric)


def study_rows(study: Study, table, fmu_hash: str) -> list[dict]:
    """The table's rows of this study's cases (done ones), in case order."""
    keys = {study.case_key(c, fmu_hash) for c in study.cases}
    rows = [r for r in table.rows.values() if r["key"] in keys and r.get("status") == "done"]
    return sorted(rows, key=lambda r: r["case"])


def exceedance(values, level: float) -> tuple[float, float, float]:
    """P(value > level) and its 95 % Wilson interval (low, high)."""
    n = len(values)
    k = int(np.sum(np.asarray(values) > level))
    p, z = k / n, 1.96
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return p, max(centre - half, 0.0), min(centre + half, 1.0)


def write_chart(study: Study, rows: list[dict], out: Path) -> Path | None:
    """The study's chart as <out>/<study name>.png (None when it names no chart)."""
    kind = study.chart.get("kind")
    if not kind or not rows:
        return None
    plt = pyplot()
    path = Path(out) / f"{study.path.stem}.png"
    draw = {"contour": _contour, "histogram": _histogram, "maps": _maps}[kind]
    fig = draw(plt, study, rows)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def _grid(study: Study, rows: list[dict], metric: str):
    x_name, y_name = study.chart["x"], study.chart["y"]
    xs = sorted({r[x_name] for r in rows})
    ys = sorted({r[y_name] for r in rows})
    grid = np.full((len(ys), len(xs)), np.nan)
    for r in rows:
        grid[ys.index(r[y_name]), xs.index(r[x_name])] = r.get(metric, np.nan)
    return np.array(xs), np.array(ys), grid


def _axis_title(study: Study, name: str) -> str:
    axis = next(a for a in study.axes if a.name == name)
    what = {"diameter": " (equivalent diameter)", "factor": " (factor)"}.get(axis.meaning, "")
    return f"{name}{what} [{axis.unit}] -> {', '.join(axis.sets)}"


def _log_spaced(values) -> bool:
    values = np.asarray(values)
    return values.size > 2 and values.min() > 0 and values.max() / values.min() > 10


def _contour(plt, study, rows):
    from matplotlib.colors import LogNorm  # matplotlib: an optional extra, loaded by pyplot()

    metric, level = study.chart.get("metric", "peak_kPa"), study.chart.get("level")
    xs, ys, grid = _grid(study, rows, metric)
    fig, ax = plt.subplots(figsize=(8, 5.5))
    low, high = np.nanmin(grid), np.nanmax(grid)
    if low > 0 and high / low > 20:  # a wide range: levels on a log scale
        levels = np.geomspace(low, high, 15)
        filled = ax.contourf(xs, ys, grid, levels=levels, cmap="viridis", norm=LogNorm(low, high))
    else:
        filled = ax.contourf(xs, ys, grid, levels=14, cmap="viridis")
    fig.colorbar(filled, ax=ax, label=_label(metric), format="%.3g")
    ax.plot(*np.meshgrid(xs, ys), "k.", markersize=2)
    if level is not None and np.nanmin(grid) < level < np.nanmax(grid):
        line = ax.contour(xs, ys, grid, levels=[level], colors="w", linewidths=2)
        ax.clabel(line, fmt=lambda v: f"{v:g} kPa")
    if _log_spaced(xs):
        ax.set_xscale("log")
    if _log_spaced(ys):
        ax.set_yscale("log")
    ax.set_xlabel(_axis_title(study, study.chart["x"]))
    ax.set_ylabel(_axis_title(study, study.chart["y"]))
    ax.set_title(f"{study.description}\n{len(rows)} cases", fontsize=10)
    fig.tight_layout()
    return fig


def _histogram(plt, study, rows):
    metric, level = study.chart.get("metric", "peak_kPa"), study.chart.get("level", 15.0)
    values = np.array([r[metric] for r in rows if metric in r])
    p, low, high = exceedance(values, level)
    fig, ax = plt.subplots(figsize=(8, 5))
    ax.hist(values, bins=max(10, int(np.sqrt(values.size))), color="tab:blue", alpha=0.8)
    ax.axvline(level, color="tab:red", linewidth=2, label=f"{level:g} kPa")
    ax.set_xlabel(_label(metric))
    ax.set_ylabel("cases")
    ax.legend()
    ax.set_title(
        f"{study.description}\n{values.size} cases: P(> {level:g} kPa) = {p:.3f} "
        f"(95 % interval {low:.3f}-{high:.3f})",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def _maps(plt, study, rows):
    metrics = study.chart.get("metrics", ["peak_kPa"])
    fig, axes = plt.subplots(1, len(metrics), figsize=(6 * len(metrics), 5), squeeze=False)
    for ax, metric in zip(axes[0], metrics, strict=True):
        xs, ys, grid = _grid(study, rows, metric)
        mesh = ax.pcolormesh(
            np.arange(xs.size + 1) - 0.5, np.arange(ys.size + 1) - 0.5, grid, cmap="magma_r"
        )
        fig.colorbar(mesh, ax=ax, label=_label(metric))
        middle = (np.nanmin(grid) + np.nanmax(grid)) / 2
        for (i, j), value in np.ndenumerate(grid):
            shade = "white" if value > middle else "black"  # legible on the cell's colour
            ax.text(j, i, f"{value:.1f}", ha="center", va="center", fontsize=8, color=shade)
        ax.set_xticks(range(xs.size), [f"{x:.3g}" for x in xs], rotation=45)
        ax.set_yticks(range(ys.size), [f"{y:.3g}" for y in ys])
        ax.set_xlabel(_axis_title(study, study.chart["x"]))
        ax.set_ylabel(_axis_title(study, study.chart["y"]))
    fig.suptitle(f"{study.description} ({len(rows)} cases)", fontsize=10)
    fig.tight_layout()
    return fig
