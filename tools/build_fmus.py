"""Build the native FMUs into fmus/ at the repository root (committed, checked by tests/fmu).

    python tools/build_fmus.py
"""
from pathlib import Path

from fgds_fmu.fmu.build import build_plant_fmu

FMU_DIR = Path(__file__).resolve().parent.parent / "fmus"

if __name__ == "__main__":
    print(build_plant_fmu(FMU_DIR))
