"""The win64 binaries never crash their Windows host: the error paths of test_no_crash.py
probed from the win64 probe_host under wine, each in a process of its own (a crash is an
exit status; wine prints the backtrace). The host has no Python: the carried CPython serves."""

from __future__ import annotations

import re
from pathlib import Path

from fmpy import read_model_description
from win64 import extract, win64_binary, windows_path

CYCLES = 200


def _unpacked(fmu, folder) -> list[str]:
    """BINARY RESOURCES GUID of an FMU extracted to folder, as the Windows host is given them
    (the resources folder's path: the host makes the file:///Z:/... URI)."""
    extract(fmu, folder)
    md = read_model_description(str(fmu))
    return [windows_path(win64_binary(folder)), windows_path(folder / "resources"), md.guid]


def _refs(fmu, output: str, input_: str) -> list[str]:
    variables = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    return [str(variables[output].valueReference), str(variables[input_].valueReference)]


def _probe(wine, win64_hosts, probe: str, args: list[str]):
    return wine.run([win64_hosts["probe_host"], probe, *args], timeout=300)


def _passed(proc) -> None:
    report = proc.stdout + proc.stderr[-2000:]
    assert proc.returncode == 0, f"exit {proc.returncode}\n{report}"
    assert "FAILED" not in proc.stdout, report


def test_unknown_references_twice_then_a_step_and_a_freed_component(
    fmus, wine, win64_hosts, tmp_path
):
    # one FMU: these paths are the runtime's C, the same in every FMU (test_win64.py runs each)
    args = _unpacked(fmus["CylinderTank"], tmp_path / "fmu")
    proc = _probe(wine, win64_hosts, "unknown-refs", args)
    _passed(proc)
    assert "value reference 999999 does not exist" in proc.stderr
    assert "a freed component -> fmi2Error: ok" in proc.stdout


def _private_folder(log: str) -> Path:
    """The Linux path of the folder the carried CPython ran from, as the runtime logged it."""
    found = re.search(r"runs from the private folder (Z:\\\S+)", log)
    assert found, log[-2000:]
    return Path("/", *found.group(1)[3:].split("\\"))


def test_exit_with_two_instances_alive_and_the_next_process_reclaims_its_copy(
    fmus, wine, win64_hosts, tmp_path
):
    fmu = fmus["CylinderTank"]
    args = _unpacked(fmu, tmp_path / "fmu") + _refs(fmu, "P_b", "F_m")
    temp = tmp_path / "temp"  # the processes' %TEMP%: this test's own
    temp.mkdir()
    first = wine.run_with_temp(temp, [win64_hosts["probe_host"], "alive-at-exit", *args])
    _passed(first)
    assert "both step: ok" in first.stdout
    copy = _private_folder(first.stderr)  # its CPython copied there, left at its exit
    assert copy.parent == temp and (copy / "python313.dll").is_file()
    second = wine.run_with_temp(temp, [win64_hosts["probe_host"], "alive-at-exit", *args])
    _passed(second)
    assert not copy.exists()  # reclaimed by a later start, the first process having ended
    assert [p.name for p in temp.iterdir()] == [_private_folder(second.stderr).name]


def test_foreign_truncated_and_garbage_states_are_refused(fmus, wine, win64_hosts, tmp_path):
    plant = fmus["CylinderTank"]
    args = _unpacked(plant, tmp_path / "plant") + _refs(plant, "P_b", "F_m")
    args += _unpacked(fmus["ServoValve"], tmp_path / "valve")
    proc = _probe(wine, win64_hosts, "states", args)
    _passed(proc)
    assert "belongs to another FMU" in proc.stderr and "not a serialized" in proc.stderr
    assert "the restored run repeats exactly: ok" in proc.stdout


def test_two_threads_on_two_instances(fmus, wine, win64_hosts, tmp_path):
    fmu = fmus["CylinderTank"]
    args = _unpacked(fmu, tmp_path / "fmu") + _refs(fmu, "P_b", "F_m")
    proc = _probe(wine, win64_hosts, "threads", args)
    _passed(proc)
    assert "give the single-thread result: ok" in proc.stdout


def test_instantiate_free_cycles_keep_the_memory(fmus, wine, win64_hosts, tmp_path):
    fmu = fmus["ServoValve"]
    args = _unpacked(fmu, tmp_path / "fmu") + _refs(fmu, "mdot_v", "u")
    proc = _probe(wine, win64_hosts, "cycles", [*args, str(CYCLES)])
    _passed(proc)
    values = dict(line.split(": ") for line in proc.stdout.splitlines() if ": " in line)
    assert int(values["cycles"]) == CYCLES and int(values["resident_kb_before"]) > 0
    # the second half's: the working set settles over the first hundred cycles under wine
    # (about 300 kB once); a leaked instance would be tens of kB a cycle
    growth = (int(values["resident_kb_after"]) - int(values["resident_kb_middle"])) * 1024
    assert growth / (CYCLES / 2) < 2048, f"{growth} bytes over the last {CYCLES // 2} cycles"
