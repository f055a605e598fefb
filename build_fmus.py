"""Build the four FMI 2.0 co-simulation FMUs of pncw-cosim into fmus/ (or --dest DIR).

Usage: python build_fmus.py [--dest DIR] [NAME ...]   (the same as: pncw-cosim build)
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from pncw_cosim.fmu.build import main

if __name__ == "__main__":
    sys.exit(main(["--dest", str(Path(__file__).resolve().parent / "fmus"), *sys.argv[1:]]))
