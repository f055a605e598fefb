"""Figures in the manner of the paper's Figs. 9 and 10 (matplotlib, the ``plot`` extra)."""

from __future__ import annotations

import functools
import math
from pathlib import Path

from ..files import staged_name

#: what a command says, once and before its work, when it cannot draw its figures
MISSING = "figures skipped: pip install 'pncw-cosim[plot]'"


@functools.cache
def plotting_available() -> bool:
    """Whether matplotlib can be imported (the one check of every command that draws)."""
    try:
        import matplotlib  # noqa: F401  (a broken install fails here too, not after the work)
    except ImportError:
        return False
    return True


def save_figure(fig, path: Path, **options) -> None:
    """A figure saved as a PNG that replaces path atomically (staged beside it: a link at
    path is replaced, never written through)."""
    path = Path(path)
    staged = staged_name(path)
    try:
        fig.savefig(staged, format="png", **options)
        staged.replace(path)
    finally:
        staged.unlink(missing_ok=True)


def figures_wanted(wanted: bool, say=None) -> bool:
    """Whether to draw figures: wanted and matplotlib there. When it is missing, say(MISSING)
    (default: a warning) so that the command writes everything else and does not fail after
    its work; the CLI asks before the work, and passes on no figures."""
    if wanted and not plotting_available():
        if say is None:
            import warnings

            warnings.warn(MISSING, stacklevel=2)
        else:
            say(MISSING)
        return False
    return wanted


def pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise RuntimeError(
            "plotting needs matplotlib: pip install 'pncw-cosim[plot]' (or pass --no-plots)"
        ) from exc
    return plt


def pressure_span(runs, P_d: float, band: float | None = None) -> float:
    """Half-height [Pa] of the pressure axis, the one rule of every such figure: the largest
    deviation from P_d (or the band, if wider) plus 15 %, rounded up to 5 kPa."""
    largest = max(float(abs(P_b - P_d).max()) for _, _, P_b, _ in runs)
    return math.ceil(max(largest, band or 0.0) * 1.15 / 5e3) * 5e3


def pressure_by_velocity(
    runs, P_d: float, path: Path, title: str, band: float | None = None
) -> Path:
    """Chamber pressure and position against time, one curve per setting velocity, about the
    set-point P_d [Pa] (with a shaded +-band [Pa] if given).

    ``runs`` is a sequence of (velocity [m/s], t [s], P_b [Pa], z [m]).
    """
    plt = pyplot()
    fig, (ax_p, ax_z) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for v, t, P_b, z in runs:
        ax_p.plot(t, P_b / 1e3, label=f"{v:g} m/s")
        ax_z.plot(t, z * 1e3, label=f"{v:g} m/s")
    if band is not None:
        ax_p.axhspan(
            (P_d - band) / 1e3,
            (P_d + band) / 1e3,
            color="tab:green",
            alpha=0.12,
            label=f"±{band / 1e3:g} kPa (the paper's)",
        )
    span = pressure_span(runs, P_d, band)
    ax_p.set_ylim((P_d - span) / 1e3, (P_d + span) / 1e3)
    ax_p.axhline(P_d / 1e3, color="k", lw=0.8, ls="--", label="set-point")
    ax_p.set_ylabel("chamber-B pressure P_b [kPa abs]")
    ax_p.set_title(title)
    ax_p.legend(ncol=3, fontsize=8)
    ax_p.grid(alpha=0.3)
    ax_z.set_ylabel("position z [mm]")
    ax_z.set_xlabel("time t [s]")
    ax_z.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)
    return path


def _column(result, suffix: str):
    for name, values in result.columns.items():
        if name.endswith(suffix):
            return name, values
    return None, None


def run_figures(result, out: Path, overrides: dict | None = None) -> list[Path]:
    """pressure.png, motion.png and motor_force.png of one run (what is recorded of them),
    titled with the scenario and its overrides."""
    plt = pyplot()
    t, written = result.t, []
    specs = [
        ("pressure.png", [(".P_b", 1e-3, "chamber-B pressure P_b [kPa abs]")]),
        ("motion.png", [(".z", 1e3, "position z [mm]"), (".z_dot", 1.0, "velocity [m/s]")]),
        ("motor_force.png", [(".F_m", 1.0, "motor force F_m [N]")]),
    ]
    for filename, panels in specs:
        found = [(s, f, label, *_column(result, s)) for s, f, label in panels]
        found = [x for x in found if x[3] is not None]
        if not found:
            continue
        fig, axes = plt.subplots(
            len(found), 1, figsize=(8, 3 + 2 * len(found)), sharex=True, squeeze=False
        )
        for ax, (_, factor, label, name, values) in zip(axes[:, 0], found, strict=True):
            ax.plot(t, values * factor, label=name)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        _shade_segments(axes[:, 0], result.scenario.segments)
        axes[-1, 0].set_xlabel("time t [s]")
        title = result.scenario.description or result.scenario.path.name
        if overrides:
            title += "\n" + ", ".join(f"{k} = {_value(v)}" for k, v in overrides.items())
        axes[0, 0].set_title(title, fontsize=10, pad=14 if result.scenario.segments else 6)
        fig.tight_layout()
        save_figure(fig, out / filename, dpi=110)
        plt.close(fig)
        written.append(out / filename)
    return written


def _value(value) -> str:
    return f"{value:g}" if isinstance(value, (int, float)) else str(value)


def _shade_segments(axes, segments) -> None:
    """The scenario's segments as alternating bands, named along the top panel."""
    for i, (name, start, end) in enumerate(segments):
        for ax in axes:
            ax.axvspan(start, end, color="0.85" if i % 2 == 0 else "0.93", zorder=0)
        axes[0].text(
            (start + end) / 2,
            1.0,
            name,
            transform=axes[0].get_xaxis_transform(),
            ha="center",
            va="bottom",
            fontsize=7,
        )
