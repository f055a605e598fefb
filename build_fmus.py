"""Build the FMI 2.0 co-simulation FMUs of pncw-cosim (pncw_cosim.components.FMUS) into fmus/.

Usage: python build_fmus.py [--out DIR] [--runtime R] [--passthrough] [NAME ...]
(the same parser as pncw-cosim build; --dest is another name of --out)
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from pncw_cosim.fmu.build import main

if __name__ == "__main__":
    sys.exit(main(default_out=Path(__file__).resolve().parent / "fmus"))
