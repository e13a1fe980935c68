"""The on-disk dataset: a Zarr v3 store, one group per split.

Layout (``DIR`` is the store)::

    DIR/zarr.json                        root attrs["manifest"]: package version, recipe text and
                                         sha256, seed, feature parameters, shapes, creation time,
                                         windows per machine and whether they share a fault
                                         (a recipe of machines, else null),
                                         complete (true only when every chunk is written);
                                         root attrs["checksums"]: SHA-256 of the manifest (but its
                                         complete/completed) and of every axes array
    DIR/axes/<feature>/<axis>            coordinate values of each feature axis (shared by splits)
    DIR/<split>/features/<feature>       float32 (n, channels, *shape), chunks of chunk_size samples
    DIR/<split>/signals                  float32 (n, channels, samples), if the recipe stores them
    DIR/<split>/tacho                    float64 (n, pulses): tachometer pulse times, NaN-padded (with signals)
    DIR/<split>/labels/<field>           one array per label (see ``LABEL_FIELDS``)
    DIR/<split>/scenario                 the full scenario JSON of each sample
    DIR/<split>/written                  bool per build chunk, set once the chunk is completely written
                                         (one Zarr chunk each: written atomically by Zarr's local store)
    DIR/<split>/checksums                per build chunk, JSON of the SHA-256 of each array's chunk

Every file in the store must be a regular file (``Store.open`` refuses a
FIFO, device or socket, on which a read would block or never end); what a
reader serves is verified against the checksums first (``DatasetSplit``).

A chunk of the build is exactly one Zarr chunk of every array along the
sample axis, so training reads whole chunks and parallel writers never share
a file.
"""

from __future__ import annotations

import dataclasses
import datetime
import functools
import hashlib
import json
import os
import shutil
import stat
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gear_env.data.recipe import Recipe, parse_recipe
from gear_env.features import featurize
from gear_env.files import regular_file

if TYPE_CHECKING:
    import zarr

__all__ = ["LABEL_FIELDS", "Store", "recover_swap", "tacho_capacity"]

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


def probe_shapes(recipe: Recipe) -> dict[str, tuple[tuple[int, ...], dict[str, np.ndarray]]]:
    """Per-sample shape (channels, *feature shape) and axes of every feature, from a probe signal (kept for
    the last few recipes: the build's estimate and its store ask for the same)."""
    return _probe(recipe.text)[0]


def probe_feature_seconds(recipe: Recipe) -> float:
    """CPU seconds the recipe's features take on one window (timed on the probe signal, after a first call
    that compiles or loads their kernels)."""
    return _probe(recipe.text)[1]


@functools.lru_cache(maxsize=4)
def _probe(text: str) -> tuple[dict[str, tuple[tuple[int, ...], dict[str, np.ndarray]]], float]:
    recipe = parse_recipe(text)
    sampler = next(iter(recipe.splits.values())).sampler
    n = int(round(sampler.duration_s * sampler.sample_rate_Hz))
    fs = sampler.sample_rate_Hz
    # Noise, not zeros: some features (the condition indicators) refuse a constant signal.
    x = np.random.default_rng(0).standard_normal((1, len(sampler.channels), n))
    # Pulses for the angle-domain features: the revolutions each needs, plus one, spread over the window.
    revs = max([p.get("revolutions") or 0 for p in recipe.feature_params.values()], default=0)
    tacho = np.linspace(0.0, (n - 1) / fs, revs + 2)
    features = featurize(recipe.features, x, fs, [tacho])
    start = time.process_time()
    featurize(recipe.features, x, fs, [tacho])
    seconds = time.process_time() - start
    return {name: (f.values.shape[1:], f.axes) for name, f in features.items()}, seconds  # per sample: channel first


MANIFEST_KEYS = ("package", "package_version", "recipe_name", "recipe_text", "recipe_sha256", "seed", "chunk_size",
                 "splits", "channels", "sample_rate_Hz", "duration_s", "features", "created", "complete")
"""The keys every dataset's manifest has from its creation on."""


class Store:
    """A dataset folder being built or read."""

    def __init__(self, path: Path, root: zarr.Group, files: dict[str, tuple[int, int]] | None = None):
        self.path = path
        self.root = root
        self.files = files if files is not None else _files(path)
        """Relative path -> (size, mtime in ns) of every file in the store when it was opened."""

    @property
    def manifest(self) -> dict:
        return dict(self.root.attrs["manifest"])

    @classmethod
    def open(cls, path: str | Path, mode: str = "r") -> Store:
        """Open an existing dataset (``ValueError`` if ``path`` is not one)."""
        path = Path(path)
        if not (path / "zarr.json").exists():
            old = swap_paths(path)[1]
            if not path.exists() and old.is_dir():
                raise ValueError(f"{path} does not exist: an interrupted --overwrite left its old content in {old}; "
                                 "rerun the build command to finish the swap")
            raise ValueError(f"{path} is not a gear-env dataset (no zarr.json)")
        regular_file(path / "zarr.json", "the dataset's metadata")
        files = _files(path)
        import zarr  # here, not at the top: ``import gear_env`` stays free of the storage layer

        try:
            root = zarr.open_group(str(path), mode=mode)
            manifest = root.attrs.get("manifest")
        except (ValueError, RecursionError, TypeError, KeyError) as err:  # zarr's parse of its JSON
            raise ValueError(f"{path / 'zarr.json'}: not the Zarr metadata of a gear-env dataset ("
                             f"{type(err).__name__}: {str(err)[:200]}): damaged or edited; rebuild it") from None
        if manifest is None:
            raise ValueError(f"{path} is a Zarr store but not a gear-env dataset (no manifest)")
        missing = [k for k in MANIFEST_KEYS if not isinstance(manifest, dict) or k not in manifest]
        if missing:
            raise ValueError(f"{path}: the dataset's manifest lacks {', '.join(missing)}: damaged or edited; rebuild "
                             "it (gear-env dataset build RECIPE --out DIR --overwrite)")
        return cls(path, root, files)

    def fingerprint(self, split: str) -> tuple:
        """(path, size, mtime) of every file a reader of ``split`` reads (the split, the axes, the root's
        metadata), as opened: a reader verified against one fingerprint re-verifies when it changes."""
        return tuple(sorted((name, *v) for name, v in self.files.items()
                            if name == "zarr.json" or name.startswith((f"{split}/", "axes/"))))

    @classmethod
    def create_or_resume(cls, path: Path, recipe: Recipe, *, overwrite: bool) -> Store:
        """The store for ``recipe`` at ``path``: resumed if it was begun from the same recipe.

        With ``overwrite``, a dataset of another recipe (or a damaged one) is left as it is: the new store is
        built in its staging folder beside it (``staging_path``, resumed there like any store) and takes its
        place only once complete (``replace``), so a failed or interrupted build loses nothing. A folder
        that holds anything but a gear-env dataset is never replaced: the user's files are not ours to delete.
        """
        if path.exists() and not path.is_dir():
            raise ValueError(f"--out = {path} is a file, not a dataset folder")
        if path.is_dir() and any(path.iterdir()):
            if not _is_dataset(path):
                raise ValueError(f"--out = {path} holds files that are not a gear-env dataset; --overwrite replaces "
                                 "only a dataset: choose another folder, or empty this one yourself")
            try:
                existing = cls.open(path, mode="r+")
            except ValueError:
                if not overwrite:
                    raise ValueError(f"--out = {path} holds a damaged gear-env dataset; pass --overwrite to replace "
                                     "it") from None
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
        shapes = probe_shapes(recipe)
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
            "machines": None if recipe.machines is None else dataclasses.asdict(recipe.machines),
            "splits": {name: s.size for name, s in recipe.splits.items()},
            "channels": list(sampler.channels),
            "sample_rate_Hz": sampler.sample_rate_Hz,
            "duration_s": sampler.duration_s,
            "features": {name: {"params": _jsonable(recipe.feature_params[name]), "shape": list(shapes[name][0]),
                                "axes": list(shapes[name][1])} for name in recipe.features},
            "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "complete": False,
        }
        root.attrs["checksums"] = {"manifest": _manifest_digest(root.attrs["manifest"])} | {
            name: _digest(np.asarray(root[name][:])) for name in _axes_arrays(root)}
        return cls(path, root)

    def replace(self, target: Path) -> Store:
        """Move this complete store (built in ``staging_path(target)``) to ``target``, whose old content goes.

        Two renames in one folder: at no moment is there neither the old content nor the new store, and a
        swap interrupted between them is finished by the next build (``recover_swap``).
        """
        staged, old = swap_paths(target)
        assert self.complete and self.path == staged, "only a complete staged store replaces"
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
        without checksums, and a store whose build has not finished. The manifest and the axes arrays are
        checked against the store's own checksums (``root.attrs["checksums"]``), whatever the splits.
        """
        problems = self._verify_root()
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


    def _verify_root(self) -> list[str]:
        """The problems of the manifest and the axes arrays against the root's checksums."""
        sums = self.root.attrs.get("checksums")
        if not isinstance(sums, dict):
            return [f"{self.path}: no checksums of its manifest and axes (deleted, or built by a gear-env that did "
                    "not write them): rebuild it"]
        problems = []
        if sums.get("manifest") != _manifest_digest(self.manifest):
            problems.append(f"{self.path}: the manifest is edited or damaged (its checksum differs)")
        arrays = _axes_arrays(self.root)
        for name in sorted(set(arrays) | {k for k in sums if k != "manifest"}):
            if name not in sums:
                problems.append(f"{self.path}: {name} is not covered by the checksums (an added or renamed array)")
            elif name not in arrays:
                problems.append(f"{self.path}: {name} is missing")
            else:
                try:
                    ok = _digest(np.asarray(self.root[name][:])) == sums[name]
                except Exception as err:  # noqa: BLE001 - whatever the codec raises, named here
                    problems.append(f"{self.path}: {name} cannot be read ({type(err).__name__}: {err})")
                    continue
                if not ok:
                    problems.append(f"{self.path}: {name} is damaged (its checksum differs)")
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


def recover_swap(target: Path) -> str | None:
    """Finish an ``--overwrite`` swap (``Store.replace``) that was interrupted, saying what was done (None:
    there was none). Between its renames the target is gone, its old content in the ``old`` folder and the
    complete new store in the staged one: the new store is moved in; without it, the old content is put
    back. After them only the old folder is left: it is removed."""
    staged, old = swap_paths(target)
    if not old.is_dir():
        return None
    if target.exists():
        shutil.rmtree(old)
        return f"removed {old}, the old content of {target} that an interrupted --overwrite left behind"
    try:
        complete = Store.open(staged).complete
    except ValueError:
        complete = False
    if complete:
        staged.rename(target)
        shutil.rmtree(old)
        return (f"finished an interrupted --overwrite: the complete new dataset moved from {staged} to {target}, "
                "its old content removed")
    old.rename(target)
    return f"an interrupted --overwrite had moved {target} to {old} without a complete new store: put it back"


def _is_dataset(path: Path) -> bool:
    """Whether ``path`` holds a gear-env dataset, even a damaged one: its root metadata names the package."""
    meta = path / "zarr.json"
    try:
        if not stat.S_ISREG(meta.stat().st_mode):
            return False
        attrs = json.loads(meta.read_bytes()).get("attributes", {})
    except (OSError, ValueError, RecursionError, AttributeError):
        return False
    manifest = attrs.get("manifest") if isinstance(attrs, dict) else None
    return isinstance(manifest, dict) and manifest.get("package") == "gear-env"


def _manifest_digest(manifest: dict) -> str:
    """SHA-256 of the manifest as it was created: ``complete`` and ``completed`` change when the build ends."""
    fixed = {k: v for k, v in manifest.items() if k not in ("complete", "completed")}
    return hashlib.sha256(json.dumps(fixed, sort_keys=True).encode()).hexdigest()


def _axes_arrays(root: zarr.Group) -> list[str]:
    """The paths of the coordinate arrays (``axes/<feature>/<axis>``)."""
    if "axes" not in root:
        return []
    return sorted(f"axes/{name}" for name, node in root["axes"].members(max_depth=None) if hasattr(node, "shape"))


def _files(path: Path) -> dict[str, tuple[int, int]]:
    """Relative path -> (size, mtime in ns) of every file under ``path``; ``ValueError`` for an entry that
    is not a regular file or a folder (a read would block on a FIFO, or never end on a device) and for a
    symbolic link to a folder (which could loop)."""
    out = {}
    for folder, dirs, names in os.walk(path):
        here = Path(folder)
        for d in dirs:
            if (here / d).is_symlink():
                raise ValueError(f"{here / d} is a symbolic link to a folder inside the dataset {path}: copy the "
                                 "folder in, or rebuild the dataset")
        for name in names:
            try:
                st = (here / name).stat()
            except OSError as err:
                raise ValueError(f"{here / name}: {err.strerror or err} (in the dataset {path})") from None
            if not stat.S_ISREG(st.st_mode):
                raise ValueError(f"{here / name} is not a regular file (in the dataset {path}): damaged or edited; "
                                 "rebuild it")
            out[str((here / name).relative_to(path))] = (st.st_size, st.st_mtime_ns)
    return out


def staging_path(path: Path) -> Path:
    """Where ``--overwrite`` builds the store that replaces ``path``: a hidden folder beside it."""
    return swap_paths(path)[0]


def swap_paths(path: Path) -> tuple[Path, Path]:
    """(staged, old): the hidden folders beside ``path`` in which ``--overwrite`` builds the new store and,
    during the swap, keeps the old content."""
    return path.with_name(f".{path.name}.gear-env-build"), path.with_name(f".{path.name}.gear-env-old")


def _jsonable(params: dict) -> dict:
    return json.loads(json.dumps(params, default=list))
