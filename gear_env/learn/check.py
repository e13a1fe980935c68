"""Is a recipe learnable? A fast baseline on a built dataset, before anyone trusts a model trained on it.

``check_dataset`` trains gradient-boosted trees (scikit-learn's ``HistGradientBoostingClassifier``) on
the stored features that a condition-monitoring engineer would start from: the condition indicators
and the order spectrum where the recipe stores them (else the spectrum, else every feature), each
flattened, linear-scale ones as log10 of their magnitude. It fits the training split's ``faulty`` label
(a local tooth fault) and scores an evaluation split: balanced accuracy at p = 0.5 and the AUC, each with
a 95 % window-bootstrap interval (the evaluation windows resampled with replacement), the detection rate
per fault kind and per detectability bin (``gear_env.detectability``), and the false-alarm rate.

The verdict: ``"separable"`` when the balanced accuracy's interval lies above ``SEPARABLE_BA``;
``"not separable"`` when the balanced accuracy itself is at most ``SEPARABLE_BA + 0.05``: a baseline that
sees the whole order spectrum and every standard indicator cannot tell the faults from healthy windows,
and a deep model trained on the recipe will mostly learn its nuisances; ``"undecided"`` otherwise (the
interval is too wide to tell: score more windows).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from gear_env.data.read import DatasetSplit
from gear_env.learn.baseline import log_scale
from gear_env.learn.metrics import auc

__all__ = ["DETECTABILITY_EDGES_DB", "SEPARABLE_BA", "balanced_accuracy", "bootstrap_scores", "check_dataset",
           "feature_matrix"]

SEPARABLE_BA = 0.6
"""Lowest balanced accuracy (the bootstrap interval's lower end) of a recipe called separable."""

PREFERRED = ("indicators", "order")
"""Feature kinds the baseline reads where the recipe stores them."""

DETECTABILITY_EDGES_DB = (-np.inf, -10.0, 0.0, 10.0, np.inf)
"""Detectability bins of the report [dB]."""


def _chosen(path: str | Path, split: DatasetSplit, features: list[str] | None) -> list[str]:
    stored = split.store.manifest["features"]
    if features:
        unknown = [f for f in features if f not in stored]
        if unknown:
            raise ValueError(f"features = {unknown} are not stored in {path}; stored: {', '.join(stored) or 'none'}")
        return list(features)
    if not stored:
        raise ValueError(f"{path} stores no features: the check needs at least one (add one to the recipe)")
    kinds = {name: spec["params"]["kind"] for name, spec in stored.items()}
    for wanted in (PREFERRED, ("spectrum",)):
        names = [name for name, kind in kinds.items() if kind in wanted]
        if names:
            return names
    return list(stored)


def feature_matrix(split: DatasetSplit, names: list[str]) -> np.ndarray:
    """(n, d) float64: the named features of a split, flattened side by side (linear-scale ones as log10)."""
    features = split.store.manifest["features"]
    return np.concatenate([log_scale(split.feature(name)[:], features[name]["params"].get("scale", "linear"))
                           for name in names], axis=1)


def _interval(values: np.ndarray) -> list[float]:
    finite = values[np.isfinite(values)]
    return [float(np.percentile(finite, 2.5)), float(np.percentile(finite, 97.5))] if finite.size else [np.nan] * 2


def balanced_accuracy(p: np.ndarray, y: np.ndarray) -> float:
    """The mean of the healthy and the faulty recall, deciding faulty where p > 0.5 (NaN with one class)."""
    if y.all() or not y.any():
        return np.nan
    pred = p > 0.5
    return 0.5 * (float(pred[y].mean()) + float((~pred[~y]).mean()))


def bootstrap_scores(p: np.ndarray, y: np.ndarray, resamples: int = 1000, seed: int = 0) -> dict[str, Any]:
    """Balanced accuracy (faulty where ``p`` > 0.5) and AUC of p(faulty) ``p`` against the bool labels ``y``,
    each with its 95 % interval over ``resamples`` bootstrap resamples of the windows, and the false-alarm
    rate."""
    draws = np.random.default_rng(seed).integers(0, len(y), size=(resamples, len(y)))
    ba = np.array([balanced_accuracy(p[i], y[i]) for i in draws])
    aucs = np.array([auc(p[i], y[i]) if 0 < y[i].sum() < len(i) else np.nan for i in draws], dtype=float)
    return {"balanced_accuracy": balanced_accuracy(p, y), "balanced_accuracy_95": _interval(ba),
            "auc": auc(p, y), "auc_95": _interval(aucs),
            "false_alarm_rate": float((p[~y] > 0.5).mean()) if (~y).any() else np.nan}


def check_dataset(path: str | Path, *, features: list[str] | None = None, train: str = "train",
                  evaluate: str | None = None, bootstrap: int = 1000, seed: int = 0) -> dict[str, Any]:
    """The learnability check of a built dataset (see the module docstring); ``evaluate`` defaults to the
    ``validation`` split, else ``test``. Returns a JSON-ready dict."""
    from sklearn.ensemble import HistGradientBoostingClassifier

    if isinstance(bootstrap, bool) or not isinstance(bootstrap, int) or bootstrap < 100:
        raise ValueError(f"bootstrap = {bootstrap!r} must be an integer >= 100 (resamples of the windows)")
    fit = DatasetSplit(path, train)
    splits = fit.store.manifest["splits"]
    if evaluate is None:
        evaluate = next((s for s in ("validation", "test") if s in splits and s != train), None)
        if evaluate is None:
            raise ValueError(f"{path} has no validation or test split beside {train!r} (splits: "
                             f"{', '.join(splits)}): name one with --on")
    if evaluate == train:
        raise ValueError(f"evaluate = {evaluate!r} is the training split: score another one")
    score = DatasetSplit(path, evaluate)
    names = _chosen(path, fit, features)
    y_fit, y = fit.labels()["faulty"].astype(bool), score.labels()["faulty"].astype(bool)
    for split, labels in ((train, y_fit), (evaluate, y)):
        if labels.all() or not labels.any():
            raise ValueError(f"split {split!r} holds only {'faulty' if labels.all() else 'healthy'} windows: the "
                             "check needs both classes in the training and the evaluation split")
    start = time.perf_counter()
    model = HistGradientBoostingClassifier(max_iter=200, learning_rate=0.1, random_state=seed)
    model.fit(feature_matrix(fit, names), y_fit)
    p = model.predict_proba(feature_matrix(score, names))[:, 1]
    fit_s = time.perf_counter() - start

    labels = score.labels()
    detected = p > 0.5
    kinds = {kind: {"windows": int(np.sum(labels["fault_type"] == kind)),
                    "detected": float(detected[labels["fault_type"] == kind].mean())}
             for kind in sorted(set(labels["fault_type"][y].tolist()))}
    vis = labels["detectability_dB"]
    by_vis = []
    for lo, hi in zip(DETECTABILITY_EDGES_DB[:-1], DETECTABILITY_EDGES_DB[1:], strict=True):
        inside = y & (vis >= lo) & (vis < hi)
        if inside.any():
            by_vis.append({"dB": [float(lo), float(hi)], "windows": int(inside.sum()),
                           "detected": float(detected[inside].mean())})
    result = {
        "path": str(path), "recipe": fit.store.manifest["recipe_name"], "train": train, "evaluate": evaluate,
        "features": names, "train_windows": int(len(y_fit)), "evaluate_windows": int(len(y)),
        "model": "HistGradientBoostingClassifier(max_iter=200, learning_rate=0.1)", "fit_s": fit_s,
        **bootstrap_scores(p, y, bootstrap, seed), "majority_balanced_accuracy": 0.5, "detection_by_kind": kinds,
        "detection_by_detectability": by_vis, "bootstrap": bootstrap,
    }
    if result["balanced_accuracy_95"][0] > SEPARABLE_BA:
        result["verdict"] = "separable"
    elif result["balanced_accuracy"] <= SEPARABLE_BA + 0.05:
        result["verdict"] = "not separable"
    else:
        result["verdict"] = "undecided"
    return result
