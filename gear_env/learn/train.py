"""Training and evaluating a ``FeatureClassifier`` on one stored feature of a built dataset."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from gear_env.data.read import FAULT_CLASSES, DatasetSplit
from gear_env.learn.metrics import classification_metrics
from gear_env.learn.models import FeatureClassifier, device
from gear_env.learn.saved import prepare

__all__ = ["load_split", "predict", "train_classifier"]

TARGETS = {"faulty": ("healthy", "faulty"), "fault_type": FAULT_CLASSES}


def load_split(path: str | Path, split: str, feature: str, target: str = "faulty"):
    """(inputs float32 (n, *shape), targets int64, class names, labels dict) of one split."""
    if target not in TARGETS:
        raise ValueError(f"target = {target!r} must be one of {list(TARGETS)}")
    data = DatasetSplit(path, split)
    raw = data.signals[:] if feature == "signals" else data.feature(feature)[:]  # raises if not stored
    params = data.store.manifest["features"][feature]["params"] if feature != "signals" else {}
    labels = data.labels()
    classes = TARGETS[target]
    if target == "faulty":
        y = labels["faulty"].astype(np.int64)
    else:
        y = np.array([classes.index(t) for t in labels["fault_type"]], dtype=np.int64)
    return prepare(raw, params.get("scale", "linear")), y, list(classes), labels


def independent_labels(y: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Labels that carry nothing of ``y``: within each true class, the labels are dealt in the proportions of the
    whole vector, at random places. A plain permutation leaves each true class a random majority of one label,
    which a model of well-separated classes learns, and its test accuracy then lands near 0 or 1, not 0.5."""
    y = np.asarray(y)
    pool = np.sort(y)
    out = np.empty_like(y)
    for c in np.unique(y):
        where = rng.permutation(np.flatnonzero(y == c))
        out[where] = pool[np.linspace(0, len(y) - 1, len(where)).round().astype(int)]
    return out


def predict(model: nn.Module, x: np.ndarray, batch_size: int = 256) -> np.ndarray:
    """Class probabilities (n, k) in float64, batch by batch, without gradients."""
    model.eval()
    dev = next(model.parameters()).device
    out = []
    with torch.no_grad():
        for s in range(0, len(x), batch_size):
            logits = model(torch.from_numpy(x[s: s + batch_size]).to(dev))
            out.append(torch.softmax(logits.double(), dim=1).cpu().numpy())
    return np.concatenate(out) if out else np.zeros((0, model.n_classes))


def train_classifier(dataset: str | Path, feature: str, *, target: str = "faulty", seed: int = 0, epochs: int = 15,
                     batch_size: int = 32, lr: float = 2e-3, train_split: str = "train",
                     eval_splits: tuple[str, ...] = (), shuffle_labels: bool = False,
                     log: Callable[[int, dict], None] | None = None) -> tuple[FeatureClassifier, dict[str, Any]]:
    """Train on ``train_split`` and evaluate on ``eval_splits``.

    Seeding is in one place: ``seed`` drives the weights' initialization and the batch order.
    ``shuffle_labels`` replaces the training labels by labels independent of the true ones
    (``independent_labels``: a control that must stay at chance).
    Returns the model (on the CPU) and a record: the config, per-epoch losses, samples/s and
    the metrics of every evaluated split.
    """
    for name, value in (("epochs", epochs), ("batch_size", batch_size)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} = {value!r} must be an integer >= 1")
    if not lr > 0:
        raise ValueError(f"lr = {lr!r} must be > 0")
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    x, y, classes, _ = load_split(dataset, train_split, feature, target)
    if shuffle_labels:
        y = independent_labels(y, rng)
    dev = device()
    model = FeatureClassifier(x.shape[1:], len(classes)).to(dev)
    optimizer = torch.optim.Adam(model.parameters(), lr=lr)
    loss_fn = nn.CrossEntropyLoss()
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    history = []
    t0 = time.perf_counter()
    for epoch in range(epochs):
        model.train()
        order = rng.permutation(len(x))
        total = 0.0
        for s in range(0, len(x), batch_size):
            idx = torch.from_numpy(order[s: s + batch_size])
            optimizer.zero_grad()
            loss = loss_fn(model(xt[idx].to(dev)), yt[idx].to(dev))
            loss.backward()
            optimizer.step()
            total += float(loss.detach()) * len(idx)
        history.append({"epoch": epoch, "loss": total / len(x)})
        if log:
            log(epoch, history[-1])
    seconds = time.perf_counter() - t0
    model = model.cpu()
    data = DatasetSplit(dataset, train_split)
    manifest = data.store.manifest
    gearbox = data.scenario(0).transmission.gearbox
    record: dict[str, Any] = {
        "config": {"dataset": str(dataset), "feature": feature, "target": target, "seed": seed, "epochs": epochs,
                   "batch_size": batch_size, "lr": lr, "train_split": train_split, "shuffle_labels": shuffle_labels,
                   "input_shape": list(x.shape[1:]), "classes": classes},
        # What a measured signal must match to be diagnosed with this model (gear_env.diagnose).
        "signal": {"feature_params": manifest["features"][feature]["params"] if feature != "signals" else None,
                   "sample_rate_Hz": manifest["sample_rate_Hz"],
                   "window_samples": int(round(manifest["duration_s"] * manifest["sample_rate_Hz"])),
                   "teeth": [gearbox.pinion_teeth, gearbox.wheel_teeth]},
        "parameters": sum(p.numel() for p in model.parameters()),
        "history": history,
        "train_samples_per_s": epochs * len(x) / seconds,
        "metrics": {},
    }
    for split in eval_splits:
        xe, ye, _, _ = load_split(dataset, split, feature, target)
        record["metrics"][split] = classification_metrics(predict(model, xe), ye, classes)
    return model, record
