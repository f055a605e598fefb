"""The master's compiled stepping loop (master/stepping.c) against its reference, the Python
loop: bit for bit the same results on the paper's scenarios and the drilling cycle, in both
couplings and with a multi-rate instance; the same stop, the same error at the same place;
Ctrl-C still ends the CLI with 130 and the partial results; without a compiler the Python
loop, said in one line; the build cached by digest and trusted by its SHA-256."""

from __future__ import annotations

import ctypes
import json
import math
import os
import shutil
import signal
import subprocess
import sys

import pytest
from fmi_host import ROOT

from pncw_cosim.master import (
    STOP,
    Interrupted,
    RunError,
    SetupError,
    load_scenario,
    runner,
    stepping,
)
from pncw_cosim.master.runner import run_scenario_object

SCENARIOS = ROOT / "scenarios"
pytestmark = pytest.mark.skipif(stepping.compiler() is None, reason="needs a C compiler")


def _scenario(tmp_path, name: str, coupling: str, fmu_dir, overrides=None):
    """A shipped scenario (its trajectory file beside it) with the coupling given."""
    text = (SCENARIOS / f"{name}.toml").read_text()
    assert 'coupling = "gauss-seidel"' in text
    path = tmp_path / f"{name}-{coupling}.toml"
    path.write_text(text.replace('coupling = "gauss-seidel"', f'coupling = "{coupling}"'))
    shutil.copy(SCENARIOS / "cnc_cycle.csv", tmp_path)
    return load_scenario(path, fmu_dir=fmu_dir, overrides=overrides)


@pytest.fixture
def chunks(monkeypatch):
    """The number of chunks the compiled loop stepped (so a test knows it ran)."""
    count = [0]
    run = stepping.CompiledLoop.run

    def counted(self, end):
        count[0] += 1
        return run(self, end)

    monkeypatch.setattr(stepping.CompiledLoop, "run", counted)
    return count


def _both(scenario, stop=None, **kw):
    """(Python loop's, compiled loop's) result or the exception each ended with."""
    stop = stop or scenario.stop_time or 2.42
    out = []
    for loop in ("python", "compiled"):
        try:
            out.append(run_scenario_object(scenario, stop, loop=loop, **kw))
        except RunError as exc:
            out.append(exc)
        finally:
            STOP.signal = None  # a stop asked for in the first run is not the second's
    return out


def _assert_same_error(a: RunError, b: RunError) -> None:
    """The same error: class, instance, time, call and status, the FMU's log messages (but
    the instantiation's, whose wording depends on the FMUs' first start in this process)."""
    assert type(a) is type(b) and (a.instance, a.time, a.what) == (b.instance, b.time, b.what)
    assert str(a).partition(" FMU log:")[0] == str(b).partition(" FMU log:")[0]
    started = "[OK] fmi2Instantiate:"
    assert [m for m in a.messages if not m.startswith(started)] == [
        m for m in b.messages if not m.startswith(started)
    ]
    _assert_identical(a.result, b.result)


def _assert_identical(a, b):
    assert list(a.columns) == list(b.columns) and a.t.tobytes() == b.t.tobytes()
    for name in a.columns:  # bytes: NaN rows (a failed run's) compare too
        assert a.columns[name].tobytes() == b.columns[name].tobytes(), name


CASES = [
    ("active", "gauss-seidel"),
    ("active", "jacobi"),
    ("conventional", "gauss-seidel"),
    ("cnc_cycle", "gauss-seidel"),
    ("cnc_cycle", "jacobi"),
]


@pytest.mark.parametrize("name,coupling", CASES)
def test_the_compiled_loop_gives_the_python_loops_results_bit_for_bit(
    fmu_dir, tmp_path, chunks, name, coupling
):
    scenario = _scenario(tmp_path, name, coupling, fmu_dir)
    if name != "conventional":  # the controller steps every 10th macro step
        assert scenario.instances["ctrl"].decimation == 10
    python, compiled = _both(scenario)
    assert python.complete and compiled.complete and chunks[0] >= 2
    _assert_identical(python, compiled)
    assert python.parameters == compiled.parameters


def test_a_stop_request_stops_both_loops_at_the_same_macro_step(fmu_dir, tmp_path, chunks):
    scenario = _scenario(tmp_path, "active", "gauss-seidel", fmu_dir)

    def progress(k: int, n: int) -> None:
        if k >= 700:
            STOP.signal = signal.SIGINT  # what the CLI's handler does

    python, compiled = _both(scenario, progress=progress)
    assert isinstance(python, Interrupted) and isinstance(compiled, Interrupted)
    _assert_same_error(python, compiled)
    assert compiled.time == pytest.approx(0.701) and "interrupted by SIGINT" in str(compiled)
    assert chunks[0] == 9  # to Python at each progress call (k = 1, 101 ... 701), then stopped
    assert not compiled.result.complete and len(compiled.result.t) == 702


def test_a_failing_fmu_gives_the_same_error_in_both_loops(fmu_dir, tmp_path, chunks):
    overrides = {"valve.k_v": 5e-3}  # the plant refuses the valve's mass flow mid-run
    scenario = _scenario(tmp_path, "active", "gauss-seidel", fmu_dir, overrides)
    python, compiled = _both(scenario)
    assert type(compiled) is RunError and chunks[0] >= 1
    _assert_same_error(python, compiled)
    assert compiled.instance == "plant" and "input 'mdot_v'" in str(compiled)


def test_an_unknown_loop_is_refused_in_one_line(fmu_dir, tmp_path, monkeypatch):
    scenario = _scenario(tmp_path, "conventional", "gauss-seidel", fmu_dir)
    monkeypatch.setenv(stepping.VARIABLE, "fortran")
    with pytest.raises(SetupError) as info:
        run_scenario_object(scenario, 0.01)
    assert f"{stepping.VARIABLE} = 'fortran': expected one of compiled, python" in str(info.value)


@pytest.fixture
def own_cache(tmp_path, monkeypatch):
    """A fresh cache folder; the library looked up again before and after the test."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    stepping.library.cache_clear()
    yield tmp_path / "cache" / "pncw-cosim" / "master"
    stepping.library.cache_clear()


def test_without_a_compiler_the_python_loop_runs_and_says_so_once(
    fmu_dir, tmp_path, own_cache, monkeypatch, capfd, chunks
):
    monkeypatch.setattr(stepping, "compiler", lambda: None)
    scenario = _scenario(tmp_path, "conventional", "gauss-seidel", fmu_dir)
    first = run_scenario_object(scenario, 0.2)
    second = run_scenario_object(scenario, 0.2)
    lines = capfd.readouterr().err.splitlines()
    assert lines == [
        "pncw-cosim: no compiled stepping loop (no C compiler (cc or gcc) found): "
        "stepping in Python"
    ]
    assert chunks[0] == 0 and first.complete
    _assert_identical(first, second)


def test_the_built_loop_is_cached_by_digest_and_trusted_by_its_hash(own_cache, monkeypatch):
    assert stepping.library() is not None
    built = own_cache / f"stepping-{stepping.digest()}.so"
    assert built.is_file() and json.loads((own_cache / ".pncw-cosim-manifest.json").read_text())
    stepping.library.cache_clear()
    compiler = stepping.compiler
    monkeypatch.setattr(stepping, "compiler", lambda: None)
    assert stepping.library() is not None  # another process: loaded, not compiled
    built.unlink()  # (never written over in place: this process has it mapped)
    built.write_bytes(b"not the library this tool wrote")
    stepping.library.cache_clear()
    monkeypatch.setattr(stepping, "compiler", compiler)  # a file not as written: rebuilt
    assert stepping.library() is not None and built.stat().st_size > 1000


def test_ctrl_c_in_the_compiled_loop_exits_130_with_the_partial_results(fmu_dir, tmp_path):
    out = tmp_path / "run"
    args = ["run", str(SCENARIOS / "active.toml"), "--out", str(out), "--fmu-dir", str(fmu_dir)]
    args += ["--set", "motion.v_max=0.01", "--no-plots"]  # about 40 s of simulated time
    proc = subprocess.Popen(
        [sys.executable, "-m", "pncw_cosim", *args],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
        start_new_session=True,
        env={**os.environ, stepping.VARIABLE: "compiled"},
    )
    first = proc.stderr.readline()
    assert first.startswith("t = "), first  # stepping (no line about a missing loop)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the whole group
    rest = proc.stderr.read()
    assert proc.wait(timeout=120) == 130
    lines = [ln for ln in rest.splitlines() if not ln.startswith("t = ")]
    assert len(lines) == 1 and "interrupted by SIGINT" in lines[0], rest
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and "interrupted by SIGINT" in summary["reason"]
    rows = (out / "results.csv").read_text().splitlines()[1:]
    assert len(rows) > 1 and float(rows[-1].split(",")[0]) < 40.0


class Fault:
    """Makes the nth call of one FMI function on one instance (the instances numbered as
    they are first called: the scenario's order) return status, or, status "nan", makes
    fmi2GetReal's first value NaN there: the FMU's function wrapped in a C callback, so
    that both loops call it (the compiled one through its address)."""

    def __init__(self, call: str, instance: int, nth: int, status):
        self.call, self.instance, self.nth, self.status = call, instance, nth, status
        self.callbacks: list = []

    def reset(self) -> None:
        self.seen: list[int] = []  # components, in the order first called
        self.count = 0

    def prototype(self, original):
        def prototype(dll, name, argtypes):
            function = original(dll, name, argtypes)
            return function if name != self.call else self._wrapped(function, argtypes)

        return prototype

    def _wrapped(self, function, argtypes):
        def call(*args):
            status = function(*args)
            if args[0] not in self.seen:
                self.seen.append(args[0])
            if self.seen.index(args[0]) == self.instance:
                self.count += 1
                if self.count == self.nth:
                    if self.status != "nan":
                        return self.status
                    args[3][0] = math.nan
            return status

        callback = ctypes.CFUNCTYPE(ctypes.c_int, *argtypes)(call)
        self.callbacks.append(callback)  # alive as long as the run
        return callback


FAULTS = [  # coupling, call, instance (0 valve, 1 ctrl, 2 drive, 3 plant), nth, status
    ("gauss-seidel", "fmi2DoStep", 3, 40, 3),
    ("gauss-seidel", "fmi2SetReal", 0, 25, 4),
    ("gauss-seidel", "fmi2GetReal", 1, 9, "nan"),
    ("gauss-seidel", "fmi2DoStep", 2, 30, 1),  # a Warning: the run goes on
    ("jacobi", "fmi2GetReal", 1, 9, "nan"),  # the controller's outputs held for 10 steps
    ("jacobi", "fmi2DoStep", 2, 70, 7),  # no status of the standard
    ("jacobi", "fmi2GetReal", 3, 50, 2),
]


@pytest.mark.parametrize("coupling,call,instance,nth,status", FAULTS)
def test_a_failing_call_stops_both_loops_at_the_same_place_with_the_same_error(
    fmu_dir, tmp_path, monkeypatch, chunks, coupling, call, instance, nth, status
):
    fault = Fault(call, instance, nth, status)
    monkeypatch.setattr(runner, "_prototype", fault.prototype(runner._prototype))
    scenario = _scenario(tmp_path, "active", coupling, fmu_dir)
    results = []
    for loop in ("python", "compiled"):
        fault.reset()
        try:
            results.append(run_scenario_object(scenario, 0.3, loop=loop))
        except RunError as exc:
            results.append(exc)
        assert fault.count >= nth  # the fault was reached in this loop
    python, compiled = results
    assert chunks[0] >= 1 and type(python) is type(compiled)
    if status == 1:
        assert compiled.complete
        _assert_identical(python, compiled)
        return
    assert type(compiled) is RunError and compiled.time > 0
    assert compiled.instance == scenario.order[instance]
    _assert_same_error(python, compiled)
    expected = "non-finite output" if status == "nan" else f"{call} returned fmi2"
    assert expected in str(compiled)
