"""Where the shipped scenarios and trajectories are: a checkout's scenarios/ folder, or the
copy an installed package carries (setup.py puts scenarios/*.toml and *.csv there)."""

from __future__ import annotations

from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
FOLDERS = (PACKAGE.parent / "scenarios", PACKAGE / "scenarios")


#: the paper's experiment list in a scenarios folder (``pncw-cosim paper``), not a scenario
EXPERIMENTS_FILE = "paper.toml"


def shipped_scenarios() -> Path | None:
    """The folder of the shipped scenarios (a checkout's or the installed package's)."""
    return next((folder for folder in FOLDERS if (folder / "active.toml").is_file()), None)


def shipped_file(name: str) -> Path:
    """A shipped file (a trajectory CSV); FileNotFoundError naming where it was looked for."""
    folder = shipped_scenarios()
    if folder is None or not (folder / name).is_file():
        raise FileNotFoundError(f"{name}: not among the shipped files in {FOLDERS}")
    return folder / name
