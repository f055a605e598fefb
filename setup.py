"""The shipped scenarios travel in the wheel: scenarios/*.toml, their trajectories *.csv and
the studies scenarios/studies/*.toml (which stay at the top of the repository) are copied
into pncw_cosim/scenarios/ of the build, where an installed pncw-cosim finds them by name
(``pncw-cosim run active``, ``pncw-cosim sweep gain_map``); fmus/<Name>/ (readme, in.csv,
out.csv) into pncw_cosim/fmu/readmes/, which the FMU build embeds. Everything else is
pyproject.toml."""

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
        (target / "studies").mkdir(exist_ok=True)
        for study in sorted(folder.glob("studies/*.toml")):
            shutil.copyfile(study, target / "studies" / study.name)
        # each FMU's readme and reference result, which the build puts in its documentation/
        documentation = Path(self.build_lib) / "pncw_cosim" / "fmu" / "readmes"
        for readme in sorted(folder.parent.glob("fmus/*/README.md")):
            (documentation / readme.parent.name).mkdir(parents=True, exist_ok=True)
            for name in ("README.md", "in.csv", "out.csv"):
                shutil.copyfile(readme.parent / name, documentation / readme.parent.name / name)


setup(cmdclass={"build_py": BuildWithScenarios})
