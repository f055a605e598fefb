"""Where the bundled CPython of a native FMU runs from, in a C host without Python: memory
first, then a private folder in TMPDIR, /tmp, XDG_RUNTIME_DIR, then the FMU's extraction
folder; one refusal naming each place when none works; what a killed host left is reclaimed
(never another user's entry, never through a link); one interpreter for every binary of a
process; quiet at a Python host's exit. Each probe runs in a subprocess; the hardened
machines are made with unshare (root): a pid namespace whose vm.memfd_noexec is 2 forbids an
executable memfd, tmpfs mounts make a folder noexec or read-only."""

from __future__ import annotations

import os
import platform
import re
import shutil
import subprocess
import sys
import urllib.parse
from pathlib import Path

import numpy as np
import pytest
from fmi_host import ROOT
from fmpy import read_model_description
from test_standalone import CC, HOSTS, _extract, _plan

from pncw_cosim.fmu import native_build
from pncw_cosim.studies.reference_results import CASES, read_csv

NAME = "ServoValve"
MEMFD_SYSCTL = Path("/proc/sys/vm/memfd_noexec")
HOLD = Path("/media")  # a mount point outside /tmp, used only inside the test's namespaces
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler for the test hosts")


def _compiled(folder: Path, source: str) -> Path:
    import fmpy

    exe = folder / Path(source).stem
    headers = Path(fmpy.__file__).parent / "c-code"
    command = [CC, "-O2", "-I", str(headers), "-o", str(exe), str(HOSTS / source)]
    subprocess.run([*command, "-ldl", "-lpthread"], check=True)
    return exe


@pytest.fixture(scope="module")
def csv_host(tmp_path_factory):
    return _compiled(tmp_path_factory.mktemp("hosts"), "csv_host.c")


@pytest.fixture(scope="module")
def probe_host(tmp_path_factory):
    return _compiled(tmp_path_factory.mktemp("hosts"), "probe_host.c")


def _can_unshare() -> bool:
    if os.geteuid() != 0 or shutil.which("unshare") is None or not MEMFD_SYSCTL.exists():
        return False
    if not HOLD.is_dir():
        return False
    probe = ["unshare", "-m", "-p", "-f", "--mount-proc", "true"]
    return subprocess.run(probe, capture_output=True).returncode == 0


HARDENED = pytest.mark.skipif(
    not _can_unshare(), reason="needs root, unshare -m -p and vm.memfd_noexec (Linux 6.3)"
)


def _servo(fmus, folder: Path) -> tuple[list[str], Path]:
    """csv_host's arguments for ServoValve extracted to folder, and its output file."""
    md = read_model_description(str(fmus[NAME]))
    _extract(fmus[NAME], folder)
    variables = {v.name: v for v in md.modelVariables}
    inputs = [k for k in read_csv(ROOT / "fmus" / NAME / "in.csv") if k != "time"]
    outputs = _real_outputs(fmus)
    out = folder.parent / "out.csv"
    given = shutil.copy(ROOT / "fmus" / NAME / "in.csv", folder.parent)  # a checkout below /tmp
    options = [f"{variables[k].valueReference}={v}" for k, v in CASES[NAME][0].items()]
    assert all(variables[k].type == "Integer" for k in CASES[NAME][0])
    return [
        str(folder / "binaries" / "linux64" / f"{NAME}.so"),
        "file://" + urllib.parse.quote(str(folder / "resources")),
        md.guid,
        str(given),
        str(out),
        "0.001",
        str(CASES[NAME][1]),
        ",".join(str(variables[k].valueReference) for k in inputs),
        ",".join(str(variables[k].valueReference) for k in outputs),
        *options,
    ], out


def _real_outputs(fmus) -> list[str]:
    types = {v.name: v.type for v in read_model_description(str(fmus[NAME])).modelVariables}
    expected = read_csv(ROOT / "fmus" / NAME / "out.csv")
    return [k for k in expected if k != "time" and types[k] == "Real"]


def _equals_reference(out: Path, fmus) -> None:
    expected = read_csv(ROOT / "fmus" / NAME / "out.csv")
    got = np.loadtxt(out, delimiter=",", ndmin=2)
    np.testing.assert_allclose(got[:, 0], expected["time"], rtol=0, atol=1e-12)
    for j, key in enumerate(_real_outputs(fmus), start=1):
        np.testing.assert_allclose(got[:, j], expected[key], rtol=1e-9, atol=1e-12, err_msg=key)


def _host(command: list[str], tmpdir: Path | None, xdg: Path | None = None) -> str:
    """command under env -i with only PATH, TMPDIR and XDG_RUNTIME_DIR (when given)."""
    env = ["PATH=/usr/bin:/bin"]
    env += [f"TMPDIR={tmpdir}"] if tmpdir else []
    env += [f"XDG_RUNTIME_DIR={xdg}"] if xdg else []
    return " ".join(["env", "-i", *env, *(f"'{c}'" for c in command)])


def _hardened(lines: list[str], tmp_path: Path) -> subprocess.CompletedProcess:
    """The shell lines in a pid namespace whose memfds cannot be executable, and a mount
    namespace of their own."""
    script = tmp_path / "hardened.sh"
    prelude = [
        "set -e",
        f"echo 2 > {MEMFD_SYSCTL}",
        f'test "$(cat {MEMFD_SYSCTL})" = 2',
    ]
    script.write_text("\n".join([*prelude, *lines]) + "\n")
    command = ["unshare", "-m", "-p", "-f", "--mount-proc", "--propagation", "private"]
    before = MEMFD_SYSCTL.read_text()
    proc = subprocess.run(
        [*command, "sh", str(script)], capture_output=True, text=True, timeout=120
    )
    assert MEMFD_SYSCTL.read_text() == before  # the setting stayed in that namespace
    return proc


def _fresh_tmp(tmp_path: Path, read_only: bool = False) -> list[str]:
    """Shell lines putting a fresh tmpfs on /tmp (read-only if asked), the test's own folder
    (below /tmp) kept visible and writable."""
    lines = [
        f"mount --bind {tmp_path} {HOLD}",
        "mount -t tmpfs tmpfs /tmp",
        f"mkdir -p {tmp_path}",
        f"mount --bind {HOLD} {tmp_path}",
    ]
    return lines + (["mount -o remount,ro /tmp"] if read_only else [])


def _no_lock_files(*folders: Path) -> None:
    for folder in folders:
        assert not list(folder.glob("pncw-cosim-python-*.lock")), folder


def test_the_default_start_is_from_memory_and_leaves_nothing(fmus, csv_host, tmp_path):
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    args, out = _servo(fmus, tmp_path / "fmu")
    env = {"PATH": "/usr/bin:/bin", "TMPDIR": str(tmpdir)}
    proc = subprocess.run([str(csv_host), *args], env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stderr.count("runs from memory (sealed memfds): nothing of it on disk") == 1
    _equals_reference(out, fmus)
    assert list(tmpdir.iterdir()) == []  # nothing written to the host's TMPDIR


# mounts made in the namespace, then the expected start line's parts, per case
PLACES = {
    "TMPDIR": ([], ["runs from the private folder {tmpdir}/pncw-cosim-python-"]),
    "/tmp as TMPDIR is noexec": (
        ["fresh /tmp", "mount -t tmpfs -o noexec tmpfs {tmpdir}"],
        ["runs from the private folder /tmp/pncw-cosim-python-", "TMPDIR {tmpdir}: mounted noexec"],
    ),
    "/tmp as TMPDIR is missing": (
        ["fresh /tmp"],
        ["runs from the private folder /tmp/", "TMPDIR {tmpdir}/missing: missing"],
    ),
    "XDG_RUNTIME_DIR as /tmp is read-only": (
        ["read-only /tmp", "mount -t tmpfs -o noexec tmpfs {tmpdir}"],
        ["runs from the private folder {xdg}/pncw-cosim-python-", "; /tmp: read-only"],
    ),
    "the extraction folder": (
        ["read-only /tmp", "mount -t tmpfs -o noexec tmpfs {tmpdir}"],
        ["runs from the FMU's extraction folder", "do not delete it", "XDG_RUNTIME_DIR: not set"],
    ),
}


@HARDENED
@pytest.mark.parametrize("case", PLACES)
def test_without_memfd_the_next_place_that_works_serves(fmus, csv_host, tmp_path, case):
    tmpdir, xdg = tmp_path / "tmp", tmp_path / "xdg"
    tmpdir.mkdir()
    xdg.mkdir()
    args, out = _servo(fmus, tmp_path / "fmu")
    mounts, expected = PLACES[case]
    given = tmpdir / "missing" if "missing" in case else tmpdir
    keep = xdg if "XDG" in case else None
    lines = []
    for mount in mounts:
        if mount.endswith("/tmp"):
            lines += _fresh_tmp(tmp_path, read_only=mount.startswith("read-only"))
        else:
            lines.append(mount.format(tmpdir=tmpdir))
    host = shutil.copy(csv_host, tmp_path)  # the session's hosts are below the covered /tmp
    lines.append(_host([str(host), *args], given, keep))
    proc = _hardened(lines, tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    start = [line for line in proc.stderr.splitlines() if "the bundled CPython" in line]
    assert len(start) == 1, proc.stderr[-2000:]  # one line says where
    assert "not from memory: vm.memfd_noexec = 2 forbids an executable memfd" in start[0]
    for part in expected:
        assert part.format(tmpdir=tmpdir, xdg=xdg) in start[0], start[0]
    _equals_reference(out, fmus)
    for folder in (tmpdir, xdg):  # removed at exit (the tmpfs mounts are gone with the host)
        assert not list(folder.glob("pncw-cosim-python-*")), folder
    _no_lock_files(tmpdir, xdg)


@HARDENED
def test_when_no_place_works_one_refusal_names_each(fmus, csv_host, tmp_path):
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    args, _ = _servo(fmus, tmp_path / "fmu")
    host = shutil.copy(csv_host, tmp_path)
    python = tmp_path / "fmu" / "resources" / "python"
    lines = [
        *_fresh_tmp(tmp_path, read_only=True),
        f"mount -t tmpfs -o noexec tmpfs {tmpdir}",
        f"mount --bind {python} {python}",  # the binary runs, its interpreter's folder does not
        f"mount -o remount,bind,noexec {python}",
        _host([str(host), *args], tmpdir),
    ]
    proc = _hardened(lines, tmp_path)
    assert proc.returncode == 4, proc.stderr[-2000:]  # csv_host: fmi2Instantiate failed
    expected = (
        "no place can run the bundled CPython: memory: vm.memfd_noexec = 2 forbids an "
        f"executable memfd; TMPDIR {tmpdir}: mounted noexec; /tmp: read-only; XDG_RUNTIME_DIR: "
        "not set; the extraction folder: mounted noexec"
    )
    refusals = [line for line in proc.stderr.splitlines() if "no place can run" in line]
    assert len(refusals) == 1 and expected in refusals[0], proc.stderr[-2000:]


@HARDENED
def test_a_killed_hosts_folder_is_reclaimed_but_no_other_users_nor_a_link(
    fmus, csv_host, probe_host, tmp_path
):
    tmpdir, target = tmp_path / "tmp", tmp_path / "elsewhere"
    tmpdir.mkdir()
    target.mkdir()
    (target / "canary").write_text("kept")
    args, out = _servo(fmus, tmp_path / "fmu")
    variables = {v.name: v for v in read_model_description(str(fmus[NAME])).modelVariables}
    refs = [str(variables[k].valueReference) for k in ("mdot_v", "u")]
    cycles = _host([str(probe_host), "cycles", *args[:3], *refs, "100000000"], tmpdir)
    prefix = f"{tmpdir}/pncw-cosim-python-"
    lines = [
        f"{cycles} > /dev/null 2>&1 &",
        "pid=$!",
        "i=0",
        f"while ! ls -d {prefix}* > /dev/null 2>&1; do",
        "  i=$((i + 1)); [ $i -lt 600 ] || exit 9; sleep 0.05",  # started within 30 s
        "done",
        f"ls -d {prefix}* > {tmp_path / 'killed.txt'}",
        "kill -9 $pid; wait $pid || true",
        # planted beside, named after the dead pid: another user's folder, a link, a lock file
        f"mkdir {prefix}$pid-other1",
        f"readlink /proc/self/ns/pid > {prefix}$pid-other1/pncw-owner",
        f"chown -R 4242:4242 {prefix}$pid-other1",
        f"readlink /proc/self/ns/pid > {target}/pncw-owner",
        f"ln -s {target} {prefix}$pid-linked",
        f"touch {prefix}$pid.lock",
        f"echo $pid > {tmp_path / 'pid.txt'}",
        _host([str(csv_host), *args], tmpdir),
    ]
    proc = _hardened(lines, tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    _equals_reference(out, fmus)
    killed = Path((tmp_path / "killed.txt").read_text().strip())
    pid = (tmp_path / "pid.txt").read_text().strip()
    assert killed.name.startswith(f"pncw-cosim-python-{pid}-") and not killed.exists()
    other = tmpdir / f"pncw-cosim-python-{pid}-other1"
    assert (other / "pncw-owner").exists() and other.stat().st_uid == 4242  # left alone
    link = tmpdir / f"pncw-cosim-python-{pid}-linked"
    assert link.is_symlink() and (target / "canary").read_text() == "kept"  # not followed
    assert not (tmpdir / f"pncw-cosim-python-{pid}.lock").exists()  # a dead one's lock file
    shutil.rmtree(other)


def test_five_binaries_in_one_host_share_one_bundled_interpreter(fmu_dir, tmp_path):
    from pncw_cosim.master import load_scenario

    exe = _compiled(tmp_path, "rig_master.c")
    scenario = load_scenario(ROOT / "scenarios" / "active.toml", fmu_dir=fmu_dir)
    folders = {n: _extract(i.path, tmp_path / n) for n, i in scenario.instances.items()}
    binaries = {i.model_identifier for i in scenario.instances.values()}
    lines = _plan(scenario, folders, 50).splitlines()
    n, h, count = lines[0].split()
    # the fifth binary: a Trajectory player beside the rig, stepped last, wired to nothing
    player = _extract(fmu_dir / "Trajectory.fmu", tmp_path / "player")
    uri = "file://" + urllib.parse.quote(str(player / "resources"))
    guid = read_model_description(str(fmu_dir / "Trajectory.fmu")).guid
    block = [f"{player / 'binaries' / 'linux64' / 'Trajectory.so'} {uri} {guid} 1 0", "0", "0", "0"]
    lines = [f"{n} {h} {int(count) + 1}", *lines[1:-2], *block, f"{lines[-2]} {count}", lines[-1]]
    assert len(binaries | {"Trajectory"}) == 5
    plan = tmp_path / "plan.txt"
    plan.write_text("\n".join(lines) + "\n")
    env = {"PATH": "/usr/bin:/bin", "TMPDIR": str(tmp_path)}
    proc = subprocess.run(
        [str(exe), str(plan), "product"], env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert len(proc.stdout.split()) == 51
    assert proc.stderr.count("the bundled CPython") == 1, proc.stderr[-2000:]  # started once


LIBCOSIM_AT_EXIT = """
import sys
from pathlib import Path
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from pncw_cosim.master.osp import osp_from_scenario

log_output_level(CosimLogLevel.TRACE)
folder, fmu_dir = Path(sys.argv[1]), Path(sys.argv[2])
osp_from_scenario(Path(sys.argv[3]) / "scenarios" / "active.toml", fmu_dir, folder)
execution = CosimExecution.from_osp_config_file(str(folder))
assert execution.simulate_until(round(0.02 * 1e9))
print("simulated", flush=True)
# the execution is freed while the interpreter exits
"""


def test_a_python_host_freeing_its_execution_at_exit_logs_no_fatal(fmu_dir, tmp_path):
    pytest.importorskip("libcosimpy.CosimExecution")
    command = [sys.executable, "-c", LIBCOSIM_AT_EXIT, str(tmp_path), str(fmu_dir), str(ROOT)]
    proc = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=ROOT)
    report = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "simulated" in proc.stdout, report[-2000:]
    assert "Fatal" not in report and "unusable" not in report, report[-2000:]


@pytest.mark.parametrize("place", ["memory", "folder"])
def test_carried_libraries_are_loaded_into_the_namespace_first(fmus, csv_host, tmp_path, place):
    if place == "folder" and not _can_unshare():
        pytest.skip("needs root, unshare -m -p and vm.memfd_noexec (Linux 6.3)")
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    args, out = _servo(fmus, tmp_path / "fmu")
    python = tmp_path / "fmu" / "resources" / "python"
    carried = (python / "libraries.txt").read_text().split()  # as the build wrote them
    assert carried, "the build carries the libraries its interpreter needs (libz among them)"
    command = _host([str(csv_host), *args], tmpdir).replace("env -i", "env -i LD_DEBUG=files")
    if place == "memory":
        proc = subprocess.run(["sh", "-c", command], capture_output=True, text=True)
    else:
        proc = _hardened([command], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    _equals_reference(out, fmus)
    # the first object of the new namespace [1] needs the keys library, the carried ones, then
    # libpython
    loads = re.findall(r"file=(\S+) \[1\];\s+needed by (\S+) \[1\]", proc.stderr)
    anchor = loads[0][1]
    needed = list(dict.fromkeys(f for f, by in loads if by == anchor))
    assert anchor.startswith("/proc/self/fd/") and len(needed) == len(carried) + 2, loads[:8]
    if place == "folder":
        expected = [f"/{native_build.KEYS_LIBRARY}", *(f"/lib/{name}" for name in carried)]
        expected.append("/libpython3.11.so.1.0")
        assert all(path.endswith(end) for path, end in zip(needed, expected, strict=True))


FMPY_HOST = """
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

fmu = sys.argv[1]
md = read_model_description(fmu)
slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu, sys.argv[2]),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
slave.instantiate(loggingOn=True)
slave.setupExperiment(startTime=0.0)
slave.enterInitializationMode()
slave.exitInitializationMode()
slave.doStep(0.0, 1e-3)  # raises unless fmi2OK
print("stepped", flush=True)
"""


@pytest.mark.parametrize("choice", ["", "bundled", "bogus"])
def test_the_environment_variable_forces_the_bundled_interpreter(fmus, tmp_path, choice):
    env = {**os.environ, "PNCW_COSIM_PYTHON": choice}
    command = [sys.executable, "-c", FMPY_HOST, str(fmus[NAME]), str(tmp_path / "fmu")]
    proc = subprocess.run(command, env=env, capture_output=True, text=True, timeout=120)
    report = proc.stdout + proc.stderr
    if choice == "bogus":  # refused, naming the variable, its value and what is expected
        assert proc.returncode != 0, report[-2000:]
        assert "PNCW_COSIM_PYTHON = 'bogus': expected 'bundled' or unset" in report, report
        return
    assert proc.returncode == 0 and "stepped" in proc.stdout, report[-2000:]
    # a Python host: its own interpreter, unless the bundled one is asked for
    assert ("the bundled CPython" in report) == (choice == "bundled"), report[-2000:]
    # and its log line says which interpreter runs, and why
    if choice == "bundled":
        assert "chosen because PNCW_COSIM_PYTHON = bundled" in report, report[-2000:]
    else:
        assert f"runs on the host's CPython {platform.python_version()}, started" in report
