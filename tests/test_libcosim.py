"""The active rig's FMUs in an independent importer: libcosim, wired as the active rig."""

from __future__ import annotations

import numpy as np
import pytest
from fmi_host import ROOT

from pncw_cosim.master.osp import osp_from_scenario
from pncw_cosim.metrics import experiment_stop_time
from pncw_cosim.params import default_parameters

STOP = experiment_stop_time(default_parameters())  # s: the 0.5 m/s paper motion

libcosim = pytest.importorskip("libcosimpy.CosimExecution")


def active_rig_osp(folder, fmu_dir):
    return osp_from_scenario(ROOT / "scenarios" / "active.toml", fmu_dir, folder)


def test_libcosim_runs_the_active_rig(tmp_path, fmu_dir):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    active_rig_osp(tmp_path, fmu_dir)
    execution = CosimExecution.from_osp_config_file(str(tmp_path))
    observer = CosimObserver.create_time_series()
    execution.add_observer(observer)
    series = {}
    for instance, variable in [("plant", "P_b"), ("plant", "z"), ("ctrl", "u")]:
        index = execution.slave_index_from_instance_name(instance)
        refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
        observer.start_time_series(index, refs[variable], CosimVariableType.REAL)
        series[(instance, variable)] = (index, refs[variable])
    stop = STOP
    stop_ns = round(stop * 1e9)  # libcosim counts time in integer nanoseconds
    assert execution.simulate_until(stop_ns)
    assert execution.status().current_time == stop_ns
    values = {}
    for key, (index, ref) in series.items():
        _, _, samples = observer.time_series_real_samples(index, ref, 1, 5000)
        values[key] = np.array(samples)
        expected = round(stop / (1e-2 if key[0] == "ctrl" else 1e-3))  # the controller: 10 ms
        assert len(samples) == expected and np.all(np.isfinite(samples))
    p = default_parameters()
    P_b, z, u = values[("plant", "P_b")], values[("plant", "z")], values[("ctrl", "u")]
    assert np.max(np.abs(P_b - p.P_d)) < 20e3  # held near the set-point
    assert np.max(np.abs(P_b - p.P_d)) > 1e3  # and the motion did disturb it
    assert z.min() == pytest.approx(p.z_bottom, abs=2e-3) and z[-1] == pytest.approx(
        p.z_top, abs=1e-3
    )
    assert np.abs(u).max() > 0.5  # the controller acted


def test_libcosim_and_our_jacobi_master_agree_bit_for_bit(tmp_path, fmu_dir):
    from pncw_cosim.master import run_scenario
    from pncw_cosim.master.osp import run_libcosim

    active_rig_osp(tmp_path, fmu_dir)
    _, theirs = run_libcosim(tmp_path, STOP, "plant", "P_b")
    text = (ROOT / "scenarios" / "active.toml").read_text()
    jacobi = tmp_path / "active_jacobi.toml"
    jacobi.write_text(text.replace('coupling = "gauss-seidel"', 'coupling = "jacobi"'))
    ours = run_scenario(jacobi, fmu_dir=fmu_dir)["plant.P_b"]
    assert len(theirs) == len(ours) - 1
    np.testing.assert_array_equal(theirs, ours[1:])  # bit for bit: the FMUs keep their own time
