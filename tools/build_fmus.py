"""Rebuild every FMU and SSP into fmus/ at the repository root (committed; tests/fmu and
tests/cosim check that the committed files are what the sources build).

    python tools/build_fmus.py        # same as: fgds build-fmus
"""
from fgds_fmu.cosim.release import build_all

if __name__ == "__main__":
    for path in build_all():
        print(path)
