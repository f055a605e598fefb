"""Mistakes a new user makes, each refused before any work or made to do what was meant:
build into a protected place or over an FMU of the user's, an unexpanded '~', a mount point
as a run folder, the paper's experiment list run as a scenario, the paper's results beside
the default run folders, a motion override on an archive, a sweep without its extra."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fmi_host import ROOT

from pncw_cosim.cli import main
from pncw_cosim.fmu.trust import Manifest
from pncw_cosim.master import ScenarioError, export_ssp, load_scenario
from pncw_cosim.master.outputs import MARKER, OutputError, check_output_folder
from pncw_cosim.master.scenario import available_names

ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
ACTIVE = ROOT / "scenarios" / "active.toml"


def _one_error(capsys, args: list[str]) -> str:
    assert main(args) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


@pytest.mark.parametrize("where", ["cwd", "parent", "home"])
def test_build_refuses_the_working_folder_its_parents_and_home(
    where, tmp_path, capsys, monkeypatch
):
    work = tmp_path / "home" / "work"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    out = {"cwd": ".", "parent": "..", "home": str(tmp_path / "home")}[where]
    line = _one_error(capsys, ["build", "ServoValve", "--out", out])
    assert f"--out {out}: is " in line and "expected a folder of its own" in line
    assert sorted(p.name for p in (tmp_path / "home").rglob("*")) == ["work"]


def test_build_never_replaces_an_fmu_it_did_not_write(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "ServoValve.fmu").write_bytes(b"the user's own FMU")
    line = _one_error(capsys, ["build", "ServoValve", "--out", str(mine)])
    assert "ServoValve.fmu is not one pncw-cosim built there" in line
    assert (mine / "ServoValve.fmu").read_bytes() == b"the user's own FMU"
    assert sorted(p.name for p in mine.iterdir()) == ["ServoValve.fmu"]


def test_build_rebuilds_an_fmu_it_wrote(tmp_path):
    out = tmp_path / "fmus"
    assert main(["build", "ServoValve", "--out", str(out)]) == 0
    first = (out / "ServoValve.fmu").stat().st_ino
    assert main(["build", "ServoValve", "--out", str(out)]) == 0  # its own: replaced
    assert (out / "ServoValve.fmu").stat().st_ino != first
    assert Manifest(out).matches("ServoValve.fmu")


@pytest.mark.parametrize("out", ["~", "~/results", "~user/x"])
def test_an_unexpanded_tilde_is_refused(out, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:  # by the command line's option type
        main(["run", "conventional", "--out", out])
    assert exit_.value.code == 2
    assert "starts with a '~' the shell did not expand" in capsys.readouterr().err
    with pytest.raises(OutputError, match="starts with a '~' the shell did not expand"):
        check_output_folder(Path(out), "run")  # and from Python
    assert not list(tmp_path.iterdir())


def test_a_mount_point_is_refused_as_a_run_folder(tmp_path):
    if shutil.which("unshare") is None or os.geteuid() != 0:
        pytest.skip("a private mount namespace needs unshare as root")
    mount = tmp_path / "mnt"
    mount.mkdir()
    check = (
        "from pathlib import Path; import sys\n"
        "from pncw_cosim.master.outputs import OutputError, check_output_folder\n"
        "try:\n"
        "    check_output_folder(Path(sys.argv[1]), 'run')\n"
        "except OutputError as exc:\n"
        "    print(exc)\n"
    )
    script = 'mount -t tmpfs none "$0" && exec "$@"'
    proc = subprocess.run(
        ["unshare", "-m", "sh", "-c", script, str(mount), sys.executable, "-c", check, mount],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert f"{mount}: is a mount point; expected a folder inside it" in proc.stdout


def test_the_paper_s_experiment_list_is_no_scenario():
    assert "paper" not in available_names() and "active" in available_names()
    with pytest.raises(
        ScenarioError, match="not the paper's experiment list: run 'pncw-cosim paper'"
    ):
        load_scenario("paper")


def test_paper_writes_beside_the_default_run_folders(tmp_path):
    results = tmp_path / "results"
    run = results / "active-20261217-080000"
    run.mkdir(parents=True)
    (run / MARKER).write_text(json.dumps({"written_by": "pncw-cosim", "kind": "run"}))
    (run / "summary.json").write_text("{}")
    assert check_output_folder(results, "paper") == results
    (results / "notes.txt").write_text("the user's")  # not only runs: refused
    with pytest.raises(OutputError, match="not a folder pncw-cosim wrote"):
        check_output_folder(results, "paper")


def test_a_motion_override_wins_over_the_archive_s_own_value(tmp_path, fmu_dir):
    archive = export_ssp(
        ACTIVE, tmp_path / "rig.ssp", fmu_dir=fmu_dir, overrides={"motion.v_max": 0.3}
    )
    plain = load_scenario(archive, fmu_dir=fmu_dir)
    faster = load_scenario(archive, fmu_dir=fmu_dir, overrides={"motion.v_max": 0.5})
    assert plain.instances["drive"].parameters["v_max"] == 0.3
    assert faster.instances["drive"].parameters["v_max"] == 0.5


NO_DASK = (
    "import sys\n"
    "class NoDask:\n"
    "    def find_spec(self, name, path=None, target=None):\n"
    "        if name.partition('.')[0] in ('distributed', 'pyarrow'):\n"
    "            raise ImportError('No module named ' + repr(name))\n"
    "sys.meta_path.insert(0, NoDask())\n"
    "from pncw_cosim.cli import main\n"
    "sys.exit(main(sys.argv[1:]))\n"
)


def test_a_sweep_without_its_extra_says_so_before_any_work(tmp_path):
    fmus = tmp_path / "fmus"
    command = [sys.executable, "-c", NO_DASK, "sweep", "gain_map", "--out", str(tmp_path / "s")]
    proc = subprocess.run(
        [*command, "--fmu-dir", str(fmus), "--no-plots"],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=120,
    )
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'pncw-cosim[sweep]'" in lines[0], lines
    assert not fmus.exists()  # nothing built, no case counted


# --- what a hostile user on the same machine tries -----------------------------------------


def _victim(tmp_path) -> Path:
    victim = tmp_path / "victim.txt"
    victim.write_text("the user's precious file\n")
    return victim


def test_a_probe_never_writes_through_a_link_planted_at_its_name(tmp_path):
    from pncw_cosim.files import check_writable_folder

    victim, folder = _victim(tmp_path), tmp_path / "shared"
    folder.mkdir()
    (folder / f".pncw-cosim-probe.{os.getpid()}").symlink_to(victim)
    check_writable_folder(folder)
    assert victim.read_text() == "the user's precious file\n"
    assert sorted(p.name for p in folder.iterdir()) == [f".pncw-cosim-probe.{os.getpid()}"]


def test_results_replace_a_planted_link_and_never_write_through_it(tmp_path):
    from pncw_cosim.report.tables import write_signals

    victim, folder = _victim(tmp_path), tmp_path / "out"
    folder.mkdir()
    for name in ("results.csv", "units.json"):
        (folder / name).symlink_to(victim)
    write_signals(folder, [0.0, 1.0], {"x": [1.0, 2.0]}, {"x": "m"})
    assert victim.read_text() == "the user's precious file\n"
    assert not (folder / "results.csv").is_symlink()
    assert (folder / "results.csv").read_text() == "time,x\n0.0,1.0\n1.0,2.0\n"
    assert sorted(p.name for p in folder.iterdir()) == ["results.csv", "units.json"]


def test_a_reference_sweep_into_a_planted_folder_leaves_the_user_s_file(tmp_path, capsys):
    victim, out = _victim(tmp_path), tmp_path / "ref"
    out.mkdir()
    (out / MARKER).write_text(json.dumps({"written_by": "pncw-cosim", "kind": "reference-sweep"}))
    (out / "reference_sweep.json").symlink_to(victim)
    args = ["reference-sweep", "--velocities", "0.5", "--no-plots", "--out", str(out)]
    assert main(args) == 0
    assert victim.read_text() == "the user's precious file\n"
    assert json.loads((out / "reference_sweep.json").read_text())[0]["velocity_m_s"] == 0.5


def test_fmus_beside_a_shared_scenario_folder_are_not_the_default(tmp_path):
    from pncw_cosim.fmu.trust import cache_root
    from pncw_cosim.master.scenario import default_fmu_dir

    shared = tmp_path / "shared"
    (shared / "fmus").mkdir(parents=True)
    (shared / "fmus").chmod(0o777)  # another user may put FMUs there
    (shared / "work").mkdir()
    scenario = shared / "work" / "conventional.toml"
    shutil.copy(ACTIVE.with_name("conventional.toml"), scenario)
    assert default_fmu_dir(scenario).parent == cache_root()
    (shared / "fmus").chmod(0o755)  # the user's own checkout: used
    assert default_fmu_dir(scenario) == shared / "fmus"


def test_a_cache_below_a_folder_others_can_change_is_refused(tmp_path, monkeypatch):
    from pncw_cosim.fmu.trust import UntrustedFolder, cache_folder

    shared = tmp_path / "xdg"
    shared.mkdir()
    shared.chmod(0o777)  # not sticky: another user could swap pncw-cosim/ inside it
    monkeypatch.setenv("XDG_CACHE_HOME", str(shared))
    with pytest.raises(UntrustedFolder, match="above it is writable by others"):
        cache_folder("fmus-x")
    shared.chmod(0o1777)  # sticky, as /tmp: only an entry's owner may rename it
    assert cache_folder("fmus-x") == shared / "pncw-cosim" / "fmus-x"


def test_a_cache_below_another_user_s_folder_is_refused(tmp_path, monkeypatch):
    from pncw_cosim.fmu.trust import UntrustedFolder, cache_folder

    if os.geteuid() != 0:
        pytest.skip("another user's folder needs root to make")
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    os.chown(theirs, 12345, 12345)
    monkeypatch.setenv("XDG_CACHE_HOME", str(theirs / "xdg"))
    (theirs / "xdg").mkdir()
    with pytest.raises(UntrustedFolder, match="owned by uid 12345"):
        cache_folder("fmus-x")


TMPDIR_COMMANDS = {
    "run": ["run", "conventional", "--no-plots", "--fmu-dir", "{fmus}"],
    "build": ["build", "CylinderTank"],
    "sweep": ["sweep", "gain_map", "--fmu-dir", "{fmus}"],
}


@pytest.mark.parametrize("verb", TMPDIR_COMMANDS)
def test_a_tmpdir_others_could_change_is_refused_before_any_work(verb, tmp_path):
    shared = tmp_path / "shared-tmp"
    shared.mkdir()
    shared.chmod(0o777)  # not sticky: another user could swap a scratch folder inside it
    env = {**ENV, "TMPDIR": str(shared)}
    command = [sys.executable, "-m", "pncw_cosim"]
    command += [a.format(fmus=tmp_path / "fmus") for a in TMPDIR_COMMANDS[verb]]
    command += ["--out", str(tmp_path / "out")]
    proc = subprocess.run(command, capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip()
    assert f"TMPDIR {shared}: the folder {shared} is writable by others" in line
    assert "\n" not in line and not list(shared.iterdir()) and not (tmp_path / "out").exists()
    assert not (tmp_path / "fmus").exists()


@pytest.mark.parametrize("option", ["--out", "--fmu-dir"])
def test_an_unexpanded_tilde_is_refused_by_every_writing_option(option, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    command = [sys.executable, "-m", "pncw_cosim", "export-ssp", "active", "--out", "x.ssp"]
    command += [option, "~/x"]
    proc = subprocess.run(command, capture_output=True, text=True, env=ENV, timeout=120)
    assert proc.returncode == 2
    assert "starts with a '~' the shell did not expand" in proc.stderr.splitlines()[-1]
    assert not list(tmp_path.iterdir())


def test_a_reference_sweep_never_writes_through_a_planted_runs_link(tmp_path):
    mine = tmp_path / "mine"
    (mine / "conventional_v0.5").mkdir(parents=True)
    (mine / "conventional_v0.5" / "results.csv").write_text("precious\n")
    out = tmp_path / "ref"
    out.mkdir()
    (out / MARKER).write_text(json.dumps({"written_by": "pncw-cosim", "kind": "reference-sweep"}))
    (out / "runs").symlink_to(mine)
    args = ["reference-sweep", "--velocities", "0.5", "--no-plots", "--out", str(out)]
    assert main(args) == 2
    assert (mine / "conventional_v0.5" / "results.csv").read_text() == "precious\n"
