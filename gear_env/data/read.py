"""Reading built datasets: a numpy accessor and a torch ``Dataset``.

Both read lazily from the Zarr store: only the chunks an index touches are
loaded (the last chunk read is kept, so sequential reads decode each chunk
once).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from gear_env.data.store import LABEL_FIELDS, Store
from gear_env.physics.faults import FAULT_KINDS
from gear_env.scenario import Scenario

__all__ = ["FAULT_CLASSES", "DatasetSplit", "GearDataset", "machine_windows", "open_split", "summary"]

FAULT_CLASSES = ("healthy", *FAULT_KINDS)
"""Class order of the ``fault_type`` target: healthy, crack, spall, breakage, wear."""


_VERIFIED: dict[tuple[Path, str], tuple] = {}
"""Split -> the fingerprint (``Store.fingerprint``) of its files when this process last checked them against
their checksums: a split whose files changed since (size or modification time) is checked again."""


class DatasetSplit:
    """One split of a built dataset, read lazily.

    Attributes:
        store: the dataset.
        name: the split.
    """

    def __init__(self, path: str | Path, split: str, *, require_complete: bool = True):
        self.store = Store.open(path)
        splits = self.store.manifest["splits"]
        if split not in splits:
            raise ValueError(f"split = {split!r} is not in the dataset {path}; it has {list(splits)}")
        if require_complete and not self.store.complete:
            raise ValueError(f"the dataset {path} is not completely built ({self.store.missing_chunks()} chunks "
                             "missing); rerun the build command to finish it, or pass require_complete=False")
        # Each chunk read back against its checksums, once per process and split until its files change: a
        # damaged store, or one whose checksums are gone or do not cover its arrays, is refused, never served.
        key, fingerprint = (Path(path).resolve(), split), self.store.fingerprint(split)
        if _VERIFIED.get(key) != fingerprint:
            problems = [p for p in self.store.verify([split]) if require_complete or ": incomplete: " not in p]
            if problems:
                more = f" (and {len(problems) - 3} more)" if len(problems) > 3 else ""
                raise ValueError("the dataset is damaged: " + "; ".join(problems[:3]) + more +
                                 "; rebuild it (`gear-env dataset info --verify` lists every problem)")
            _VERIFIED[key] = fingerprint
        self.name = split
        self.group = self.store.root[split]

    def __len__(self) -> int:
        return int(self.store.manifest["splits"][self.name])

    @property
    def feature_names(self) -> list[str]:
        return list(self.store.manifest["features"])

    def feature(self, name: str):
        """The Zarr array of a feature, (n, channels, *shape) float32: index it to read."""
        if name not in self.feature_names:
            raise ValueError(f"feature = {name!r} is not stored; the dataset has {self.feature_names}")
        return self.group[f"features/{name}"]

    def axes(self, name: str) -> dict[str, np.ndarray]:
        """Coordinate values of the feature's axes."""
        self.feature(name)
        names = self.store.manifest["features"][name]["axes"]
        return {axis: self.store.root[f"axes/{name}/{axis}"][:] for axis in names}

    @property
    def signals(self):
        """The Zarr array of the raw signals (n, channels, samples), if the recipe stored them."""
        if "signals" not in self.group:
            raise ValueError(f"the dataset {self.store.path} does not store the raw signals (store_signals = false)")
        return self.group["signals"]

    def tacho(self, i: int) -> np.ndarray:
        """Tachometer pulse times [s] of sample i (stored with the signals)."""
        self.signals  # noqa: B018 - raises if the signals (and so the tachometer) are not stored
        t = self.group["tacho"][i]
        return t[np.isfinite(t)]

    def labels(self) -> dict[str, np.ndarray]:
        """Every label field, loaded (see ``LABEL_FIELDS``)."""
        return {field: self.group[f"labels/{field}"][:] for field in LABEL_FIELDS}

    def scenario(self, i: int) -> Scenario:
        """The full scenario of sample i."""
        return Scenario.from_json(str(self.group["scenario"][i]))

    def histories(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(indices of the later windows of a split of machines, (later windows, k) indices of the first k
        baseline windows of each one's machine); refused for a dataset without machines or fewer baseline
        windows per machine than k."""
        machines = self.store.manifest.get("machines")
        if machines is None or k > machines["baseline_windows"]:
            have = "no machines" if machines is None else f"{machines['baseline_windows']} per machine"
            raise ValueError(f"baseline = {k} needs a dataset of machines with at least that many baseline windows "
                             f"per machine; {self.store.path} has {have}")
        labels = self.labels()
        groups = machine_windows(labels)
        later = np.concatenate([rows for _, rows in groups.values()])
        return later, np.stack([groups[int(labels["machine"][i])][0][:k] for i in later])


class GearDataset:
    """A torch ``Dataset`` of one feature and one target of a built split.

    Args:
        path: the dataset folder.
        split: e.g. ``"train"``.
        feature: a stored feature (``"swvd"``, ``"spectrum"``, ...) or ``"signals"``.
        target: ``"faulty"`` (0/1: a local tooth fault), ``"worn"`` (0/1: distributed wear), ``"fault_type"``
            (index in ``FAULT_CLASSES``), or ``"severity"`` (float).
        transform, target_transform: applied to the float32 tensor and the target.
        baseline: k > 0 (a dataset of machines): items are the later windows, each served with the first k
            baseline windows of its machine.

    Items are ``(x, y)``: ``x`` a float32 tensor (channels, *shape), ``y`` an int64
    (or float32 for severity) tensor; with ``baseline = k``, ``((x, b), y)`` with ``b`` the (k, channels,
    *shape) baseline windows (``transform`` applied to each). Reading opens the store lazily, so the
    dataset can be sent to ``DataLoader`` worker processes.
    """

    def __init__(self, path: str | Path, split: str = "train", feature: str = "swvd", target: str = "faulty",
                 transform: Callable | None = None, target_transform: Callable | None = None, baseline: int = 0):
        if target not in ("faulty", "worn", "fault_type", "severity"):
            raise ValueError(f"target = {target!r} must be 'faulty', 'worn', 'fault_type' or 'severity'")
        split_data = DatasetSplit(path, split)
        if feature != "signals":
            split_data.feature(feature)
        else:
            split_data.signals  # noqa: B018 - raises if absent
        labels = split_data.labels()
        if isinstance(baseline, bool) or not isinstance(baseline, int) or baseline < 0:
            raise ValueError(f"baseline = {baseline!r} must be an integer >= 0")
        self.rows = np.arange(len(split_data))
        self.history: np.ndarray | None = None
        if baseline:
            self.rows, self.history = split_data.histories(baseline)
            labels = {k: v[self.rows] for k, v in labels.items()}
        if target == "fault_type":
            self.targets = np.array([FAULT_CLASSES.index(t) for t in labels["fault_type"]], dtype=np.int64)
        elif target in ("faulty", "worn"):
            self.targets = labels[target].astype(np.int64)
        else:
            self.targets = labels["severity"].astype(np.float32)
        self.path, self.split, self.feature, self.target = str(path), split, feature, target
        self.transform, self.target_transform = transform, target_transform
        self._array = None
        self._cache: tuple[int, np.ndarray] | None = None

    def __len__(self) -> int:
        return len(self.targets)

    def _chunk(self, i: int) -> np.ndarray:
        if self._array is None:
            group = Store.open(self.path).root[self.split]
            self._array = group["signals"] if self.feature == "signals" else group[f"features/{self.feature}"]
        size = self._array.chunks[0]
        c = i // size
        if self._cache is None or self._cache[0] != c:
            self._cache = (c, self._array[c * size: (c + 1) * size])
        return self._cache[1][i - c * size]

    def __getitem__(self, i: int) -> tuple[Any, Any]:
        import torch

        if not -len(self) <= i < len(self):
            raise IndexError(f"index {i} is out of range for {len(self)} samples")
        i %= len(self)
        y = torch.as_tensor(self.targets[i])
        if self.target_transform is not None:
            y = self.target_transform(y)
        x = self._tensor(int(self.rows[i]))
        if self.history is None:
            return x, y
        return (x, torch.stack([self._tensor(int(j)) for j in self.history[i]])), y

    def _tensor(self, row: int):
        import torch

        x = torch.from_numpy(np.array(self._chunk(row), dtype=np.float32))
        return x if self.transform is None else self.transform(x)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_array"], state["_cache"] = None, None  # reopened in the worker
        return state


def machine_windows(labels: dict[str, np.ndarray]) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Machine index -> (indices of its baseline windows, indices of its later windows), from a split's
    labels (``DatasetSplit.labels``); refused for a dataset without machines."""
    machine, baseline = labels["machine"], labels["baseline"].astype(bool)
    if (machine < 0).all():
        raise ValueError("the dataset has no machines (label machine = -1): build a recipe with a [machines] "
                         "table to have baseline windows")
    out = {}
    for m in np.unique(machine[machine >= 0]):
        own = machine == m
        b, later = np.flatnonzero(own & baseline), np.flatnonzero(own & ~baseline)
        unhealthy = labels["faulty"][b] | labels["worn"][b]
        if unhealthy.any():
            raise ValueError(f"machine {int(m)}'s baseline holds {int(unhealthy.sum())} faulty or worn windows: a "
                             "baseline must be healthy")
        out[int(m)] = (b, later)
    return out


def open_split(path: str | Path, split: str) -> DatasetSplit:
    """The numpy accessor of one split of a complete dataset."""
    return DatasetSplit(path, split)


def summary(path: str | Path, progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Sizes, completeness, class balance, load families and severities, per split (written chunks only).

    ``progress(done, total)`` is called as the label arrays are read (splits x fields), if given.
    """
    store = Store.open(path)
    m = store.manifest
    missing = store.missing_chunks()
    out: dict[str, Any] = {"path": str(path), "recipe": m["recipe_name"], "recipe_sha256": m["recipe_sha256"],
                           "complete": store.complete, "features": {k: v["shape"] for k, v in m["features"].items()},
                           "splits": {}}
    cs = m["chunk_size"]
    for split, size in m["splits"].items():
        g = store.root[split]
        written = np.repeat(g["written"][:], cs)[:size]
        labels = {}
        for field in LABEL_FIELDS:
            try:
                labels[field] = g[f"labels/{field}"][:][written]
            except Exception as err:  # noqa: BLE001 - whatever the codec or store raises, named here
                raise ValueError(f"{path}: {split}/labels/{field} cannot be read ({type(err).__name__}: "
                                 f"{str(err)[:200]}): the dataset is damaged; gear-env dataset info {path} "
                                 "--verify lists every problem") from None
            if progress:
                progress(len(out["splits"]) * len(LABEL_FIELDS) + len(labels), len(m["splits"]) * len(LABEL_FIELDS))
        faulty = labels["severity"][labels["faulty"]]
        out["splits"][split] = {
            "size": size,
            "written": int(written.sum()),
            "missing_chunks": missing[split],
            "faulty": int(labels["faulty"].sum()),
            "healthy": int((~labels["faulty"]).sum()),
            "worn": int(labels["worn"].sum()),
            "fault_types": dict(Counter(labels["fault_type"].tolist())),
            "load_families": dict(Counter(labels["load_family"].tolist())),
            "load_frequency_Hz": _range(labels["load_frequency_Hz"]),
            "severity": _range(faulty),
            "load_fraction": _range(labels["load_fraction"]),
            "detectability_dB": _range(labels["detectability_dB"]),
        }
    return out


def _range(x: np.ndarray) -> list[float] | None:
    x = x[np.isfinite(x)]
    return None if x.size == 0 else [float(x.min()), float(np.median(x)), float(x.max())]
