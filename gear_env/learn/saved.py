"""Saved classifiers: the folder ``save_model`` writes, read and run without torch.

A model folder holds ``weights.npz`` (the network's parameters as float32
arrays, under the names of torch's ``state_dict``) and ``config.json`` (the
training record: feature, input shape, classes, what a signal must match).
``load_model`` reads both and returns a ``SavedClassifier``, which runs
``FeatureClassifier``'s forward pass in numpy. Diagnosing a record from the
shell therefore never imports torch, which alone costs 1.5 s of a
`gear-env diagnose` run of about 4 s (docs/performance.md); training stays in
torch (``gear_env.learn.train``). ``tests/test_saved.py`` checks the numpy pass
against torch's on both architectures, sizes that do not divide the pooling
grids included, to 1e-5 in probability (float32 sums in another order).
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from gear_env.files import parse_json, read_text, regular_file

__all__ = ["SavedClassifier", "load_model", "load_record", "prepare", "save_model"]

WEIGHTS = "weights.npz"
CONFIG = "config.json"

_RECORD_KEYS = {"config": ("input_shape", "classes"),
                "signal": ("feature_params", "sample_rate_Hz", "teeth", "window_samples")}
"""What ``load_model``'s callers read from a record."""


def prepare(x: np.ndarray, scale: str) -> np.ndarray:
    """Network input of a batch (n, *shape): log10 magnitude for linear-scale features (dB ones are
    logarithmic already), then zero mean and unit deviation per sample."""
    x = np.asarray(x, dtype=np.float64)
    if scale != "dB":
        top = np.abs(x).reshape(len(x), -1).max(axis=1).reshape((-1,) + (1,) * (x.ndim - 1))
        x = np.log10(np.maximum(np.abs(x), 1e-9 * np.maximum(top, 1e-300)))
    axes = tuple(range(1, x.ndim))
    std = x.std(axis=axes, keepdims=True)
    return ((x - x.mean(axis=axes, keepdims=True)) / np.where(std > 0, std, 1.0)).astype(np.float32)


def weight_shapes(input_shape: tuple[int, ...], n_classes: int) -> dict[str, tuple[int, ...]]:
    """Every parameter of ``FeatureClassifier(input_shape, n_classes)`` and its shape, by ``state_dict`` name."""
    c = input_shape[0]
    if len(input_shape) == 3:
        body = {"body.1": (16, c, 3, 3), "body.4": (32, 16, 3, 3), "body.7": (32, 32, 3, 3)}
        width = 32 * 16
    else:
        body = {"body.2": (160, c * 128), "body.4": (64, 160)}
        width = 64
    layers = body | {"head.0": (32, width), "head.2": (n_classes, 32)}
    shapes = {}
    for name, shape in layers.items():
        shapes[f"{name}.weight"] = shape
        shapes[f"{name}.bias"] = shape[:1]
    return shapes


def save_model(model, out: str | Path, record: dict[str, Any]) -> None:
    """``weights.npz`` (the parameters of a ``FeatureClassifier``) and ``config.json`` (the record, metrics
    included) into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    weights = {k: v.detach().cpu().numpy().astype(np.float32) for k, v in model.state_dict().items()}
    with open(out / WEIGHTS, "wb") as f:
        np.savez(f, **weights)
    (out / CONFIG).write_text(json.dumps(record, indent=2) + "\n")


def load_record(out: str | Path) -> dict[str, Any]:
    """The record (``config.json``) ``save_model`` wrote into ``out``, checked to hold what callers read, without
    reading the weights; ``ValueError`` naming the file when a file is missing or the record damaged."""
    out = Path(out)
    if not (out / WEIGHTS).exists() or not (out / CONFIG).exists():
        old = " (model.pt is the format before weights.npz: retrain)" if (out / "model.pt").is_file() else ""
        raise ValueError(f"{out} holds no saved model ({WEIGHTS} and {CONFIG}){old}")
    regular_file(out / WEIGHTS, "the model's weights")
    record = parse_json(read_text(out / CONFIG, "the model's record"), f"{out / CONFIG} (the record save_model writes)")
    for section, keys in _RECORD_KEYS.items():
        missing = [k for k in keys if not isinstance(record, dict) or not isinstance(record.get(section), dict)
                   or k not in record[section]]
        if missing:
            raise ValueError(f"{out / CONFIG} lacks {section}.{', '.join(missing)}: not a record save_model "
                             "wrote (or an edited one); retrain or restore it")
    _check_values(out / CONFIG, record)
    return record


def _integer(value: Any, low: int, high: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and low <= value <= high


def _check_values(path: Path, record: dict[str, Any]) -> None:
    """Every value callers read, of its type and in its range (an edited record would otherwise divide by
    zero, or size arrays from a string, deep inside the diagnosis)."""
    cfg, sig = record["config"], record["signal"]
    shape, classes = cfg["input_shape"], cfg["classes"]
    rate, teeth, window, params = sig["sample_rate_Hz"], sig["teeth"], sig["window_samples"], sig["feature_params"]
    checks = [
        ("config.input_shape", shape, isinstance(shape, list) and len(shape) in (2, 3)
         and all(_integer(s, 1, 1 << 20) for s in shape), "2 or 3 positive integers"),
        ("config.classes", classes, isinstance(classes, list) and len(classes) >= 2
         and all(isinstance(c, str) for c in classes) and len(set(classes)) == len(classes),
         "2 or more distinct class names"),
        ("signal.sample_rate_Hz", rate, isinstance(rate, int | float) and not isinstance(rate, bool)
         and 0 < rate <= 1e7, "a number of Hz in (0, 1e7]"),
        ("signal.teeth", teeth, isinstance(teeth, list) and len(teeth) == 2
         and all(_integer(z, 1, 10000) for z in teeth), "two tooth counts (pinion, wheel), integers 1 .. 10000"),
        ("signal.window_samples", window, _integer(window, 16, 10**8), "an integer 16 .. 1e8"),
        ("signal.feature_params", params, params is None or isinstance(params, dict)
         and isinstance(params.get("kind"), str), "None or a table with the feature's kind"),
    ]
    for field, value, ok, allowed in checks:
        if not ok:
            raise ValueError(f"{path}: {field} = {value!r} must be {allowed}: not a record save_model wrote (or an "
                             "edited one); retrain or restore it")


def load_model(out: str | Path) -> tuple[SavedClassifier, dict[str, Any]]:
    """The classifier and record ``save_model`` wrote into ``out``; ``ValueError`` naming the file when one is
    missing, damaged or not this model's."""
    out = Path(out)
    record = load_record(out)
    cfg = record["config"]
    input_shape = tuple(int(s) for s in cfg["input_shape"])
    expected = weight_shapes(input_shape, len(cfg["classes"]))
    path = out / WEIGHTS
    try:
        with np.load(path, allow_pickle=False) as stored:
            weights = {k: stored[k] for k in stored.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        raise ValueError(f"{path} cannot be read as this model's weights ({type(err).__name__}: "
                         f"{str(err)[:200]}): truncated or from another model") from None
    found = {k: v.shape for k, v in weights.items()}
    if found != expected:
        raise ValueError(f"{path} cannot be read as this model's weights: it holds {found}, a model of input "
                         f"{list(input_shape)} and {len(cfg['classes'])} classes has {expected}")
    return SavedClassifier(input_shape, weights), record


class SavedClassifier:
    """``FeatureClassifier``'s forward pass in numpy, on the weights ``save_model`` wrote.

    Args:
        input_shape: one sample's shape, (channels, n) or (channels, F, T).
        weights: float32 arrays by ``state_dict`` name (``weight_shapes``).
    """

    def __init__(self, input_shape: tuple[int, ...], weights: dict[str, np.ndarray]):
        self.input_shape = tuple(input_shape)
        self.weights = {k: np.asarray(v, dtype=np.float32) for k, v in weights.items()}

    def predict_proba(self, x: np.ndarray) -> np.ndarray:
        """Class probabilities (n, k) in float64 of a batch ``x`` (n, *input_shape) of ``prepare``'s inputs."""
        x = np.asarray(x, dtype=np.float32)
        if x.shape[1:] != self.input_shape:
            raise ValueError(f"inputs of shape {x.shape[1:]}; the model takes {self.input_shape}")
        w = self.weights
        if len(self.input_shape) == 3:
            h = _adaptive_mean(_adaptive_mean(x, 2, 32), 3, 32)
            h = _max_pool2(_relu(_conv3x3(h, w["body.1.weight"], w["body.1.bias"])))
            h = _max_pool2(_relu(_conv3x3(h, w["body.4.weight"], w["body.4.bias"])))
            h = _relu(_conv3x3(h, w["body.7.weight"], w["body.7.bias"]))
            h = _adaptive_mean(_adaptive_mean(h, 2, 4), 3, 4).reshape(len(x), -1)
        else:
            h = _adaptive_mean(x, 2, 128).reshape(len(x), -1)
            h = _relu(_linear(h, w["body.2.weight"], w["body.2.bias"]))
            h = _relu(_linear(h, w["body.4.weight"], w["body.4.bias"]))
        logits = _linear(_relu(_linear(h, w["head.0.weight"], w["head.0.bias"])), w["head.2.weight"],
                         w["head.2.bias"]).astype(np.float64)
        # torch's predict: softmax of the float32 logits in float64.
        e = np.exp(logits - logits.max(axis=1, keepdims=True))
        return e / e.sum(axis=1, keepdims=True)


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0, dtype=np.float32)


def _linear(x: np.ndarray, weight: np.ndarray, bias: np.ndarray) -> np.ndarray:
    return x @ weight.T + bias


def _adaptive_mean(x: np.ndarray, axis: int, size: int) -> np.ndarray:
    """torch's adaptive average pooling along one axis: output i averages inputs floor(i L / size) to
    ceil((i + 1) L / size) - 1 (the 2-D pooling is this along each axis in turn: a rectangle's mean is the mean
    of its rows' means)."""
    n = x.shape[axis]
    i = np.arange(size)
    start, stop = (i * n) // size, -((-(i + 1) * n) // size)
    total = np.cumsum(x, axis=axis, dtype=np.float64)
    total = np.concatenate([np.zeros_like(np.take(total, [0], axis=axis)), total], axis=axis)
    shape = [1] * x.ndim
    shape[axis] = size
    mean = (np.take(total, stop, axis=axis) - np.take(total, start, axis=axis)) / (stop - start).reshape(shape)
    return mean.astype(np.float32)


def _conv3x3(x: np.ndarray, weight: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """3 x 3 convolution (torch's cross-correlation), zero padding 1: (n, c, H, W) -> (n, o, H, W)."""
    n, c, height, width = x.shape
    padded = np.pad(x, ((0, 0), (0, 0), (1, 1), (1, 1)))
    patches = np.lib.stride_tricks.sliding_window_view(padded, (3, 3), axis=(2, 3))  # (n, c, H, W, 3, 3)
    columns = patches.transpose(0, 2, 3, 1, 4, 5).reshape(n * height * width, c * 9)
    out = columns @ weight.reshape(len(weight), -1).T + bias
    return out.reshape(n, height, width, -1).transpose(0, 3, 1, 2)


def _max_pool2(x: np.ndarray) -> np.ndarray:
    """2 x 2 max pooling, stride 2, an odd last row or column dropped (torch's default floor mode)."""
    n, c, height, width = x.shape
    x = x[:, :, : height // 2 * 2, : width // 2 * 2]
    return x.reshape(n, c, height // 2, 2, width // 2, 2).max(axis=(3, 5))
