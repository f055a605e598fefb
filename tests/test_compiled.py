"""The physics compiled from its own source (pncw_cosim/fmu/compiled.py): the native FMUs carry
Cython-compiled modules beside the interpreted ones and load them only on the interpreter they
were built for (fmu/compiled_choice.py). Compiled and interpreted give bit-identical results on
every FMU's reference input and on the paper's runs (here both methods at 0.5 m/s; all ten were
compared once, at the cost of a minute); an FMU whose compiled modules do not suit its
interpreter runs interpreted and says so; a build without Cython says so in one line.

Each variant (the session's FMUs, which carry the compiled modules, and copies of them without,
or with a tampered ABI tag) runs in a subprocess of its own (tests/compiled_runner.py): the
copies share their private package's name with the originals."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmi_host import NAMES, ROOT
from test_standalone import csv_host, csv_host_command  # noqa: F401  (csv_host: a fixture)

from pncw_cosim.fmu import compiled
from pncw_cosim.fmu.compiled_choice import INFO
from pncw_cosim.params import SETTING_VELOCITIES

pytestmark = pytest.mark.skipif(
    compiled.unavailable() is not None, reason=f"compiled physics: {compiled.unavailable()}"
)
RUNNER = Path(__file__).resolve().parent / "compiled_runner.py"
#: of the paper's ten runs, both methods at the calibration velocity: the active rig runs every
#: compiled module (the plant's, the valve's, the controller's and the drive's), the conventional
#: one the plant's and the drive's
PAPER_RUNS = [f"{method}:{max(SETTING_VELOCITIES)}" for method in ("conventional", "active")]
PYTHON_312 = Path(os.environ.get("PYENV_ROOT") or "/root/.pyenv") / "versions/3.12.1/bin/python3"


def run(mode: str, folder: Path, *names: str) -> dict:
    """The runner's JSON for FMUs in folder (a subprocess: its own private packages)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    command = [sys.executable, str(RUNNER), mode, str(folder), *names]
    proc = subprocess.run(command, capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout)


def copy_fmu(fmu: Path, dest: Path, change) -> Path:
    """A copy of fmu in dest with each entry's bytes passed through change(name, data) (None:
    left out)."""
    dest.mkdir(parents=True, exist_ok=True)
    target = dest / fmu.name
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(target, "w") as copy:
        for info in source.infolist():
            data = change(info.filename, source.read(info))
            if data is not None:
                copy.writestr(info, data)
    return target


def without_compiled(name: str, data: bytes) -> bytes | None:
    return None if "/compiled/" in name else data


def physics_line(messages: list[str]) -> str:
    lines = [m for m in messages if "physics" in m]
    assert len(lines) == 1, messages
    return lines[0]


@pytest.fixture(scope="module")
def variants(fmus, tmp_path_factory) -> dict[str, Path]:
    """The session's FMU folder (compiled) and a folder of the same FMUs without them."""
    folder = next(iter(fmus.values())).parent
    for fmu in fmus.values():
        with zipfile.ZipFile(fmu) as archive:
            assert any(n.endswith(INFO) for n in archive.namelist()), f"{fmu.name}: no {INFO}"
    plain = tmp_path_factory.mktemp("interpreted")
    for fmu in fmus.values():
        copy_fmu(fmu, plain, without_compiled)
    return {"compiled": folder, "interpreted": plain}


@pytest.fixture(scope="module")
def references(variants) -> dict[str, dict]:
    return {kind: run("reference", folder, *NAMES) for kind, folder in variants.items()}


@pytest.mark.parametrize("name", NAMES)
def test_compiled_physics_is_bit_identical_on_the_reference_input(references, name):
    fast, plain = references["compiled"][name], references["interpreted"][name]
    assert f"runs its compiled physics ({len(compiled.modules())} modules" in physics_line(
        fast["messages"]
    )
    assert "runs its interpreted physics: the FMU carries no compiled modules" in physics_line(
        plain["messages"]
    )
    assert fast["outputs"].keys() == plain["outputs"].keys()
    for key, values in plain["outputs"].items():
        assert fast["outputs"][key] == values, f"{name}.{key}"


def test_compiled_physics_is_bit_identical_on_the_paper_runs(variants):
    fast, plain = (run("paper", variants[k], *PAPER_RUNS) for k in ("compiled", "interpreted"))
    assert sorted(fast) == sorted(plain) == sorted(PAPER_RUNS)
    for label, signals in plain.items():
        assert len(signals["plant.P_b"]) > 2000  # the whole run was recorded
        for key, values in signals.items():
            assert fast[label][key] == values, f"{label}: {key}"


def test_compiled_modules_for_another_interpreter_are_not_loaded_and_the_fmu_says_so(
    fmus, references, tmp_path
):
    def other_abi(name: str, data: bytes) -> bytes:
        return data.replace(b"cpython-311", b"cpython-312") if name.endswith(INFO) else data

    copy_fmu(fmus["CylinderTank"], tmp_path, other_abi)
    found = run("reference", tmp_path, "CylinderTank")["CylinderTank"]
    assert physics_line(found["messages"]).endswith(
        "runs its interpreted physics: its compiled modules are for cpython-312-x86_64-linux-gnu,"
        " this interpreter is cpython-311-x86_64-linux-gnu"
    )
    assert found["outputs"] == references["interpreted"]["CylinderTank"]["outputs"]


@pytest.mark.skipif(not PYTHON_312.is_file(), reason="no pyenv CPython 3.12")
def test_a_python_3_12_refuses_the_compiled_modules(fmus, tmp_path):
    with zipfile.ZipFile(fmus["CylinderTank"]) as archive:
        archive.extractall(tmp_path)
    private = next((tmp_path / "resources").glob("pncw_cosim_*/"))
    probe = (
        "import importlib.util, sys; from pathlib import Path\n"
        "spec = importlib.util.spec_from_file_location('choice', sys.argv[1])\n"
        "choice = importlib.util.module_from_spec(spec); spec.loader.exec_module(choice)\n"
        "print(choice._mismatch(Path(sys.argv[2])))\n"
    )
    command = [str(PYTHON_312), "-I", "-c", probe, str(private / "fmu/compiled_choice.py")]
    proc = subprocess.run([*command, str(private)], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == (
        "its compiled modules are for cpython-311-x86_64-linux-gnu, this interpreter is "
        "cpython-312-x86_64-linux-gnu"
    )


def test_the_carried_modules_name_the_fmu_s_private_package():
    private = "pncw_cosim_0123456789ab"
    entries = compiled.carried(private)
    modules = {n: d for n, d in entries.items() if n.endswith(compiled.SUFFIX)}
    assert sorted(n.split(".")[0].rsplit("/", 1)[-1] for n in modules) == sorted(compiled.modules())
    for name, data in modules.items():
        assert compiled.PLACEHOLDER.encode() not in data, name
        assert f"{private}.physics.".encode() in data, name
    info = json.loads(entries[f"resources/{private}/{INFO}"])
    assert info["abi"] == "cpython-311-x86_64-linux-gnu" and info["modules"] == list(
        compiled.modules()
    )


def test_a_build_without_cython_carries_the_interpreted_physics_and_says_so_once(tmp_path):
    script = (
        "import sys; sys.modules['Cython'] = None\n"
        "from pncw_cosim.fmu.build import main\n"
        "sys.exit(main(['--dest', sys.argv[1], 'Trajectory']))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    command = [sys.executable, "-c", script, str(tmp_path)]
    proc = subprocess.run(command, capture_output=True, text=True, env=env, check=True)
    said = [line for line in proc.stdout.splitlines() if "Cython" in line]
    assert said == ["no Cython (pip install cython): the FMUs carry their interpreted physics only"]
    with zipfile.ZipFile(tmp_path / "Trajectory.fmu") as archive:
        assert not [n for n in archive.namelist() if "/compiled/" in n]


def test_the_bundled_interpreter_runs_the_compiled_plant_bit_identically(
    variants,
    csv_host,  # noqa: F811
    tmp_path,
):
    """A C host without Python: the FMU's own CPython 3.11 loads the compiled modules (strace
    shows them opened) and gives the interpreted physics' results bit for bit."""
    written = {}
    for kind, folder in variants.items():
        extracted = tmp_path / kind
        with zipfile.ZipFile(folder / "CylinderTank.fmu") as archive:
            archive.extractall(extracted)
        out_csv = tmp_path / f"{kind}.csv"
        command, _ = csv_host_command(csv_host, extracted, "CylinderTank", out_csv)
        env = {"PATH": "/usr/bin:/bin", "TMPDIR": str(tmp_path)}
        subprocess.run(command, check=True, capture_output=True, env=env)
        written[kind] = out_csv.read_bytes()
    assert written["compiled"] == written["interpreted"]
    assert written["compiled"].count(b"\n") == 601


FUNCTIONS = """
import math, random, struct, sys
sys.path.insert(0, sys.argv[2])
from compiled_physics import PRIVATE, compiled_library
from pathlib import Path
print(compiled_library(Path(sys.argv[1])))
from importlib import import_module
def results(package):
    fuzzy = import_module(package + ".physics.fuzzy").FuzzyInference()
    quantise = import_module(package + ".physics.controller").quantise
    rng = random.Random(1)
    edges = [k / 6.0 for k in range(-7, 8)]  # the labels' peaks, feet and outside
    args = [(rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5)) for _ in range(20000)]
    args += [(a, b) for a in edges for b in edges]
    values = [fuzzy(e, de) for e, de in args]
    values += [quantise(x, 1.0) for x in (0.5, 1.5, 2.5, -0.5, -2.5, 1e300, -0.4)]
    failures = []
    for x in (math.inf, math.nan):
        try:
            quantise(x, 1.0)
        except (OverflowError, ValueError) as error:
            failures.append(type(error).__name__)
    return struct.pack(f"{len(values)}d", *values).hex(), failures
compiled, interpreted = results(PRIVATE), results("pncw_cosim")
print(compiled == interpreted, interpreted[1])
"""


def test_the_compiled_fuzzy_inference_and_quantiser_are_the_interpreted_ones(tmp_path):
    """Bit for bit over 20 000 random inputs and the labels' corners; quantise keeps Python's
    round (half to even; OverflowError and ValueError for inf and nan)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    command = [sys.executable, "-c", FUNCTIONS, str(tmp_path), str(ROOT / "benchmarks")]
    proc = subprocess.run(command, capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    loaded, compared = proc.stdout.splitlines()
    assert loaded.startswith(f"runs its compiled physics ({len(compiled.modules())} modules")
    assert compared == "True ['OverflowError', 'ValueError']"


@pytest.mark.parametrize("damage", ["truncated", "deleted", "a link"])
def test_a_damaged_compiled_physics_cache_is_compiled_again(damage, tmp_path, monkeypatch):
    """The build's cache of compiled modules: a truncated or missing module, or a link in
    place of the folder, is set aside (never followed) and compiled again into place. In a
    cache of the test's own, with one module (geometry: it cimports no other) to compile."""
    if compiled.unavailable() is not None:
        pytest.skip(f"no compiled physics here: {compiled.unavailable()}")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(compiled, "modules", lambda: ("geometry",))
    fresh = compiled.compiled_modules()
    folder = compiled.cache_folder("compiled") / compiled.digest()[:24]
    module = folder / f"{compiled.modules()[0]}{compiled.SUFFIX}"
    elsewhere = tmp_path / "elsewhere"
    if damage == "truncated":
        module.write_bytes(module.read_bytes()[:100])
    elif damage == "deleted":
        module.unlink()
    else:
        folder.rename(elsewhere)
        module = elsewhere / module.name
        module.write_bytes(b"not a module")
        folder.symlink_to(elsewhere)
    assert compiled.compiled_modules() == fresh
    assert folder.is_dir() and not folder.is_symlink()
    if damage == "a link":
        assert module.read_bytes() == b"not a module"  # what the link pointed to: left alone
