"""The FMUs' win64 binaries in Windows hosts, under wine: a bare C host and a C master
cross-compiled for win64 give out.csv and the Linux binaries' outputs bit for bit, from any
folder; the two-platform archives validate. Skipped where wine, mingw-w64 or the FMUs' win64
binaries are absent (tests/win64.py)."""

# ruff: noqa: F811  (csv_host: test_standalone's fixture, imported)
from __future__ import annotations

import subprocess
from pathlib import Path, PureWindowsPath

import numpy as np
import pytest
from fmi_host import NAMES, ROOT
from test_standalone import CC, _plan, csv_host, csv_host_command  # noqa: F401  (a fixture)
from win64 import MINGW, carries_win64, extract, win64_binary, windows_path

from pncw_cosim.studies.reference_results import read_csv


def run_csv_host(wine, exe: Path, folder: Path, name: str, out_csv: Path):
    """The win64 csv_host on the FMU extracted to folder, on its reference input, under wine,
    given the resources folder's Windows path (it makes the file:///Z:/... URI of it, as
    pathlib's as_uri does). Returns the process and the names of the outputs recorded."""
    command, out_names = csv_host_command(exe, folder, name, out_csv)  # the Linux host's
    command[1] = windows_path(win64_binary(folder))
    command[2] = windows_path(folder / "resources")
    command[4], command[5] = windows_path(Path(command[4])), windows_path(out_csv)
    return wine.run(command), out_names


#: the outputs of the win64 binaries that differ from out.csv (and from the Linux binaries') in
#: their last bits, with the relative bound they hold. CPython's math and ** call the C library:
#: glibc's on Linux, ucrtbase's on Windows (wine 8.0's here), whose pow, exp, tanh and sin
#: differ from glibc's by an ulp at some arguments (pow at about 1 in 1000). Measured: one
#: sample of 601 of CylinderTank's mdot_t, 1.2e-14 relative; every other output bit for bit.
LAST_BITS = {("CylinderTank", "mdot_t"): 1e-12}


def assert_equals_out_csv(name: str, got: dict, expected: dict | None = None) -> None:
    """Outputs recorded on the reference input (name -> values, time among them: the host's
    k*h) against out.csv (or expected): bit for bit, but for the places LAST_BITS lists."""
    expected = expected or read_csv(ROOT / "fmus" / name / "out.csv")
    np.testing.assert_allclose(got["time"], expected["time"], rtol=0, atol=1e-12)
    for key, values in got.items():
        if key == "time":
            continue
        bound = LAST_BITS.get((name, key))
        if bound is None:
            np.testing.assert_array_equal(values, expected[key], err_msg=f"{name}.{key}")
        else:
            scale = bound * np.abs(expected[key]).max()
            np.testing.assert_allclose(values, expected[key], rtol=0, atol=scale)


def recorded(out_csv: Path, out_names) -> dict:
    """csv_host's recording: name -> values."""
    table = np.loadtxt(out_csv, delimiter=",", ndmin=2)
    return dict(zip(["time", *out_names], table.T, strict=True))


@pytest.mark.parametrize("name", NAMES)
def test_a_win64_c_host_gives_out_csv_and_the_linux_binary_s_bytes(
    fmus, wine, win64_hosts, csv_host, tmp_path, name
):
    folder = extract(fmus[name], tmp_path / "fmu")
    windows_out = tmp_path / "win64.csv"
    proc, out_names = run_csv_host(wine, win64_hosts["csv_host"], folder, name, windows_out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert_equals_out_csv(name, recorded(windows_out, out_names))
    linux_out = tmp_path / "linux64.csv"
    command, _ = csv_host_command(csv_host, folder, name, linux_out)
    linux = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert linux.returncode == 0, linux.stderr[-3000:]
    assert_equals_out_csv(name, recorded(windows_out, out_names), recorded(linux_out, out_names))
    if not any(n == name for n, _ in LAST_BITS):
        assert windows_out.read_bytes() == linux_out.read_bytes()  # every value, 17 digits


def test_an_fmu_in_a_folder_with_spaces_and_non_ascii_characters(fmus, wine, win64_hosts, tmp_path):
    folder = extract(fmus["ServoValve"], tmp_path / "Modelle mit Leerzeichen" / "Ventil ü ñ 数据")
    out_csv = folder.parent / "Ergebnis ø.csv"
    proc, out_names = run_csv_host(wine, win64_hosts["csv_host"], folder, "ServoValve", out_csv)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert_equals_out_csv("ServoValve", recorded(out_csv, out_names))


def _win64(folder: Path, model_identifier: str) -> tuple[str, str]:
    """An extracted FMU's win64 binary and resources folder, as wine's programs name them."""
    dll = folder / "binaries" / "win64" / f"{model_identifier}.dll"
    return windows_path(dll), windows_path(folder / "resources")


def test_the_rig_stepped_by_a_win64_c_master_equals_our_master_bit_for_bit(
    fmu_dir, wine, win64_hosts, tmp_path
):
    from pncw_cosim.master import load_scenario, run_scenario

    path = ROOT / "scenarios" / "active.toml"
    scenario = load_scenario(path, fmu_dir=fmu_dir)
    folders = {n: extract(i.path, tmp_path / n) for n, i in scenario.instances.items()}
    for folder in folders.values():
        win64_binary(folder)  # or skip
    ours = run_scenario(path, fmu_dir=fmu_dir, build=False)["plant.P_b"]
    plan = tmp_path / "plan.txt"
    plan.write_text(_plan(scenario, folders, len(ours) - 1, locate=_win64))
    proc = wine.run([win64_hosts["rig_master"], windows_path(plan)], timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    theirs = np.array([float(x) for x in proc.stdout.split()])
    assert len(theirs) == len(ours)
    np.testing.assert_array_equal(theirs, ours)


@pytest.mark.parametrize("name", NAMES)
def test_the_two_platform_archives_validate(fmus, name):
    from fmpy import supported_platforms
    from fmpy.validation import validate_fmu

    if not carries_win64(fmus[name]):
        pytest.skip("the FMUs carry no binaries/win64 (the build says why)")
    assert validate_fmu(str(fmus[name])) == []
    assert {"linux64", "win64"} <= set(supported_platforms(str(fmus[name])))


# --- the win64 host itself, on a stand-in library (not an FMU: the host's own check) ----------

STAND_IN = r"""
#include <stdlib.h>
#include "fmi2Functions.h"
typedef struct { double x, t; } S;
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String uri,
                              const fmi2CallbackFunctions *f, fmi2Boolean v, fmi2Boolean l) {
    f->logger(NULL, name, fmi2OK, "uri", "%s", uri);
    return calloc(1, sizeof(S));
}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean a, fmi2Real b, fmi2Real t0,
                               fmi2Boolean d, fmi2Real e) { ((S *)c)->t = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference r[], size_t n,
                       const fmi2Real v[]) { ((S *)c)->x = v[0]; return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference r[], size_t n, fmi2Real v[]) {
    v[0] = ((S *)c)->x / 3.0 + ((S *)c)->t; return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference r[], size_t n,
                          const fmi2Integer v[]) { return fmi2OK; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean b) {
    ((S *)c)->t = t + h; return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
void fmi2FreeInstance(fmi2Component c) { free(c); }
"""


def test_the_win64_host_loads_by_utf8_paths_and_writes_what_the_linux_host_writes(
    wine, win64_hosts, csv_host, tmp_path
):
    import fmpy

    headers = ["-I", str(Path(fmpy.__file__).parent / "c-code")]
    folder = tmp_path / "Bibliothek ü 数据"
    folder.mkdir()
    (tmp_path / "stand_in.c").write_text(STAND_IN)
    subprocess.run(
        [MINGW, "-shared", *headers, "-o", folder / "s.dll", tmp_path / "stand_in.c"], check=True
    )
    subprocess.run(
        [CC, "-shared", "-fPIC", *headers, "-o", folder / "s.so", tmp_path / "stand_in.c"],
        check=True,
    )
    rows = "".join(f"{k * 1e-3!r},{k / 7!r}\n" for k in range(50))
    (folder / "in.csv").write_text("time,x\n" + rows)
    common = ["{guid}", "in.csv", "out.csv", "0.001", "0.049", "0", "1"]

    def arguments(binary: Path, to_path) -> list[str]:
        names = {"in.csv": folder / "in.csv", "out.csv": tmp_path / f"{binary.suffix}.csv"}
        return [to_path(binary), to_path(folder / "resources")] + [
            to_path(names[a]) if a in names else a for a in common
        ]

    windows = wine.run([win64_hosts["csv_host"], *arguments(folder / "s.dll", windows_path)])
    assert windows.returncode == 0, windows.stderr[-2000:]
    linux = subprocess.run([csv_host, *arguments(folder / "s.so", str)], capture_output=True)
    assert linux.returncode == 0, linux.stderr[-2000:]
    assert (tmp_path / ".dll.csv").read_bytes() == (tmp_path / ".so.csv").read_bytes()
    uri = PureWindowsPath(windows_path(folder / "resources")).as_uri()  # file:///Z:/.../%C3%BC
    assert f"[csv_host 0 uri] {uri}" in windows.stderr
