"""Measured records as people have them: CSV (optionally gzipped), NPY, NPZ, WAV and MATLAB files.

``read_record(path)`` returns a ``Record``: the samples as float64
``(samples, channels)``, the channel names, and the sampling rate when the
file carries one. The format is recognized by the file's suffix; a gzip file
is recognized by its magic bytes whatever its name, and a file without a
suffix by its leading bytes (text when none matches).

========================  ===============================================================
format                    what is read
========================  ===============================================================
CSV, TXT, TSV, DAT        one column per channel, delimited by commas, semicolons, tabs or
(``.gz`` too)             white space (found from the first data row); a first row that is
                          not numeric is the header (channel names), as is the last ``#``
                          comment line before the data (``numpy.savetxt(header=...)``);
                          with semicolons, decimal commas (``1,5``) are read as points. A
                          header column named ``t``, ``time``, ``time_s``, ``time [s]``...
                          whose values increase is the time axis: it gives the sampling
                          rate and is not a channel.
NPY                       ``(samples,)`` or ``(samples, channels)``.
NPZ                       one array as in NPY; or several 1-D arrays of equal length, each
                          a channel named by its key. A scalar ``fs``, ``Fs``, ``FS`` or
                          ``sample_rate_Hz`` is the sampling rate; other scalars are kept
                          in ``Record.scalars``.
WAV                       ``scipy.io.wavfile``: the rate from the file; integer PCM scaled
                          to [-1, 1) (int16 / 2^15, int32 and 24-bit / 2^31, uint8
                          (x - 128) / 2^7), float PCM as it is.
MAT (v4 to v7)            ``scipy.io.loadmat``: numeric variables as for NPZ (column or row
                          vectors are 1-D). v7.3 files are HDF5, refused: save with ``-v7``.
========================  ===============================================================

Compressed content (gzip, NPZ members) and text are read up to
``MAX_RECORD_BYTES`` (512 MiB): past it a record is refused before it is
expanded, so a small file that decompresses without end (a "zip bomb") costs
nothing; a longer record is read as NPY, or split.

A value that is not finite (NaN, inf, an overflowing number) is refused,
naming the file, the channel and the first bad sample, for the channels
asked for (``channels=``; all of them by default): a dead channel next to
the one diagnosed does not stop the reading. Every error is a ``ValueError``
whose message names the file.
"""

from __future__ import annotations

import gzip
import io
import re
import zipfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gear_env.files import regular_file

__all__ = ["FORMATS", "MAX_RECORD_BYTES", "RATE_NAMES", "Record", "read_record"]

MAX_RECORD_BYTES = 512 << 20
"""The most bytes of decompressed content (gzip, NPZ) or text a record may hold: parsing text takes about
ten times its size in memory."""

FORMATS = ("CSV/TXT/TSV/DAT (.csv, .txt, .tsv, .dat; comma, semicolon, tab or space delimited; also gzipped, "
           ".csv.gz)", "NPY (.npy)", "NPZ (.npz)", "WAV (.wav)", "MATLAB v4-v7 (.mat)")
"""What ``read_record`` reads, as its error messages list it."""
RATE_NAMES = ("fs", "Fs", "FS", "sample_rate_Hz")
"""Scalar variables of an NPZ or MAT file taken as the sampling rate [Hz]."""

_TEXT = (".csv", ".txt", ".tsv", ".dat")
_TIME = re.compile(r"^(t|time)(_s|\s*[\[(]\s*s\s*[\])])?$", re.IGNORECASE)
_GZIP_MAGIC = b"\x1f\x8b"
_NPY_MAGIC = b"\x93NUMPY"
_HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"


@dataclass(frozen=True)
class Record:
    """A measured record.

    Attributes:
        data: the samples, float64 ``(samples, channels)``.
        names: one name per channel (the file's, or ``"0"``, ``"1"``, ... when it has none).
        sample_rate_Hz: the rate the file carries [Hz] (WAV; a CSV time column; an NPZ or MAT scalar
            ``fs``), or None.
        path: the file it came from.
        scalars: other scalar variables of an NPZ or MAT file (e.g. an ``RPM``), by name.
    """

    data: np.ndarray
    names: tuple[str, ...]
    sample_rate_Hz: float | None = None
    path: Path | None = None
    scalars: dict[str, float] = field(default_factory=dict)

    @property
    def samples(self) -> int:
        return self.data.shape[0]

    def index(self, key: int | str, what: str = "--channel") -> int:
        """The column of a channel given by name, or by index (an int, or a string of digits that is not
        a channel's name); ``what`` names the argument in errors."""
        if isinstance(key, str) and key in self.names:
            return self.names.index(key)
        if isinstance(key, str) and not re.fullmatch(r"-?\d+", key.strip()):
            raise ValueError(f"{what} = {key!r} is not a channel of {self.path}; its channels are "
                             f"{list(self.names)}")
        index = int(key)
        if not 0 <= index < len(self.names):
            raise ValueError(f"{what} = {key!r} is out of range: {self.path} has {len(self.names)} channel(s) "
                             f"{list(self.names)} (indices 0 to {len(self.names) - 1})")
        return index

    def select(self, keys: int | str | Iterable[int | str], what: str = "--channel") -> Record:
        """The record of the channels ``keys`` (names or indices, in that order; one key or several)."""
        if isinstance(keys, int | str):
            keys = [keys]
        columns = [self.index(k, what) for k in keys]
        if not columns:
            raise ValueError(f"{what}: no channel given; {self.path} has {list(self.names)}")
        if len(set(columns)) != len(columns):
            raise ValueError(f"{what} = {list(keys)} names a channel twice")
        return Record(self.data[:, columns], tuple(self.names[c] for c in columns), self.sample_rate_Hz,
                      self.path, self.scalars)

    def channel(self, key: int | str, what: str = "--channel") -> np.ndarray:
        """One channel, 1-D."""
        return self.data[:, self.index(key, what)]


def read_record(path: str | Path, *, what: str = "SIGNAL", channels: Sequence[int | str] | None = None) -> Record:
    """The record in ``path`` (formats: the module docstring).

    Args:
        path: the file.
        what: the argument it came from, named in the error for a missing file (``SIGNAL``,
            ``--shaft-speed``).
        channels: the channels to keep (names or indices; None: all). Only these are checked for
            non-finite values.

    Raises:
        ValueError: a missing file, an unknown format, an unreadable or non-numeric content, a ragged
            table, a missing channel or a non-finite value; the message names the file.
    """
    path = regular_file(path, what)
    raw = path.read_bytes()
    try:
        record = _parse(path, raw)
    except ValueError as err:  # numpy's and scipy's own (a pickled NPY, a damaged header) do not name the file
        if str(path) in str(err):
            raise
        raise ValueError(f"{path}: cannot be read as {_guess(path, raw)} ({err})") from None
    except (OSError, EOFError, zipfile.BadZipFile, UnicodeDecodeError) as err:
        raise ValueError(f"{path}: cannot be read as {_guess(path, raw)} ({type(err).__name__}: {err})") from None
    if record.data.shape[0] == 0 or record.data.shape[1] == 0:
        raise ValueError(f"{path}: the record is empty (shape {record.data.shape})")
    if channels is not None:
        record = record.select(list(channels))
    _check_finite(record)
    return record


def _suffixes(path: Path) -> list[str]:
    return [s.lower() for s in path.suffixes]


def _guess(path: Path, raw: bytes) -> str:
    return {"text": "a CSV (text) file", "npy": "an NPY file", "npz": "an NPZ file", "wav": "a WAV file",
            "mat": "a MAT file", "gzip": "a gzip file"}.get(_format(path, raw), "a record")


def _format(path: Path, raw: bytes) -> str | None:
    """The format: by magic bytes for gzip, by the suffix otherwise (by the leading bytes without one)."""
    if raw[:2] == _GZIP_MAGIC:
        return "gzip"
    suffix = path.suffix.lower()
    known = {".npy": "npy", ".npz": "npz", ".wav": "wav", ".mat": "mat"} | dict.fromkeys(_TEXT, "text")
    if suffix in known:
        return known[suffix]
    if suffix == ".gz":
        return "gzip"  # named .gz but not gzip: gzip itself says so
    if suffix and not re.fullmatch(r"\.\d+", suffix):  # "record.001" is a numbered file, not a format
        return None
    if raw.startswith(_NPY_MAGIC):
        return "npy"
    if raw.startswith(b"PK"):
        return "npz"
    if raw.startswith(b"RIFF"):
        return "wav"
    if raw.startswith(b"MATLAB") or raw[512:520] == _HDF5_MAGIC:
        return "mat"
    return "text"


def _parse(path: Path, raw: bytes, named: Path | None = None) -> Record:
    """The record in ``raw``, of the format ``named`` (default ``path``) says; messages name ``path``."""
    kind = _format(named or path, raw)
    if kind == "gzip" and named is not None:
        raise ValueError(f"{path}: a gzip file inside a gzip file; decompress it once")
    if kind == "gzip":
        # The format inside: by the name without .gz (record.csv.gz), or by the content's leading bytes
        # (record.gz); a gzipped file named as its content (record.csv) is read as that.
        with gzip.GzipFile(fileobj=io.BytesIO(raw)) as stream:
            content = stream.read(MAX_RECORD_BYTES + 1)
        _check_size(path, len(content), "decompressed")
        return _parse(path, content, path.with_suffix("") if path.suffix.lower() == ".gz" else path)
    if kind == "npy":
        return _from_array(path, np.load(io.BytesIO(raw), allow_pickle=False), "an NPY record")
    if kind == "npz":
        with zipfile.ZipFile(io.BytesIO(raw)) as members:  # sizes before expanding any of them
            _check_size(path, sum(m.file_size for m in members.infolist()), "decompressed")
        with np.load(io.BytesIO(raw), allow_pickle=False) as npz:
            variables = {k: npz[k] for k in npz.files}
        if _SIMULATED <= set(variables):
            return _from_simulation(path, variables)
        return _from_variables(path, variables, "NPZ")
    if kind == "wav":
        return _from_wav(path, raw)
    if kind == "mat":
        return _from_mat(path, raw)
    if kind == "text":
        if b"\x00" in raw[:4096]:
            raise ValueError(f"{path}: binary content where a text table (CSV) is expected")
        _check_size(path, len(raw), "as text")
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError:
            text = raw.decode("latin-1")  # a header written by a Windows tool ("°C"): the numbers are ASCII
        return _from_text(path, text)
    raise ValueError(f"{path}: unsupported format {''.join(_suffixes(path)) or 'without a suffix'}; supported: "
                     f"{'; '.join(FORMATS)}")


def _check_size(path: Path, size: int, how: str) -> None:
    if size > MAX_RECORD_BYTES:
        raise ValueError(f"{path}: the record holds more than {MAX_RECORD_BYTES >> 20} MiB {how} (the cap on a "
                         "record's size, gear_env.records.MAX_RECORD_BYTES): save it as NPY, or split it")


def _from_array(path: Path, data: np.ndarray, what: str, names: tuple[str, ...] | None = None,
                rate: float | None = None, scalars: dict[str, float] | None = None) -> Record:
    if not (np.issubdtype(data.dtype, np.number) or data.dtype == bool) or np.iscomplexobj(data):
        raise ValueError(f"{path}: {what} must hold real numbers; got dtype {data.dtype}")
    if data.ndim == 1:
        data = data[:, None]
    if data.ndim != 2:
        raise ValueError(f"{path}: {what} must be (samples,) or (samples, channels); got shape {data.shape}")
    names = names or tuple(str(i) for i in range(data.shape[1]))
    return Record(np.asarray(data, dtype=np.float64), names, rate, path, scalars or {})


_SIMULATED = {"acceleration", "channels", "time_s", "scenario_json"}
"""The arrays of the NPZ ``gear-env simulate`` writes."""


def _from_simulation(path: Path, variables: dict[str, np.ndarray]) -> Record:
    """The NPZ ``gear-env simulate`` writes: its accelerations (channels, samples), by channel name, at its rate
    (``sample_rate_Hz``; from the time axis in files written before it was stored)."""
    acc, names, t = variables["acceleration"], variables["channels"], variables["time_s"]
    if acc.ndim != 2 or acc.shape[0] != names.size or acc.shape[1] != t.size or t.size < 2:
        raise ValueError(f"{path}: a gear-env simulation whose acceleration {acc.shape}, channels {names.shape} and "
                         f"time_s {t.shape} disagree: a damaged file")
    rate = float(variables["sample_rate_Hz"]) if "sample_rate_Hz" in variables else 1.0 / float(np.mean(np.diff(t)))
    return _from_array(path, acc.T, "the simulation's acceleration", tuple(str(n) for n in names), rate)


def _from_variables(path: Path, variables: dict[str, np.ndarray], fmt: str) -> Record:
    """NPZ arrays or MAT variables: scalars (the rate among them), then one array or several 1-D channels."""
    rate, scalars, arrays = None, {}, {}
    for name, value in variables.items():
        value = np.asarray(value)
        if not np.issubdtype(value.dtype, np.number) or np.iscomplexobj(value):
            continue  # strings, structs, cells: not samples
        if value.size == 1:
            scalars[name] = float(value.reshape(()))
        elif value.size > 1:
            arrays[name] = value
    for name in RATE_NAMES:
        if name in scalars:
            rate = scalars.pop(name)
            if not (np.isfinite(rate) and rate > 0):
                raise ValueError(f"{path}: the sampling rate {name} = {rate!r} must be a positive number [Hz]")
            break
    if not arrays:
        raise ValueError(f"{path}: the {fmt} file holds no numeric array (variables: {sorted(variables)})")
    if len(arrays) == 1:
        ((name, value),) = arrays.items()
        value = _vector(value)
        return _from_array(path, value, f"{fmt} array {name!r}", (name,) if value.ndim == 1 else None, rate, scalars)
    vectors = {name: _vector(value) for name, value in arrays.items()}
    lengths = {name: v.shape for name, v in vectors.items()}
    if any(v.ndim != 1 for v in vectors.values()) or len({v.size for v in vectors.values()}) != 1:
        raise ValueError(f"{path}: the {fmt} file holds several arrays {lengths}; it needs one array (samples,) or "
                         "(samples, channels), or several 1-D arrays of equal length (one per channel)")
    return _from_array(path, np.stack(list(vectors.values()), axis=1), fmt, tuple(vectors), rate, scalars)


def _vector(value: np.ndarray) -> np.ndarray:
    """A MATLAB column or row vector (n, 1) or (1, n) as 1-D; anything else as it is."""
    if value.ndim == 2 and 1 in value.shape:
        return value.reshape(-1)
    return value


def _from_wav(path: Path, raw: bytes) -> Record:
    from scipy.io import wavfile

    try:
        rate, data = wavfile.read(io.BytesIO(raw))
    except ValueError as err:
        raise ValueError(f"{path}: not a WAV file scipy.io.wavfile reads ({err})") from None
    except ZeroDivisionError:  # scipy divides by the header's channel count or block size
        raise ValueError(f"{path}: the WAV header declares 0 channels or a block size of 0: a damaged file") from None
    if data.dtype == np.uint8:
        x = (data.astype(np.float64) - 128.0) / 128.0
    elif np.issubdtype(data.dtype, np.integer):
        x = data.astype(np.float64) / float(2 ** (8 * data.dtype.itemsize - 1))
    else:
        x = data.astype(np.float64)
    return _from_array(path, x, "a WAV record", rate=float(rate))


def _from_mat(path: Path, raw: bytes) -> Record:
    from scipy.io import loadmat

    header = raw[:128]
    if header.startswith(b"MATLAB 7.3") or raw[512:520] == _HDF5_MAGIC or raw.startswith(_HDF5_MAGIC):
        raise ValueError(f"{path}: a MATLAB v7.3 file (HDF5), which scipy.io.loadmat does not read; save it "
                         "with save(FILE, VARIABLES, '-v7') in MATLAB (or Octave), or as CSV")
    from scipy.io.matlab import MatReadError

    try:
        variables = loadmat(io.BytesIO(raw))
    except NotImplementedError as err:  # loadmat's answer to v7.3
        raise ValueError(f"{path}: {err}; save it with save(FILE, VARIABLES, '-v7')") from None
    except (ValueError, TypeError, MatReadError) as err:  # MatReadError: a truncated or damaged file
        raise ValueError(f"{path}: not a MAT file scipy.io.loadmat reads ({err})") from None
    return _from_variables(path, {k: v for k, v in variables.items() if not k.startswith("__")}, "MAT")


def _delimiter(line: str) -> str | None:
    """The delimiter of a data row: semicolon, comma, tab, else white space (None)."""
    return next((d for d in (";", ",", "\t") if d in line), None)


def _split(line: str, delimiter: str | None) -> list[str]:
    line = line.strip()
    if delimiter and delimiter.strip() and line.endswith(delimiter):
        line = line[: -len(delimiter)]  # one trailing delimiter, as spreadsheets write
    fields = line.split(delimiter) if delimiter and delimiter.strip() else line.split()
    return [f.strip().strip('"').strip("'").strip() for f in fields]


def _numeric(fields: list[str]) -> bool:
    try:
        [float(f) for f in fields]
    except ValueError:
        return False
    return True


def _from_text(path: Path, text: str) -> Record:
    lines = text.splitlines()
    comments: list[str] = []
    start = 0
    while start < len(lines) and (not lines[start].strip() or lines[start].lstrip().startswith("#")):
        if lines[start].strip():
            comments.append(lines[start].lstrip()[1:])
        start += 1
    if start == len(lines):
        raise ValueError(f"{path}: the file holds no data rows")
    delimiter = _delimiter(lines[start])
    header: list[str] | None = None
    if not _numeric(_decimal(_split(lines[start], delimiter), delimiter)):
        header_line, start = lines[start], start + 1
        if start < len(lines) and lines[start].strip():
            delimiter = _delimiter(lines[start])  # the data's delimiter, not the header's guess
        header = _split(header_line, delimiter)
    data = _fast(lines[start:], delimiter)
    if data is not None:
        return _named(path, data, header, comments, delimiter)
    rows, numbers = [], []
    for i in range(start, len(lines)):
        if lines[i].strip() and not lines[i].lstrip().startswith("#"):
            rows.append(i)
            numbers.append(_decimal(_split(lines[i], delimiter), delimiter))
    if not rows:
        raise ValueError(f"{path}: the file holds a header but no data rows")
    width = len(numbers[0])
    for i, fields in zip(rows, numbers, strict=True):
        if len(fields) != width:
            raise ValueError(f"{path}: line {i + 1} has {len(fields)} field(s) where the first data row (line "
                             f"{rows[0] + 1}) has {width}: a ragged table")
    try:
        data = np.array(numbers, dtype=np.float64)
    except ValueError:
        for i, fields in zip(rows, numbers, strict=True):
            if not _numeric(fields):
                bad = next(f for f in fields if not _numeric([f]))
                raise ValueError(f"{path}: line {i + 1} holds {bad!r}, not a number (a CSV of numbers, with at most "
                                 "one header row, is expected)") from None
        raise
    return _named(path, data, header, comments, delimiter)


def _fast(lines: list[str], delimiter: str | None) -> np.ndarray | None:
    """numpy's C reader on a plain table (no decimal commas, quotes or trailing delimiters); None where it
    fails, and the line-by-line reader then names the line at fault."""
    first = next((line for line in lines if line.strip()), "")
    if not first or (delimiter != "," and "," in first) or '"' in first or "'" in first:
        return None
    try:
        data = np.loadtxt(lines, delimiter=delimiter, comments="#", ndmin=2, dtype=np.float64)
    except ValueError:
        return None
    return data if data.size else None


def _named(path: Path, data: np.ndarray, header: list[str] | None, comments: list[str],
           delimiter: str | None) -> Record:
    """The record of a parsed table: names from the header (or the last comment line), a time column as the rate."""
    width = data.shape[1]
    if header is None and comments:
        names = _split(comments[-1], delimiter)
        header = names if len(names) == width and not _numeric(names) else None
    if header is not None and len(header) != width:
        raise ValueError(f"{path}: the header has {len(header)} name(s) {header} for {width} column(s)")
    names = tuple(header) if header else tuple(str(i) for i in range(width))
    rate = None
    if header:
        time = [c for c, name in enumerate(names) if _TIME.match(name)]
        if time and width > 1 and data.shape[0] > 1:
            t = data[:, time[0]]
            back = np.flatnonzero(np.diff(t) <= 0)
            if back.size:  # read as data, a time ramp would be diagnosed as a vibration channel
                i = int(back[0])
                raise ValueError(f"{path}: the time column {names[time[0]]!r} does not increase: row {i + 1} "
                                 f"({t[i + 1]:g} s) follows {t[i]:g} s (0-based data rows; {back.size} such "
                                 "step(s)): sort or repair the record, or rename the column if it is not time")
            step = (t[-1] - t[0]) / (t.size - 1)
            if np.max(np.abs(np.diff(t) - step)) > 0.01 * step:
                raise ValueError(f"{path}: the time column {names[time[0]]!r} is not uniformly sampled (steps from "
                                 f"{np.diff(t).min():g} to {np.diff(t).max():g} s): resample the record first")
            rate = 1.0 / step
            keep = [c for c in range(width) if c != time[0]]
            data, names = data[:, keep], tuple(names[c] for c in keep)
    return Record(data, names, rate, path)


def _decimal(fields: list[str], delimiter: str | None) -> list[str]:
    """Decimal commas (``1,5``) read as points where the delimiter is not a comma."""
    if delimiter != "," and any("," in f for f in fields):
        return [f.replace(",", ".") for f in fields]
    return fields


def _check_finite(record: Record) -> None:
    bad = ~np.isfinite(record.data)
    if np.any(bad):
        column = int(np.argmax(bad.any(axis=0)))
        sample = int(np.argmax(bad[:, column]))
        raise ValueError(f"{record.path}: channel {record.names[column]!r} holds a non-finite value "
                         f"({float(record.data[sample, column])!r}) at sample {sample} (0-based; "
                         f"{int(bad[:, column].sum())} such sample(s)): a gap or an overflow; cut or repair it")
