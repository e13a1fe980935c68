"""The on-disk dataset: a Zarr v3 store, one group per split.

Layout (``DIR`` is the store)::

    DIR/zarr.json                        root attrs["manifest"]: package version, recipe text and
                                         sha256, seed, feature parameters, shapes, creation time,
                                         windows per machine (a recipe of machines, else null),
                                         complete (true only when every chunk is written)
    DIR/axes/<feature>/<axis>            coordinate values of each feature axis (shared by splits)
    DIR/<split>/features/<feature>       float32 (n, channels, *shape), chunks of chunk_size samples
    DIR/<split>/signals                  float32 (n, channels, samples), if the recipe stores them
    DIR/<split>/tacho                    float64 (n, pulses): tachometer pulse times, NaN-padded (with signals)
    DIR/<split>/labels/<field>           one array per label (see ``LABEL_FIELDS``)
    DIR/<split>/scenario                 the full scenario JSON of each sample
    DIR/<split>/written                  bool per build chunk, set once the chunk is completely written
                                         (one Zarr chunk each: written atomically by Zarr's local store)

A chunk of the build is exactly one Zarr chunk of every array along the
sample axis, so training reads whole chunks and parallel writers never share
a file.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gear_env.data.recipe import Recipe
from gear_env.features import featurize

if TYPE_CHECKING:
    import zarr

__all__ = ["LABEL_FIELDS", "Store", "tacho_capacity"]

LABEL_FIELDS: dict[str, Any] = {
    "faulty": bool,
    "worn": bool,
    "fault_type": str,
    "fault_wheel": str,
    "fault_tooth": np.int32,
    "severity": np.float64,
    "detectability_dB": np.float64,  # NaN: healthy
    "load_family": str,
    "load_frequency_Hz": np.float64,  # NaN for loads without one
    "load_peak_Nm": np.float64,
    "load_fraction": np.float64,  # NaN: the stage is not rated
    "line_load_N_per_mm": np.float64,  # NaN: the stage is not rated
    "static_deflection_m": np.float64,
    "te_over_deflection": np.float64,
    "mean_mesh_stiffness_N_per_m": np.float64,
    "mesh_mode_Hz": np.float64,
    "accuracy_grade": np.int32,  # -1: no manufacturing errors
    "runout_m": np.float64,
    "pitch_error_m": np.float64,
    "profile_error_m": np.float64,
    "snr_dB": np.float64,  # NaN: no white noise
    "sensor_gain": np.float64,
    "sensor_orientation_deg": np.float64,
    "path_resonances": np.int32,
    "bearing_noise_dB": np.float64,  # NaN: no bearing noise
    "pink_snr_dB": np.float64,  # NaN: no pink noise
    "mains_Hz": np.float64,  # NaN: no mains lines
    "spike_rate_Hz": np.float64,
    "machine": np.int32,  # -1: a recipe of independent windows
    "baseline": bool,
}
"""The labels table: one array per field of ``Scenario.labels``, the fault's ``detectability_dB``
(``gear_env.detectability``), and in a recipe of machines the window's ``machine`` (its index in the split)
and whether it belongs to that machine's healthy ``baseline``."""


def tacho_capacity(sampler) -> int:
    """Most pulses a window can hold: the pinion never turns faster than synchronous speed."""
    return int(np.ceil(sampler.duration_s * sampler.transmission.motor.synchronous_speed_rpm / 60.0)) + 2


def _package_version() -> str:
    from gear_env import __version__

    return __version__


def _probe_shapes(recipe: Recipe) -> dict[str, tuple[tuple[int, ...], dict[str, np.ndarray]]]:
    """Per-sample shape (channels, *feature shape) and axes of every feature, from a probe signal."""
    sampler = next(iter(recipe.splits.values())).sampler
    n = int(round(sampler.duration_s * sampler.sample_rate_Hz))
    fs = sampler.sample_rate_Hz
    # Noise, not zeros: some features (the condition indicators) refuse a constant signal.
    x = np.random.default_rng(0).standard_normal((1, len(sampler.channels), n))
    # Pulses for the angle-domain features: the revolutions each needs, plus one, spread over the window.
    revs = max([p.get("revolutions") or 0 for p in recipe.feature_params.values()], default=0)
    tacho = np.linspace(0.0, (n - 1) / fs, revs + 2)
    features = featurize(recipe.features, x, fs, [tacho])
    return {name: (f.values.shape[1:], f.axes) for name, f in features.items()}  # per sample: channel first


MANIFEST_KEYS = ("package", "package_version", "recipe_name", "recipe_text", "recipe_sha256", "seed", "chunk_size",
                 "splits", "channels", "sample_rate_Hz", "duration_s", "features", "created", "complete")
"""The keys every dataset's manifest has from its creation on."""


class Store:
    """A dataset folder being built or read."""

    def __init__(self, path: Path, root: zarr.Group):
        self.path = path
        self.root = root

    @property
    def manifest(self) -> dict:
        return dict(self.root.attrs["manifest"])

    @classmethod
    def open(cls, path: str | Path, mode: str = "r") -> Store:
        """Open an existing dataset (``ValueError`` if ``path`` is not one)."""
        path = Path(path)
        if not (path / "zarr.json").is_file():
            raise ValueError(f"{path} is not a gear-env dataset (no zarr.json)")
        import zarr  # here, not at the top: ``import gear_env`` stays free of the storage layer

        root = zarr.open_group(str(path), mode=mode)
        if "manifest" not in root.attrs:
            raise ValueError(f"{path} is a Zarr store but not a gear-env dataset (no manifest)")
        manifest = root.attrs["manifest"]
        missing = [k for k in MANIFEST_KEYS if not isinstance(manifest, dict) or k not in manifest]
        if missing:
            raise ValueError(f"{path}: the dataset's manifest lacks {', '.join(missing)}: damaged or edited; rebuild "
                             "it (gear-env dataset build RECIPE --out DIR --overwrite)")
        return cls(path, root)

    @classmethod
    def create_or_resume(cls, path: Path, recipe: Recipe, *, overwrite: bool) -> Store:
        """The store for ``recipe`` at ``path``: resumed if it was begun from the same recipe.

        With ``overwrite``, a folder that holds anything else is left as it is: the store is built in its
        staging folder beside it (``staging_path``, resumed there like any store) and takes its place only
        once complete (``replace``), so a failed or interrupted build loses nothing.
        """
        if path.exists() and not path.is_dir():
            raise ValueError(f"--out = {path} is a file, not a dataset folder")
        if path.is_dir() and any(path.iterdir()):
            try:
                existing = cls.open(path, mode="r+")
            except ValueError:
                if not overwrite:
                    raise ValueError(f"--out = {path} exists and is not a gear-env dataset; "
                                     "choose another folder or pass --overwrite to replace it") from None
            else:
                if existing.manifest["recipe_sha256"] == recipe.sha256:
                    return existing
                if not overwrite:
                    raise ValueError(
                        f"--out = {path} holds a dataset built from a different recipe "
                        f"({existing.manifest['recipe_name']!r}, sha256 {existing.manifest['recipe_sha256'][:12]}); "
                        "pass --overwrite to replace it")
            path = staging_path(path)
            try:  # our own staging folder: resumed if begun from this recipe, else begun again
                staged = cls.open(path, mode="r+")
            except ValueError:
                staged = None
            if staged is not None and staged.manifest["recipe_sha256"] == recipe.sha256:
                return staged
            shutil.rmtree(path, ignore_errors=True)
        created = not path.exists()
        try:
            return cls._create(path, recipe)
        except BaseException:
            if created:  # never leave a half-made store behind
                shutil.rmtree(path, ignore_errors=True)
            raise

    @classmethod
    def _create(cls, path: Path, recipe: Recipe) -> Store:
        shapes = _probe_shapes(recipe)
        sampler = next(iter(recipe.splits.values())).sampler
        n = int(round(sampler.duration_s * sampler.sample_rate_Hz))
        path.mkdir(parents=True, exist_ok=True)
        import zarr

        root = zarr.open_group(str(path), mode="w")
        for fname, (_, axes) in shapes.items():
            for axis, values in axes.items():
                values = np.asarray(values)
                if values.dtype.kind in "US":  # names (the condition indicators): zarr's variable-length text
                    root.create_array(f"axes/{fname}/{axis}", shape=values.shape, dtype=str)[:] = values
                else:
                    root.create_array(f"axes/{fname}/{axis}", data=values.astype(np.float64))
        cs = recipe.chunk_size
        for split, spec in recipe.splits.items():
            g = root.create_group(split)
            for fname, (shape, _) in shapes.items():
                g.create_array(f"features/{fname}", shape=(spec.size, *shape), chunks=(cs, *shape), dtype="float32")
            if recipe.store_signals:
                channels = len(spec.sampler.channels)
                g.create_array("signals", shape=(spec.size, channels, n), chunks=(cs, channels, n), dtype="float32")
                pulses = tacho_capacity(spec.sampler)
                g.create_array("tacho", shape=(spec.size, pulses), chunks=(cs, pulses), dtype="float64",
                               fill_value=np.nan)
            for field, kind in LABEL_FIELDS.items():
                g.create_array(f"labels/{field}", shape=(spec.size,), chunks=(cs,), dtype=kind)
            g.create_array("scenario", shape=(spec.size,), chunks=(cs,), dtype=str)
            g.create_array("written", shape=(recipe.chunks(split),), chunks=(1,), dtype=bool, fill_value=False)
            g.create_array("checksums", shape=(recipe.chunks(split),), chunks=(1,), dtype=str)
        root.attrs["manifest"] = {
            "package": "gear-env",
            "package_version": _package_version(),
            "recipe_name": recipe.name,
            "recipe_text": recipe.text,
            "recipe_sha256": recipe.sha256,
            "seed": recipe.seed,
            "chunk_size": cs,
            "machines": None if recipe.machines is None else {"baseline_windows": recipe.machines.baseline_windows,
                                                              "windows": recipe.machines.windows},
            "splits": {name: s.size for name, s in recipe.splits.items()},
            "channels": list(sampler.channels),
            "sample_rate_Hz": sampler.sample_rate_Hz,
            "duration_s": sampler.duration_s,
            "features": {name: {"params": _jsonable(recipe.feature_params[name]), "shape": list(shapes[name][0]),
                                "axes": list(shapes[name][1])} for name in recipe.features},
            "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "complete": False,
        }
        return cls(path, root)

    def replace(self, target: Path) -> Store:
        """Move this complete store (built in ``staging_path(target)``) to ``target``, whose old content goes.

        Two renames in one folder: at no moment is there neither the old content nor the new store.
        """
        assert self.complete and self.path == staging_path(target), "only a complete staged store replaces"
        old = target.with_name(f".{target.name}.gear-env-old")
        shutil.rmtree(old, ignore_errors=True)
        target.rename(old)
        self.path.rename(target)
        shutil.rmtree(old)
        return Store.open(target, mode="r+")

    def has_chunk(self, split: str, chunk: int) -> bool:
        return bool(self.root[f"{split}/written"][chunk])

    def chunk_length(self, split: str, chunk: int) -> int:
        cs = self.manifest["chunk_size"]
        return min(cs, self.manifest["splits"][split] - chunk * cs)

    def write_chunk(self, split: str, chunk: int, data: dict[str, Any]) -> None:
        """Write one chunk's arrays and their checksums, then mark it written."""
        cs = self.manifest["chunk_size"]
        sl = slice(chunk * cs, chunk * cs + len(data["scenario"]))
        g = self.root[split]
        arrays: dict[str, np.ndarray] = {}
        for key, value in data.items():
            if key == "labels":
                for field, kind in LABEL_FIELDS.items():
                    column = [np.nan if lab[field] is None else lab[field] for lab in value]
                    arrays[f"labels/{field}"] = np.asarray(column, dtype=kind)
            elif key == "scenario":
                arrays["scenario"] = np.asarray(value, dtype=str)
            else:
                arrays[key] = np.asarray(value, dtype=g[key].dtype)
        for name, value in arrays.items():
            g[name][sl] = value
        g["checksums"][chunk] = json.dumps({name: _digest(value) for name, value in sorted(arrays.items())})
        g["written"][chunk] = True  # last: only now does the chunk count

    def verify(self, splits: list[str] | None = None, progress: Callable[[int, int], None] | None = None
               ) -> list[str]:
        """Every problem of the stored chunks, one line each (an empty list: all intact); ``progress(done,
        total)`` is called after each chunk, if given.

        Each written chunk's arrays are read back and compared with the checksums written with them: a
        damaged, truncated or deleted chunk file of any array (features, signals, labels, scenarios) is
        named, and so is a chunk whose written flag is gone from a store the manifest calls complete, a
        chunk whose checksums do not cover every array of its split (an emptied or edited entry), a split
        without checksums, and a store whose build has not finished.
        """
        problems = []
        manifest = self.manifest  # parsed once: each access reads the store's attributes
        cs, complete = manifest["chunk_size"], manifest["complete"]
        if not complete:
            missing = {s: n for s, n in self.missing_chunks().items() if n}
            problems.append(f"{self.path}: incomplete: the build has not finished ({missing} chunks not written); "
                            "rerun the build command to finish it")
        splits = splits or list(manifest["splits"])
        total = sum(-(-manifest["splits"][split] // cs) for split in splits)
        done = 0
        for split in splits:
            g = self.root[split]
            if "checksums" not in g:
                problems.append(f"{self.path}: {split}: no checksums (deleted, or built by a gear-env that did not "
                                "write them): rebuild it")
                continue
            # What each chunk's checksums must cover: every array of the split but its bookkeeping.
            required = {name for name, node in g.members(max_depth=None)
                        if hasattr(node, "shape") and name not in ("written", "checksums")}
            written, sums = g["written"][:], g["checksums"][:]
            for chunk in range(written.size):
                if progress:
                    progress(done, total)
                done += 1
                where = f"{self.path}: {split} chunk {chunk}"
                if not written[chunk]:
                    if complete:
                        problems.append(f"{where}: its written flag is missing, but the manifest says complete")
                    continue
                try:
                    expected = json.loads(str(sums[chunk]))
                except ValueError:
                    problems.append(f"{where}: its checksums are missing or unreadable")
                    continue
                uncovered = sorted(required - set(expected)) if isinstance(expected, dict) else sorted(required)
                if uncovered:
                    more = f" and {len(uncovered) - 3} more" if len(uncovered) > 3 else ""
                    problems.append(f"{where}: its checksums do not cover {', '.join(uncovered[:3])}{more} (an "
                                    "emptied or edited entry)")
                    continue
                sl = slice(chunk * cs, min((chunk + 1) * cs, manifest["splits"][split]))
                for name, digest in expected.items():
                    try:
                        ok = _digest(np.asarray(g[name][sl])) == digest
                    except Exception as err:  # noqa: BLE001 - whatever the codec raises, named below
                        problems.append(f"{where}: {name} cannot be read ({type(err).__name__}: {err})")
                        continue
                    if not ok:
                        problems.append(f"{where}: {name} is damaged (its checksum differs)")
        if progress:
            progress(total, total)
        return problems


    def missing_chunks(self) -> dict[str, int]:
        """Split -> number of chunks not yet written."""
        return {split: int((~self.root[f"{split}/written"][:]).sum()) for split in self.manifest["splits"]}

    def mark_complete(self) -> None:
        """Record the build as complete, if every chunk is written."""
        if any(self.missing_chunks().values()):
            return
        manifest = self.manifest
        if not manifest["complete"]:
            manifest["complete"] = True
            manifest["completed"] = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
            self.root.attrs["manifest"] = manifest

    @property
    def complete(self) -> bool:
        return bool(self.manifest["complete"])


def _digest(value: np.ndarray) -> str:
    """SHA-256 of an array's values (strings joined by NUL), as stored."""
    h = hashlib.sha256()
    if value.dtype.kind in "UOT":  # fixed-width, object or numpy 2 variable-width strings
        h.update("\0".join(str(v) for v in value.tolist()).encode())
    else:
        h.update(np.ascontiguousarray(value).tobytes())
    return h.hexdigest()


def staging_path(path: Path) -> Path:
    """Where ``--overwrite`` builds the store that replaces ``path``: a hidden folder beside it."""
    return path.with_name(f".{path.name}.gear-env-build")


def _jsonable(params: dict) -> dict:
    return json.loads(json.dumps(params, default=list))
