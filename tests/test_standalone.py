"""Native FMUs in a host with no Python: a bare C host, under env -i, and (as root) in a mount
namespace in which this machine's Python installations and libpython files are hidden."""

from __future__ import annotations

import glob
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import urllib.parse
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmi_host import NAMES, ROOT, assert_equals_reference
from fmpy import read_model_description

from pncw_cosim.fmu import native_build
from pncw_cosim.studies.reference_results import CASES, read_csv

HOSTS = Path(__file__).resolve().parent / "hosts"
CC = shutil.which("cc") or shutil.which("gcc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler for the test hosts")


@pytest.fixture(scope="session")
def csv_host(tmp_path_factory):
    import fmpy

    exe = tmp_path_factory.mktemp("hosts") / "csv_host"
    headers = Path(fmpy.__file__).parent / "c-code"
    command = [CC, "-O2", "-Wall", "-I", str(headers), "-o", str(exe), str(HOSTS / "csv_host.c")]
    subprocess.run([*command, "-ldl"], check=True)
    return exe


def _hidden_paths() -> list[str]:
    """Every Python installation and libpython of this machine."""
    folders = {sys.base_prefix, sys.prefix, *glob.glob("/usr/lib/python3*")}
    folders |= set(glob.glob("/usr/local/lib/python3*"))
    folders |= {p for p in (os.environ.get("PYENV_ROOT"), "/root/.pyenv") if p and Path(p).exists()}
    files = set()
    for pattern in (
        "/usr/lib/*/libpython3*",
        "/usr/lib/libpython3*",
        "/usr/local/lib/libpython3*",
        "/usr/bin/python3*",
        "/usr/local/bin/python3*",
    ):
        files |= {os.path.realpath(p) for p in glob.glob(pattern) if Path(p).is_file()}
    folders = {f for f in folders if not any(f != g and f.startswith(g + "/") for g in folders)}
    files = {f for f in files if not any(f.startswith(g + "/") for g in folders)}
    return sorted(folders), sorted(files)


def _no_python_command(command: list[str], workdir: Path) -> list[str]:
    """command under env -i (but TMPDIR), in a mount namespace hiding every Python (root only)."""
    # TMPDIR kept: the bundled CPython's private copy goes to the test's own folder
    plain = ["env", "-i", "PATH=/usr/bin:/bin", f"TMPDIR={tempfile.gettempdir()}", *command]
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        return plain
    folders, files = _hidden_paths()
    empty = workdir / "empty"
    empty.mkdir(exist_ok=True)
    lines = ["set -e"]
    lines += [f"mount --bind '{empty}' '{f}'" for f in folders]
    lines += [f"mount --bind /dev/null '{f}'" for f in files]
    lines += [
        "if command -v python3 >/dev/null; then echo 'python3 still visible' >&2; exit 97; fi"
    ]
    lines += ['exec "$@"']
    script = workdir / "hide_python.sh"
    script.write_text("\n".join(lines) + "\n")
    probe = subprocess.run(["unshare", "-m", "true"], capture_output=True)
    if probe.returncode != 0:
        return plain
    return ["unshare", "-m", "--propagation", "private", "sh", str(script), *plain]


def _extract(fmu: Path, folder: Path) -> Path:
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    return folder


def csv_host_command(csv_host: Path, folder: Path, name: str, out_csv: Path):
    """csv_host's command running the FMU extracted to folder on its reference input into
    out_csv, and the names of the outputs it records."""
    md = read_model_description(str(folder / "modelDescription.xml"))
    inputs = read_csv(ROOT / "fmus" / name / "in.csv")
    expected = read_csv(ROOT / "fmus" / name / "out.csv")
    variables = {v.name: v for v in md.modelVariables}
    in_names = [k for k in inputs if k != "time"]
    out_names = [k for k in expected if k != "time" and variables[k].type == "Real"]
    options = [
        f"{variables[k].valueReference}={v}"
        for k, v in CASES[name][0].items()
        if variables[k].type == "Integer"
    ]
    command = [
        str(csv_host),
        str(folder / "binaries" / "linux64" / f"{name}.so"),
        "file://" + urllib.parse.quote(str(folder / "resources")),
        md.guid,
        str(ROOT / "fmus" / name / "in.csv"),
        str(out_csv),
        "0.001",
        str(CASES[name][1]),
        ",".join(str(variables[k].valueReference) for k in in_names),
        ",".join(str(variables[k].valueReference) for k in out_names),
        *options,
    ]
    return command, out_names


def assert_host_output_is_the_reference(out_csv: Path, name: str, out_names) -> None:
    expected = read_csv(ROOT / "fmus" / name / "out.csv")
    got = np.loadtxt(out_csv, delimiter=",", ndmin=2)
    np.testing.assert_allclose(got[:, 0], expected["time"], rtol=0, atol=1e-12)  # host's k*h
    for j, key in enumerate(out_names, start=1):
        assert_equals_reference(name, key, got[:, j], expected[key])


@pytest.mark.parametrize("name", NAMES)
def test_a_c_host_without_python_runs_each_fmu_on_its_reference_input(
    fmus, csv_host, tmp_path, name
):
    folder = _extract(fmus[name], tmp_path / "extracted with space")  # a %20 in the URI
    out_csv = tmp_path / "out.csv"
    command, out_names = csv_host_command(csv_host, folder, name, out_csv)
    proc = subprocess.run(
        _no_python_command(command, tmp_path), capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert_host_output_is_the_reference(out_csv, name, out_names)


def test_the_namespace_hides_every_python(tmp_path):
    if os.geteuid() != 0 or subprocess.run(["unshare", "-m", "true"]).returncode != 0:
        pytest.skip("needs root and unshare -m")
    command = _no_python_command(["sh", "-c", "python3 -c 1"], tmp_path)
    assert subprocess.run(command, capture_output=True).returncode != 0
    for library in _hidden_paths()[1]:
        check = _no_python_command(["sh", "-c", f"test -s '{library}'"], tmp_path)
        assert subprocess.run(check).returncode != 0, library  # seen as empty


RUN_ON_REFERENCE = """
import json, os, sys
import numpy as np
from fmpy import simulate_fmu
from pncw_cosim.studies.reference_results import CASES, read_csv
from pathlib import Path

folder, root, out = map(Path, sys.argv[1:4])
results = {}
for name, (options, stop) in CASES.items():
    inputs = read_csv(root / "fmus" / name / "in.csv")
    signal = np.zeros(len(inputs["time"]), dtype=[(k, float) for k in inputs])
    for key, values in inputs.items():
        signal[key] = values
    run = simulate_fmu(str(folder / f"{name}.fmu"), stop_time=stop, output_interval=1e-3,
                       input=signal, start_values=dict(options))
    results[name] = {k: run[k].astype(float).tolist() for k in run.dtype.names}
out.write_text(json.dumps(results))
sys.stdout.flush()
os._exit(0)  # pythonfmu 0.7.0's binary corrupts the heap at interpreter exit (docs/fmus.md)
"""


def test_native_and_pythonfmu_runtimes_give_bit_identical_outputs(fmu_dir, tmp_path):
    from fmi_host import build
    from fmpy.validation import validate_fmu

    theirs = build(tmp_path / "pythonfmu", runtime="pythonfmu")["CylinderTank"].parent
    for name in NAMES:
        assert validate_fmu(str(theirs / f"{name}.fmu")) == [], name  # as the native ones
    results = {}
    for label, folder in (("native", fmu_dir), ("pythonfmu", theirs)):
        out = tmp_path / f"{label}.json"
        command = [sys.executable, "-c", RUN_ON_REFERENCE, str(folder), str(ROOT), str(out)]
        proc = subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=ROOT)
        assert proc.returncode == 0, proc.stderr[-2000:]
        results[label] = json.loads(out.read_text())
    for name in NAMES:
        native, other = results["native"][name], results["pythonfmu"][name]
        assert set(native) == set(other)
        for key in native:
            assert native[key] == other[key], f"{name}.{key}"


def _newest_glibc(path: Path) -> tuple[int, ...]:
    symbols = subprocess.run(["objdump", "-T", str(path)], capture_output=True, text=True).stdout
    versions = {tuple(map(int, v.split("."))) for v in re.findall(r"GLIBC_([0-9.]+)", symbols)}
    return max(versions, default=(0,))


@pytest.mark.skipif(shutil.which("objdump") is None, reason="needs objdump")
def test_the_glibc_the_binaries_need_is_the_documented_one(fmus, tmp_path):
    folder = _extract(fmus["ServoValve"], tmp_path / "fmu")
    runtime = _newest_glibc(folder / "binaries" / "linux64" / "ServoValve.so")
    keys = _newest_glibc(folder / "resources" / "python" / native_build.KEYS_LIBRARY)
    python = _newest_glibc(folder / "resources" / "python" / "libpython3.11.so.1.0")
    doc = (ROOT / "docs" / "fmus.md").read_text()
    # any Linux x86-64 of the last decade
    assert max(runtime, keys) <= (2, 17) and "glibc 2.17" in doc
    assert f"glibc {'.'.join(map(str, python))}" in doc  # the bundled libpython's, as built


def _linux64(folder: Path, model_identifier: str) -> tuple[str, str]:
    """An extracted FMU's Linux binary and resource URI, as a rig_master plan names them."""
    uri = "file://" + urllib.parse.quote(str(folder / "resources"))
    return str(folder / "binaries" / "linux64" / f"{model_identifier}.so"), uri


def _plan(scenario, folders: dict[str, Path], n: int, locate=_linux64) -> str:
    """The rig_master plan of a loaded scenario: its wiring, as the master makes it; locate:
    (extracted folder, model identifier) -> the binary and resource location in the plan."""
    names = list(scenario.instances)
    outputs = {name: [] for name in names}

    def output(instance: str, variable: str) -> int:
        if variable not in outputs[instance]:
            outputs[instance].append(variable)
        return outputs[instance].index(variable)

    inputs = {name: [] for name in names}
    feedthrough = dict.fromkeys(names, 0)
    for c in scenario.connections:
        inputs[c.target].append((c.input, names.index(c.source), output(c.source, c.output)))
        feedthrough[c.source] |= scenario.feeds_through(c.source, c.output)
    recorded = (names.index("plant"), output("plant", "P_b"))
    lines = [f"{n} {scenario.base_step!r} {len(names)}"]
    for name in names:
        inst = scenario.instances[name]
        var = inst.variables
        binary, uri = locate(folders[name], inst.model_identifier)
        params = [
            f"{var[p].value_reference} {'I' if var[p].type == 'Integer' else 'R'} {v!r}"
            for p, v in inst.parameters.items()
        ]
        lines.append(f"{binary} {uri} {inst.guid} {inst.decimation} {feedthrough[name]:d}")
        lines.append(f"{len(params)} " + " ".join(params))
        lines.append(
            f"{len(outputs[name])} " + " ".join(str(var[o].value_reference) for o in outputs[name])
        )
        wired = [f"{var[i].value_reference} {s} {k}" for i, s, k in inputs[name]]
        lines.append(f"{len(wired)} " + " ".join(wired))
    lines.append(" ".join(str(names.index(o)) for o in scenario.order))
    lines.append(f"{recorded[0]} {recorded[1]}")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("arithmetic", ["product", "sum", "nanoseconds"])
def test_a_c_master_without_python_equals_our_master_bit_for_bit(fmu_dir, tmp_path, arithmetic):
    import fmpy

    from pncw_cosim.master import load_scenario, run_scenario

    exe = tmp_path / "rig_master"
    headers = Path(fmpy.__file__).parent / "c-code"
    source = HOSTS / "rig_master.c"
    subprocess.run(
        [CC, "-O2", "-Wall", "-I", str(headers), "-o", str(exe), str(source), "-ldl"], check=True
    )
    path = ROOT / "scenarios" / "active.toml"
    ours = run_scenario(path, fmu_dir=fmu_dir, build=False)["plant.P_b"]
    scenario = load_scenario(path, fmu_dir=fmu_dir)
    folders = {n: _extract(i.path, tmp_path / n) for n, i in scenario.instances.items()}
    plan = tmp_path / "plan.txt"
    plan.write_text(_plan(scenario, folders, len(ours) - 1))
    proc = subprocess.run(
        _no_python_command([str(exe), str(plan), arithmetic], tmp_path),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    theirs = np.array([float(x) for x in proc.stdout.split()])
    assert len(theirs) == len(ours)
    np.testing.assert_array_equal(theirs, ours)  # bundled CPython and host Python alike


def test_a_host_python_opened_locally_is_found_and_used(fmus, tmp_path):
    import sysconfig

    import fmpy

    library = Path(sysconfig.get_config_var("LIBDIR") or "") / (
        sysconfig.get_config_var("INSTSONAME") or ""
    )
    if not library.is_file():
        pytest.skip("the test interpreter has no shared libpython")
    exe = tmp_path / "local_python_host"
    headers = Path(fmpy.__file__).parent / "c-code"
    source = HOSTS / "local_python_host.c"
    subprocess.run([CC, "-O2", "-I", str(headers), "-o", str(exe), str(source), "-ldl"], check=True)
    folder = _extract(fmus["ServoValve"], tmp_path / "fmu")
    uri = "file://" + urllib.parse.quote(str(folder / "resources"))
    md = read_model_description(str(fmus["ServoValve"]))
    binary = folder / "binaries" / "linux64" / "ServoValve.so"
    proc = subprocess.run(
        [str(exe), str(library), str(binary), uri, md.guid],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "doStep: 0" in proc.stdout
    assert "shared: True the host interpreter" in proc.stdout  # one interpreter, the host's
