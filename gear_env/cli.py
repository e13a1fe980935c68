"""The ``gear-env`` command."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

__all__ = ["main"]


def _reproduce(args: argparse.Namespace) -> int:
    from gear_env.reproduce import reproduce

    summary = reproduce(Path(args.out), quick=args.quick)
    keys = [k for k in summary if k.startswith(("motor.", "sawtooth.mean", "sawtooth.m", "constant.speed"))]
    for k in keys:
        print(f"{k:40s} {json.dumps(summary[k])}")
    print(f"{'eigenfrequencies_Hz':40s} {[round(f) for f in summary['eigenfrequencies_Hz']]}")
    print(f"{'paper.eigenfrequencies_Hz':40s} {summary['paper.eigenfrequencies_Hz']}")
    print(f"figures and summary.json written to {args.out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="gear-env",
        description="Gearbox vibration under non-stationary load (Chaari et al. 2012 model).",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser(
        "reproduce",
        help="reproduce the paper's Figs. 5-10 and numbers",
        description="Simulate the paper's constant (20.5 N m) and sawtooth (10 -> 31.5 N m, 15 Hz) "
        "load cases; write PNG figures and summary.json.",
        epilog="example: gear-env reproduce --out results/reproduce --quick",
    )
    rep.add_argument("--out", default="results/reproduce", help="output folder (default: %(default)s)")
    rep.add_argument("--quick", action="store_true", help="0.2 s signals (3 load periods) instead of 1 s (15)")
    rep.set_defaults(func=_reproduce)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError) as err:  # bad input or path: one clear line, no traceback
        print(f"gear-env: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
