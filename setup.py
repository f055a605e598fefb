"""The shipped scenarios travel in the wheel: scenarios/*.toml and their trajectories *.csv
(which stay at the top of the repository) are copied into pncw_cosim/scenarios/ of the
build, where an installed pncw-cosim finds them by name (``pncw-cosim run active``).
Everything else is pyproject.toml."""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py


class BuildWithScenarios(build_py):
    def run(self):
        super().run()
        target = Path(self.build_lib) / "pncw_cosim" / "scenarios"
        target.mkdir(parents=True, exist_ok=True)
        folder = Path(__file__).resolve().parent / "scenarios"
        for shipped in sorted([*folder.glob("*.toml"), *folder.glob("*.csv")]):
            shutil.copyfile(shipped, target / shipped.name)


setup(cmdclass={"build_py": BuildWithScenarios})
