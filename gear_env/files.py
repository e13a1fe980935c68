"""The user's files, read and written safely.

Every file the package reads on a user's say-so (scenario, sampler and model
JSON, recipes, records) is first checked to be a regular file: a FIFO would
block the read forever and ``/dev/zero`` never ends. JSON nested past the
parser's recursion limit is named like any other malformed JSON. A file the
package writes (``simulate --out``) must be a regular file or nothing yet:
never a symbolic link, a device node or a FIFO, which a rename would replace
or a write would go through.
"""

from __future__ import annotations

import json
import stat
from pathlib import Path
from typing import Any

__all__ = ["check_output_file", "parse_json", "read_text", "regular_file"]


def regular_file(path: str | Path, what: str) -> Path:
    """``path`` as a ``Path``, if it is a regular file (a symbolic link to one counts); else ``ValueError``
    naming ``what`` and saying what the path is."""
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise ValueError(f"{what} = {path} does not exist") from None
    except OSError as err:
        raise ValueError(f"{what} = {path}: {err.strerror or err}") from None
    if not stat.S_ISREG(mode):
        raise ValueError(f"{what} = {path} is {_kind(mode)}, not a regular file")
    return path


def read_text(path: str | Path, what: str) -> str:
    """The UTF-8 text of a regular file; ``ValueError`` naming the file for anything else."""
    path = regular_file(path, what)
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as err:
        raise ValueError(f"{what} = {path}: not UTF-8 text (byte {err.start}: {err.reason})") from None
    except OSError as err:
        raise ValueError(f"{what} = {path}: cannot be read: {err.strerror or err}") from None


def parse_json(text: str | bytes, where: str) -> Any:
    """``json.loads`` whose errors (malformed text, nesting past the parser's recursion limit) are a
    ``ValueError`` naming ``where``."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"{where} is malformed JSON: {err}") from None
    except RecursionError:
        raise ValueError(f"{where} is JSON nested too deeply to parse (arrays or objects inside each other "
                         "beyond Python's recursion limit)") from None
    except UnicodeDecodeError as err:
        raise ValueError(f"{where}: not UTF-8 text (byte {err.start}: {err.reason})") from None


def check_output_file(path: str | Path, what: str) -> Path:
    """``path`` as a ``Path``, if a file may be written there: nothing yet, or a regular file (which the
    write replaces); a symbolic link, folder, device node, FIFO or socket is refused, naming ``what``."""
    path = Path(path)
    if path.is_symlink():
        raise ValueError(f"{what} = {path} is a symbolic link; give the file itself (the write would replace "
                         "the link, not what it points to)")
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return path
    except OSError as err:
        raise ValueError(f"{what} = {path}: {err.strerror or err}") from None
    if not stat.S_ISREG(mode):
        raise ValueError(f"{what} = {path} is {_kind(mode)}: give the path of a file to write")
    return path


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "a special file"
