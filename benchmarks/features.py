"""The feature benchmark (also `gear-env benchmark`): see gear_env/benchmark.py.

Run:  python benchmarks/features.py [--full] [--out DIR] [--workers N]
"""

from __future__ import annotations

import sys

from gear_env.cli import main

if __name__ == "__main__":
    sys.exit(main(["benchmark", *sys.argv[1:]]))
