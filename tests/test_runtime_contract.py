"""The native runtime's C and its Python half agree: fmu/native.py's Adapter is what
runtime/contract.h says it is, and a runtime binary shows nothing but the FMI functions and
its shared state."""

from __future__ import annotations

import inspect
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest

from pncw_cosim.fmu import native, native_build

CONTRACT = (native_build.RUNTIME / "contract.h").read_text()
METHODS = re.findall(r'X\((M_\w+), "(\w+)", (\d+),', CONTRACT)
ATTRIBUTES = re.findall(r'X\("(\w+)", "', CONTRACT)


def test_the_contract_lists_every_method_once():
    assert len(METHODS) > 20 and len({m[1] for m in METHODS}) == len(METHODS)
    assert ATTRIBUTES == ["n_variables", "real_table", "strings"]
    assert "runtime/contract.h" in (native.__doc__ or "")  # the Python half points to it


@pytest.mark.parametrize("name, count", [(m[1], int(m[2])) for m in METHODS])
def test_each_method_of_the_contract_takes_its_arguments(name, count):
    method = getattr(native.Adapter, name, None)
    assert callable(method), f"Adapter.{name} is missing"
    parameters = list(inspect.signature(method).parameters.values())[1:]  # self
    required = [p for p in parameters if p.default is inspect.Parameter.empty]
    assert len(required) == count == len(parameters), f"Adapter.{name}{inspect.signature(method)}"


def test_the_adapter_has_the_attributes_the_c_side_reads():
    from pncw_cosim.fmu.slave import slave_class

    adapter = native.Adapter(
        slave_class("ServoValve")(instance_name="probe", resources=None), "", 1
    )
    for attribute in ATTRIBUTES:
        assert hasattr(adapter, attribute), attribute
    assert adapter.n_variables > 0 and adapter.strings == []


def test_bootstrap_instantiate_takes_the_arguments_of_the_contract():
    count = int(re.search(r"PNCW_INSTANTIATE_ARGUMENTS (\d+)", CONTRACT).group(1))
    source = native_build.BOOTSTRAP.read_text()
    signature = re.search(r"def instantiate\((.*?)\):", source, re.S).group(1)
    assert len([p for p in signature.split(",") if p.strip()]) == count


@pytest.mark.skipif(
    shutil.which("nm") is None or shutil.which("objdump") is None, reason="binutils"
)
def test_a_runtime_binary_exports_only_the_fmi_functions_and_its_shared_state(fmus, tmp_path):
    binary = tmp_path / "ServoValve.so"
    with zipfile.ZipFile(fmus["ServoValve"]) as archive:
        binary.write_bytes(archive.read("binaries/linux64/ServoValve.so"))
    listing = subprocess.run(
        ["nm", "-D", "--defined-only", str(binary)], capture_output=True, text=True, check=True
    ).stdout
    exported = {line.split()[-1] for line in listing.splitlines() if line.strip()}
    assert "pncw_runtime_shared" in exported and "fmi2DoStep" in exported
    others = {
        s for s in exported if not s.startswith(("fmi2", "fmi3")) and s != "pncw_runtime_shared"
    }
    assert not others, sorted(others)
    headers = subprocess.run(
        ["objdump", "-p", str(binary)], capture_output=True, text=True, check=True
    ).stdout
    assert re.search(rf"SONAME\s+{re.escape(native_build.SONAME)}\n", headers)


@pytest.mark.skipif(shutil.which("nm") is None, reason="binutils")
def test_the_keys_library_exports_only_the_pthread_functions_it_hands_on(fmus, tmp_path):
    shim = tmp_path / native_build.KEYS_LIBRARY
    with zipfile.ZipFile(fmus["ServoValve"]) as archive:
        shim.write_bytes(archive.read(f"resources/python/{native_build.KEYS_LIBRARY}"))
    listing = subprocess.run(
        ["nm", "-D", "--defined-only", str(shim)], capture_output=True, text=True, check=True
    ).stdout
    exported = {line.split()[-1] for line in listing.splitlines() if line.strip()}
    keys = {f"pthread_{n}" for n in ("key_create", "key_delete", "getspecific", "setspecific")}
    assert exported == keys | {"pthread_create", "pncw_keys_configure"}


def test_every_c_file_of_the_runtime_is_compiled():
    runtime = Path(native_build.RUNTIME)
    on_disk = {p.name for p in runtime.iterdir() if p.suffix in (".c", ".h")}
    assert on_disk == set(native_build.C_SOURCES)
