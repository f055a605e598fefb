"""Fixtures shared by the test modules: the four FMUs, built once per test run."""

from __future__ import annotations

import pytest
from fmi_host import build


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """The four FMUs, built from this checkout into a folder of the session: name -> path."""
    return build(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def fmu_dir(fmus):
    """The folder holding the session's four FMUs."""
    return fmus["CylinderTank"].parent
