"""Messages that name the user's mistake, and one line (exit 2) for every bad command.

In-process for the messages; through ``python -m pncw_cosim`` in a subprocess for the exit
codes and the one-line errors.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from pncw_cosim.master import RunError, ScenarioError, SetupError, load_scenario, run_scenario
from pncw_cosim.master.experiment import override_warnings
from pncw_cosim.master.scenario import option_names
from pncw_cosim.master.schema import SHOWN_LENGTH, shown

ROOT = Path(__file__).resolve().parents[1]
ACTIVE = ROOT / "scenarios" / "active.toml"


def cli(*args, cwd=None):
    """python -m pncw_cosim with this checkout first on the path."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    command = [sys.executable, "-m", "pncw_cosim", *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, env=env, cwd=cwd, timeout=300)


def one_error_line(proc) -> str:
    """The error line of a refused command: exit 2, no traceback, one line (argparse's
    usage lines aside)."""
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if not line.startswith(("usage:", " "))]
    assert len(lines) == 1, proc.stderr
    return lines[0]


def scenario_file(tmp_path, old="", new="", extra="") -> Path:
    """active.toml with one text replaced and a tail added, written to tmp_path."""
    text = ACTIVE.read_text()
    assert old in text
    path = tmp_path / "edited.toml"
    path.write_text(text.replace(old, new, 1) + extra)
    return path


# 1. an FMU's refusal names the overrides in force


def test_a_refused_run_names_the_overrides_in_force_with_their_units(fmu_dir):
    with pytest.raises(RunError) as info, pytest.warns(UserWarning, match="D_bore"):
        run_scenario(ACTIVE, fmu_dir=fmu_dir, overrides={"plant.D_bore": 63.0}, plots=False)
    assert str(info.value).endswith("(overrides in force: plant.D_bore = 63 m)")


def test_a_run_an_fmu_refuses_exits_1_naming_the_overrides(fmu_dir, tmp_path):
    sets = ["--set", "plant.D_bore=63", "--no-plots"]
    proc = cli("run", "active", "--fmu-dir", fmu_dir, "--out", tmp_path / "o", *sets)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    failed = [line for line in proc.stderr.splitlines() if line.startswith("pncw-cosim:")]
    assert len(failed) == 1 and failed[0].startswith("pncw-cosim: run failed: instance '")
    assert failed[0].endswith("(overrides in force: plant.D_bore = 63 m)")


def test_a_refusal_at_setup_names_the_overrides_and_exits_2(fmu_dir, tmp_path):
    overrides = {"drive.reference": "file", "drive.trajectory_file": "nope.csv"}
    with pytest.raises(SetupError) as info:
        run_scenario(ACTIVE, fmu_dir=fmu_dir, overrides=overrides, plots=False)
    assert str(info.value).endswith(
        "(overrides in force: drive.reference = 'file', drive.trajectory_file = 'nope.csv')"
    )
    sets = ["--set", "drive.reference=file", "--set", "drive.trajectory_file=nope.csv"]
    proc = cli("run", "active", "--fmu-dir", fmu_dir, "--out", tmp_path / "o", *sets)
    assert "overrides in force: drive.reference = 'file'" in one_error_line(proc)


def test_a_refused_run_without_overrides_names_none(fmu_dir, tmp_path):
    path = scenario_file(
        tmp_path, 'fmu = "CylinderTank"', 'fmu = "CylinderTank"\nparameters = { D_bore = 63.0 }'
    )
    with pytest.raises(RunError) as info:
        run_scenario(path, fmu_dir=fmu_dir, plots=False)
    assert "overrides in force" not in str(info.value)


# 2. an override far from its default is warned about


@pytest.mark.parametrize(
    "key,value,warned",
    [
        ("ctrl.G_e", 4.0, "ctrl.G_e = 4 1/Pa is 1e+05 times its default 4e-05 1/Pa"),
        ("plant.D_bore", 63.0, "plant.D_bore = 63 m is 788 times its default 0.08 m"),
        ("plant.D_bore", 0.0007, "plant.D_bore = 0.0007 m is 0.00875 times its default 0.08 m"),
        ("plant.D_bore", 8.0, None),  # 100 times: still plausible
        ("plant.D_bore", 0.0008, None),  # a hundredth
        ("ctrl.sigma_p", 500.0, None),  # a zero default: no ratio
        ("plant.D_bore", 0.0, None),  # zero: an effect switched off, not a unit
        ("plant.tank_model", "finite", None),  # not a Real
        ("motion.v_max", 100.0, "motion.v_max = 100 m/s is 200 times its default 0.5 m/s"),
    ],
)
def test_an_override_far_from_its_default_gets_one_warning(fmu_dir, key, value, warned):
    scenario = load_scenario(ACTIVE, fmu_dir=fmu_dir, overrides={key: value})
    found = override_warnings(scenario)
    assert found == ([] if warned is None else [found[0]])
    if warned is not None:
        assert found[0].startswith(warned)


def test_the_warning_reaches_the_command_s_stderr(fmu_dir, tmp_path):
    proc = cli(
        "run",
        "active",
        "--fmu-dir",
        fmu_dir,
        "--out",
        tmp_path / "o",
        "--no-plots",
        "--set",
        "ctrl.G_e=4",
    )
    assert proc.returncode == 0, proc.stderr
    warned = [line for line in proc.stderr.splitlines() if "ctrl.G_e" in line]
    assert warned == [
        "warning: ctrl.G_e = 4 1/Pa is 1e+05 times its default 4e-05 1/Pa: values are in SI "
        "units (m, not mm; Pa, not bar)"
    ]


# 3. options by name


def test_an_option_takes_its_name_from_set_and_from_the_file(fmu_dir, tmp_path):
    by_set = load_scenario(ACTIVE, fmu_dir=fmu_dir, overrides={"plant.tank_model": "finite"})
    bare = load_scenario(ACTIVE, fmu_dir=fmu_dir, overrides={"tank_model": "finite"})
    path = scenario_file(
        tmp_path, 'fmu = "FuzzySMC"', 'fmu = "FuzzySMC"\nparameters = { law = "pi" }'
    )
    in_file = load_scenario(path, fmu_dir=fmu_dir)
    assert by_set.instances["plant"].parameters["tank_model"] == 1
    assert bare.instances["plant"].parameters["tank_model"] == 1
    assert in_file.instances["ctrl"].parameters["law"] == 2
    numbered = load_scenario(ACTIVE, fmu_dir=fmu_dir, overrides={"plant.tank_model": 1})
    assert numbered.instances["plant"].parameters["tank_model"] == 1


@pytest.mark.parametrize("value", ["finit", 2, 0.5, -1, "1"])
def test_a_wrong_option_lists_the_choices(fmu_dir, value):
    with pytest.raises(ScenarioError) as info:
        load_scenario(ACTIVE, fmu_dir=fmu_dir, overrides={"plant.tank_model": value})
    message = str(info.value)
    assert "key 'instances.plant.parameters.tank_model'" in message
    assert "expected one of ['ideal', 'finite'] (0 = ideal, 1 = finite)" in message
    assert ("did you mean 'finite'?" in message) == (value == "finit")


def test_a_wrong_option_name_on_the_command_line_is_one_line(fmu_dir, tmp_path):
    sets = ["--set", "plant.tank_model=finit"]
    line = one_error_line(cli("run", "active", "--fmu-dir", fmu_dir, "--out", tmp_path, *sets))
    assert line.endswith(
        "key 'instances.plant.parameters.tank_model' = 'finit' is invalid: expected one of "
        "['ideal', 'finite'] (0 = ideal, 1 = finite); did you mean 'finite'?"
    )


def test_the_fmus_declare_every_option_s_names_in_the_enumeration_s_order(fmus):
    from fmpy import read_model_description

    from pncw_cosim.components import COMPONENTS, component

    declared = {}
    for name in COMPONENTS:
        for variable in read_model_description(str(fmus[name])).modelVariables:
            declared[(name, variable.name)] = option_names(variable)
    for name in COMPONENTS:
        for variable in component(name).VARIABLES:
            assert declared[(name, variable.name)] == variable.choices, (name, variable.name)
    assert declared[("CylinderTank", "tank_model")] == ("ideal", "finite")
    assert declared[("FuzzySMC", "noise_seed")] == ()  # an Integer that is no option


# 4. did you mean


@pytest.mark.parametrize(
    "overrides,key,hint",
    [
        ({"plant.D_bor": 0.05}, "instances.plant.parameters.D_bor", "did you mean 'D_bore'?"),
        ({"D_bor": 0.05}, "D_bor", "did you mean 'D_bore'?"),
        ({"plnt.D_bore": 0.05}, "plnt.D_bore", "did you mean 'plant'?"),
        ({"motion.v_mx": 0.3}, "motion.v_mx", "v_max"),
    ],
)
def test_an_unknown_name_gets_the_closest_known_one(fmu_dir, overrides, key, hint):
    with pytest.raises(ScenarioError) as info:
        load_scenario(ACTIVE, fmu_dir=fmu_dir, overrides=overrides)
    assert f"key '{key}'" in str(info.value) and hint in str(info.value)


def test_an_unknown_key_of_the_file_gets_the_closest_known_one(fmu_dir, tmp_path):
    for old, new, key, hint in (
        ("coupling =", "couplng =", "couplng", "did you mean 'coupling'?"),
        ("step = 0.01 ", "stp = 0.01 ", "instances.ctrl.stp", "did you mean 'step'?"),
    ):
        with pytest.raises(ScenarioError) as info:
            load_scenario(scenario_file(tmp_path, old, new), fmu_dir=fmu_dir)
        assert f"key '{key}'" in str(info.value) and hint in str(info.value)


def test_an_unknown_instance_or_variable_in_a_connection_gets_the_closest(fmu_dir, tmp_path):
    for old, new, hint in (
        ('"plant.P_b -> valve.P_b"', '"plnt.P_b -> valve.P_b"', "did you mean 'plant'?"),
        ('"plant.P_b -> valve.P_b"', '"plant.P_bb -> valve.P_b"', "did you mean 'P_b'?"),
    ):
        with pytest.raises(ScenarioError) as info:
            load_scenario(scenario_file(tmp_path, old, new), fmu_dir=fmu_dir)
        assert "key 'connections[0]'" in str(info.value) and hint in str(info.value)


def test_unknown_scenario_and_study_names_list_the_known_ones(tmp_path):
    line = one_error_line(cli("run", "activ", "--out", tmp_path / "o", cwd=tmp_path))
    assert "activ: no such scenario file; did you mean 'active'?" in line
    assert "conventional" in line and "cnc_cycle" in line
    line = one_error_line(cli("sweep", "gain_mop", "--out", tmp_path / "s", cwd=tmp_path))
    assert "gain_mop: no such study file; did you mean 'gain_map'?" in line
    assert "active_robustness" in line


# 5. python -m pncw_cosim


def test_the_package_runs_as_the_command():
    proc = cli("--version")
    assert proc.returncode == 0 and proc.stdout.startswith("pncw-cosim ")


# 6. one line instead of a traceback, and what was accepted silently


def test_a_value_is_quoted_cut_to_a_readable_length():
    assert shown("x" * 10) == repr("x" * 10)
    long = shown("x" * 1000)
    assert len(long) == SHOWN_LENGTH and long.endswith("...")
    assert shown(10**5000) == "an integer of about 5001 digits"
    assert shown({"A_t": 10**5000}) == "a dict holding an integer too long to print"
    assert shown(-(10**5000)) == "an integer of about 5001 digits"
    message = str(ScenarioError("f.toml", "k", 10**5000, "a number"))
    assert (
        message == "f.toml: key 'k' = an integer of about 5001 digits is invalid: expected a number"
    )


def test_a_5000_digit_integer_in_a_scenario_table_is_named_by_its_length(fmu_dir):
    from pncw_cosim.master.scenario import scenario_from_data

    data = {"instances": {"plant": {"fmu": "CylinderTank", "parameters": {"A_t": 10**5000}}}}
    with pytest.raises(ScenarioError) as info:
        scenario_from_data(Path("t.toml"), data, fmu_dir=fmu_dir)
    assert str(info.value).startswith(
        "t.toml: key 'instances.plant.parameters.A_t' = an integer of about 5001 digits is invalid"
    )


@pytest.mark.parametrize("value", ['"x"', "3", "[1, 2]"])
def test_instances_of_the_wrong_type_get_one_line(fmu_dir, tmp_path, value):
    path = tmp_path / "bad.toml"
    path.write_text(f"instances = {value}\n")
    line = one_error_line(cli("run", path, "--fmu-dir", fmu_dir, "--out", tmp_path / "o"))
    quoted = value.replace('"', "'")
    assert f"bad.toml: key 'instances' = {quoted} is invalid" in line
    assert "expected a table of at least one FMU instance" in line


def test_a_5000_digit_integer_in_a_scenario_file_gets_one_line(fmu_dir, tmp_path):
    path = scenario_file(
        tmp_path,
        'fmu = "CylinderTank"',
        'fmu = "CylinderTank"\nparameters = { A_t = ' + "9" * 5000 + " }",
    )
    line = one_error_line(cli("run", path, "--fmu-dir", fmu_dir, "--out", tmp_path / "o"))
    assert "edited.toml: a TOML file whose integers have at most" in line
    assert len(line) < 200


@pytest.mark.parametrize(
    "extra,key,expected",
    [
        (
            '[metrics]\npressure = "plant.z"\n',
            "metrics.pressure",
            "a variable in Pa for the pressure metric, not m",
        ),
        (
            '[metrics]\nmotor_force = "plant.P_b"\n',
            "metrics.motor_force",
            "in N for the motor_force metric, not Pa",
        ),
        (
            '[metrics]\nposition = "drive.F_m"\n',
            "metrics.position",
            "in m for the position metric, not N",
        ),
        ('[metrics]\npressure = "plant.P_bb"\n', "metrics.pressure", "did you mean 'P_b'?"),
        ('[metrics]\npressure = "plnt.P_b"\n', "metrics.pressure", "did you mean 'plant'?"),
        ('[metrics]\npressure = "valve.P_b"\n', "metrics.pressure", "a recorded variable"),
        (
            '[[segments]]\nname = "a"\nfrom = 1.0\nto = 100.0\n',
            "segments[0].to",
            "<= the stop time 2.42 s",
        ),
    ],
)
def test_metrics_and_segments_are_checked(fmu_dir, tmp_path, extra, key, expected):
    path = scenario_file(tmp_path, extra=extra)
    with pytest.raises(ScenarioError) as info:
        run_scenario(path, fmu_dir=fmu_dir, plots=False)
    assert f"key '{key}'" in str(info.value) and expected in str(info.value)


def test_a_step_longer_than_the_run_is_refused(fmu_dir, tmp_path):
    path = scenario_file(tmp_path, "step = 0.01 ", "step = 1000 ")
    line = one_error_line(cli("run", path, "--fmu-dir", fmu_dir, "--out", tmp_path / "o"))
    assert "key 'instances.ctrl.step' = 1000.0 is invalid" in line
    assert "a step no longer than the run (stop time 2.42 s)" in line


def test_a_segment_beyond_the_stop_time_exits_2(fmu_dir, tmp_path):
    path = scenario_file(tmp_path, extra='[[segments]]\nname = "late"\nfrom = 2.0\nto = 3.0\n')
    line = one_error_line(
        cli("export-ssp", path, "--fmu-dir", fmu_dir, "--out", tmp_path / "r.ssp")
    )
    assert "key 'segments[0].to' = 3.0 is invalid" in line


@pytest.mark.parametrize("workers", ["-3", "0", "two", "9" * 5000])
def test_a_worker_count_below_one_is_refused_by_the_parser(tmp_path, workers):
    line = one_error_line(cli("sweep", "gain_map", "--out", tmp_path / "s", "--workers", workers))
    assert line.startswith("pncw-cosim sweep: error: argument --workers: ")
    assert line.endswith("expected a whole number of at least 1") and len(line) < 160


STUDY = """
scenario = "{scenario}"
[[axes]]
name = "V_t"
sets = ["{sets}"]
values = [0.01, 0.04]
"""


@pytest.mark.parametrize(
    "scenario,sets,key,hint",
    [
        ("conventinal", "plant.V_t", "scenario", "did you mean 'conventional'?"),
        ("conventional", "plant.V_tank", "axes[0].sets", "did you mean 'plant.V_t'?"),
    ],
)
def test_a_study_s_unknown_scenario_or_parameter_gets_the_closest(
    fmu_dir, tmp_path, scenario, sets, key, hint
):
    pytest.importorskip("distributed")
    from pncw_cosim.sweep import load_study

    path = tmp_path / "study.toml"
    path.write_text(STUDY.format(scenario=scenario, sets=sets))
    with pytest.raises(ScenarioError) as info:
        load_study(path, fmu_dir=fmu_dir)
    assert f"key '{key}'" in str(info.value) and hint in str(info.value)


def test_a_study_whose_segments_end_after_the_run_is_refused_before_any_case(fmu_dir, tmp_path):
    pytest.importorskip("distributed")
    from pncw_cosim.sweep import load_study

    scenario = scenario_file(tmp_path, extra='[[segments]]\nname = "a"\nfrom = 1.0\nto = 9.0\n')
    path = tmp_path / "study.toml"
    path.write_text(STUDY.format(scenario=scenario.name, sets="plant.V_t"))
    with pytest.raises(ScenarioError, match=r"key 'segments\[0\].to' = 9.0"):
        load_study(path, fmu_dir=fmu_dir)


def test_setting_an_output_says_it_is_an_output_not_that_it_does_not_exist():
    from pncw_cosim.fmu.slave import FmuUsageError, slave_class

    slave = slave_class("ServoValve")(instance_name="output-set", resources=None)
    vr = next(vr for vr, var in slave.vars.items() if var.name == "mdot_v")
    with pytest.raises(FmuUsageError) as info:
        slave.set_real([vr], [0.0])
    assert f"value reference {vr} is 'mdot_v', output: not settable" in str(info.value)
