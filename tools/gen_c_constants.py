"""Write fgds_fmu/fmu/native/src/derived.h, the C constants of the native FMUs, from the
Python sources (fgds_fmu.fmu.build.derived_constants: PSM limits, Theorem 1 bounds, the
native laws' default parameters, the default scenario's start, the sample-clock tolerance).
The file is committed; the FMU build refuses a stale one and tests/fmu/test_build_derived.py
checks it, like tools/gen_modelica.py for modelica/PSM.mo.

    python tools/gen_c_constants.py          # rewrite it
    python tools/gen_c_constants.py --check  # exit 1 if it is stale
"""
from __future__ import annotations

import argparse
import sys

from fgds_fmu.fmu.build import DERIVED_HEADER, derived_constants, derived_header


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check that the committed header is current")
    args = parser.parse_args(argv)
    text = derived_header(derived_constants())
    if args.check:
        current = DERIVED_HEADER.is_file() and DERIVED_HEADER.read_bytes() == text
        print(f"{DERIVED_HEADER}: {'up to date' if current else 'stale: run python tools/gen_c_constants.py'}")
        return 0 if current else 1
    DERIVED_HEADER.write_bytes(text)
    print(f"wrote {DERIVED_HEADER}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
