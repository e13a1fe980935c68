"""Command-line flags from an ``Args`` dataclass (the agent scripts' one source of settings)."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["parse_args", "run_script"]


def parse_args(cls: type, argv: list[str] | None, description: str) -> Any:
    """An instance of the dataclass ``cls`` from ``--field-name value`` flags (bools are switches).

    ``--help`` shows ``description`` as written (the script's docstring, examples included) and, for each
    flag, the docstring under its field and its default.
    """
    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    caller = inspect.currentframe().f_back  # the script's module: run as __main__ or by runpy, not importable
    docs = _field_docs(cls, Path(caller.f_globals.get("__file__") or inspect.getsourcefile(cls)))
    for f in dataclasses.fields(cls):
        flag = f"--{f.name.replace('_', '-')}"
        doc = docs.get(f.name, "")
        if str(f.type) == "bool":
            parser.add_argument(flag, action="store_true", help=doc or None)
        else:
            shown = repr(f.default) if isinstance(f.default, str) else f.default
            parser.add_argument(flag, type={"int": int, "float": float}.get(str(f.type), str), default=f.default,
                                help=f"{doc} (default: {shown})" if doc else f"(default: {shown})")
    return cls(**vars(parser.parse_args(argv)))


def run_script(main: Callable[[], Any]) -> None:
    """Run an agent script's ``main`` from the command line: a refused setting (``ValueError``) prints one
    line naming it and exits with status 2, as argparse does for a malformed flag, instead of a traceback."""
    try:
        main()
    except ValueError as err:
        print(f"{Path(sys.argv[0]).name}: error: {err}", file=sys.stderr)
        sys.exit(2)


def _field_docs(cls: type, source: Path) -> dict[str, str]:
    """The string literal under each field of the dataclass ``cls`` in the file ``source`` (the CleanRL/tyro
    convention)."""
    tree = ast.parse(source.read_text())
    body = next(node.body for node in ast.walk(tree) if isinstance(node, ast.ClassDef) and node.name == cls.__name__)
    docs = {}
    for field, after in zip(body, body[1:], strict=False):
        if (isinstance(field, ast.AnnAssign) and isinstance(field.target, ast.Name) and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str)):
            docs[field.target.id] = " ".join(after.value.value.split())
    return docs
