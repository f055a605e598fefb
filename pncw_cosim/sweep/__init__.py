"""Design studies at scale: sweeps and Monte Carlo over a scenario's parameters, on Dask.

``pncw-cosim sweep STUDY.toml --out DIR`` (or :func:`run_sweep`): the study file
(:mod:`.study`) names a scenario and its axes; the cases run on a Dask LocalCluster of
processes, or on an existing scheduler (:mod:`.engine`), each a co-simulation or the
monolithic reference (:mod:`.cases`); one row per case goes to DIR/cases.parquet and
cases.csv (:mod:`.table`), resumable; the study's chart to DIR/<study>.png (:mod:`.charts`).
"""

from __future__ import annotations

from pathlib import Path

from .engine import SweepError, SweepRun, fmu_bundle, require_sweep_extra, run_cases
from .study import Study, load_study, resolve_study, scenario_path

__all__ = ["Study", "SweepError", "SweepRun", "load_study", "run_sweep"]


def run_sweep(
    path,
    out,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    fmu_dir=None,
    retry_failed: bool = False,
    progress=None,
    chart: bool = True,
) -> SweepRun:
    """Run a study file into the folder out: the cases not finished there, then the chart.

    Everything is checked first (the study, its scenario, every case's values against the
    FMUs' declared ranges): a ScenarioError names the file, the key and the value before any
    case runs. The FMUs are built when missing or stale, as for a run.
    """
    from ..fmu.build import ensure_built
    from ..fmu.trust import temp_root
    from ..master import _fmi_of, _fmu_names
    from ..master.scenario import default_fmu_dir
    from ..report.plots import figures_wanted
    from .charts import study_rows, write_chart

    temp_root()  # a TMPDIR others could swap scratch folders in is refused before any work
    require_sweep_extra()  # before the FMUs are built and the cases counted
    path = resolve_study(path)
    study_probe = load_study_scenario(path)
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else default_fmu_dir(study_probe)
    log = lambda m: progress and progress(m)  # noqa: E731
    ensure_built(fmu_dir, _fmu_names(study_probe), log=log, fmi=_fmi_of(study_probe))
    study = load_study(path, fmu_dir=fmu_dir)
    fmus, fmu_hash = fmu_bundle(study)
    out = Path(out)
    run = run_cases(
        study,
        out,
        fmus,
        fmu_hash,
        scheduler=scheduler,
        workers=workers,
        retry_failed=retry_failed,
        progress=progress,
    )
    run.study, run.fmu_hash = study, fmu_hash
    if figures_wanted(chart):  # matplotlib missing: a warning, the table written
        write_chart(study, study_rows(study, run.table, fmu_hash), out)
    return run


def load_study_scenario(path: Path) -> Path:
    """The scenario file a study names (before its FMUs are known)."""
    from ..master.scenario import ScenarioError, not_found, read_toml

    if not Path(path).exists():
        raise not_found(path, "study", "studies")
    given = read_toml(Path(path)).get("scenario")
    if not isinstance(given, str) or not given:
        raise ScenarioError(path, "scenario", given, "a scenario name or path")
    return scenario_path(Path(path), given)
