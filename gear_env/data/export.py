"""A built dataset as Parquet files, for users outside PyTorch (pandas, polars, Spark, Hugging Face ``datasets``).

One file per split, ``OUT/<split>.parquet``: a row per sample, a column per label field (``LABEL_FIELDS``,
with their types) and a column per feature, ``<feature>``, each sample's values flattened (C order) into a
fixed-size list of float32. The schema's metadata (key ``gear_env``) holds what it takes to read the
features back: each one's per-sample shape and axes, and the dataset's manifest (recipe, seed, rate).
Hugging Face ``datasets`` reads the files as they are
(``datasets.load_dataset("parquet", data_files={"train": "OUT/train.parquet"})``).

The store is read through ``DatasetSplit`` (verified against its checksums) a chunk at a time, so memory
stays one chunk's, and each file is written beside its target and renamed into place when complete.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gear_env.data.read import DatasetSplit
from gear_env.data.store import LABEL_FIELDS, Store

__all__ = ["export_parquet", "read_feature"]


def export_parquet(path: str | Path, out: str | Path, *, splits: list[str] | None = None,
                   features: list[str] | None = None, progress: Callable[[int, int], None] | None = None
                   ) -> list[Path]:
    """Write ``splits`` (default: all) of the dataset at ``path`` to ``out/<split>.parquet`` with ``features``
    (default: every stored feature; ``"signals"`` too where stored); the files written.

    ``progress(done, total)`` is called after each chunk (samples over every split), if given.
    """
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ValueError("exporting to Parquet needs pyarrow: pip install 'gear-env[export]' (or pyarrow)") from None
    manifest = Store.open(path).manifest
    splits = list(manifest["splits"]) if splits is None else list(splits)
    unknown = [s for s in splits if s not in manifest["splits"]]
    if unknown or not splits:
        raise ValueError(f"--splits = {','.join(splits)!r} must name splits of {path}: {', '.join(manifest['splits'])}")
    readers = {s: DatasetSplit(path, s) for s in splits}
    stored = [*manifest["features"], *(["signals"] if "signals" in readers[splits[0]].group else [])]
    features = stored if features is None else list(features)
    unknown = [f for f in features if f not in stored]
    if unknown or not features:
        raise ValueError(f"--features = {','.join(features)!r} must name what {path} stores: {', '.join(stored)}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out = {out} is a file: give the folder to write the Parquet files into")
    out.mkdir(parents=True, exist_ok=True)
    total, done, written = sum(len(r) for r in readers.values()), 0, []
    for split, reader in readers.items():
        arrays = {f: reader.signals if f == "signals" else reader.feature(f) for f in features}
        shapes = {f: list(a.shape[1:]) for f, a in arrays.items()}
        axes = {f: {k: v.tolist() for k, v in reader.axes(f).items()} if f != "signals" else {} for f in features}
        labels = reader.labels()
        schema = pa.schema([pa.field(name, _arrow_type(pa, kind)) for name, kind in LABEL_FIELDS.items()]
                           + [pa.field(f, pa.list_(pa.float32(), math.prod(shapes[f]))) for f in features],
                           metadata={"gear_env": json.dumps({"split": split, "features": {
                               f: {"shape": shapes[f], "axes": axes[f]} for f in features}, "manifest": {
                               k: manifest[k] for k in ("recipe_name", "recipe_sha256", "seed", "channels",
                                                        "sample_rate_Hz", "duration_s", "package_version")}})})
        target = out / f"{split}.parquet"
        tmp = target.with_name(f".{target.name}.partial")
        chunk = manifest["chunk_size"]
        try:
            with pq.ParquetWriter(tmp, schema) as writer:
                for start in range(0, len(reader), chunk):
                    rows = slice(start, min(start + chunk, len(reader)))
                    columns = [pa.array(labels[name][rows].tolist(), type=schema.field(name).type)
                               for name in LABEL_FIELDS]
                    for f in features:
                        values = np.asarray(arrays[f][rows], dtype=np.float32).reshape(rows.stop - rows.start, -1)
                        columns.append(pa.FixedSizeListArray.from_arrays(pa.array(values.ravel()), values.shape[1]))
                    writer.write_table(pa.Table.from_arrays(columns, schema=schema))
                    done += rows.stop - rows.start
                    if progress:
                        progress(done, total)
            os.replace(tmp, target)
        finally:
            tmp.unlink(missing_ok=True)
        written.append(target)
    return written


def read_feature(parquet: str | Path, feature: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A feature of an exported split back as an array ``(n, *shape)`` and its axes."""
    import pyarrow.parquet as pq

    table = pq.read_table(parquet, columns=[feature])
    meta = json.loads(table.schema.metadata[b"gear_env"])["features"][feature]
    flat = table.column(feature).combine_chunks().flatten().to_numpy()
    return flat.reshape(len(table), *meta["shape"]), {k: np.asarray(v) for k, v in meta["axes"].items()}


def _arrow_type(pa, kind):
    return {bool: pa.bool_(), str: pa.string(), np.int32: pa.int32(), np.float64: pa.float64()}[kind]
