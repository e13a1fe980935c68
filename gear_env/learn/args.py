"""Command-line flags from an ``Args`` dataclass (the agent scripts' one source of settings)."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

__all__ = ["parse_args"]


def parse_args(cls: type, argv: list[str] | None, description: str) -> Any:
    """An instance of the dataclass ``cls`` from ``--field-name value`` flags (bools are switches)."""
    parser = argparse.ArgumentParser(description=description)
    for f in dataclasses.fields(cls):
        flag = f"--{f.name.replace('_', '-')}"
        if str(f.type) == "bool":
            parser.add_argument(flag, action="store_true")
        else:
            parser.add_argument(flag, type={"int": int, "float": float}.get(str(f.type), str), default=f.default)
    return cls(**vars(parser.parse_args(argv)))
