"""Classification metrics, from predicted probabilities and true labels."""

from __future__ import annotations

import numpy as np

__all__ = ["auc", "balanced_accuracy", "bootstrap_interval", "classification_metrics"]


def classification_metrics(probabilities: np.ndarray, labels: np.ndarray, classes: list[str],
                           bins: int = 10) -> dict:
    """Accuracy, balanced accuracy, per-class recall, confusion matrix and expected calibration error; for two
    classes (healthy, faulty) also the AUC and the false-alarm rate.

    Balanced accuracy is the mean recall over the classes present in ``labels``. The AUC is that of the
    second class's probability (``auc``); the false-alarm rate is the share of the first class (healthy)
    declared the second (faulty), None without such samples. The expected
    calibration error (ECE) bins the top probability into ``bins`` equal bins and averages
    |accuracy - confidence| weighted by the bin's share of samples (Guo et al. 2017).
    """
    probabilities = np.asarray(probabilities, dtype=np.float64)
    labels = np.asarray(labels, dtype=np.int64)
    pred = probabilities.argmax(axis=1)
    k = len(classes)
    confusion = np.zeros((k, k), dtype=np.int64)
    np.add.at(confusion, (labels, pred), 1)
    support = confusion.sum(axis=1)
    recall = {c: (float(confusion[i, i] / support[i]) if support[i] else None) for i, c in enumerate(classes)}
    confidence = probabilities.max(axis=1)
    correct = pred == labels
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.digitize(confidence, edges[1:-1]), 0, bins - 1)
    ece = sum(abs(correct[which == b].mean() - confidence[which == b].mean()) * np.mean(which == b)
              for b in range(bins) if np.any(which == b))
    binary = {}
    if k == 2:
        binary = {"auc": auc(probabilities[:, 1], labels == 1),
                  "false_alarm_rate": float(confusion[0, 1] / support[0]) if support[0] else None}
    return {
        "samples": int(labels.size),
        "accuracy": float(correct.mean()),
        "balanced_accuracy": balanced_accuracy(pred, labels),
        "per_class_recall": recall,
        "confusion_matrix": confusion.tolist(),
        "classes": list(classes),
        "expected_calibration_error": float(ece),
    } | binary


def balanced_accuracy(declared: np.ndarray, truth: np.ndarray) -> float:
    """The mean recall over the classes present in ``truth``: the share of each class's samples declared as
    that class (a declaration outside the classes, e.g. -1 for none, counts as wrong)."""
    declared, truth = np.asarray(declared), np.asarray(truth)
    return float(np.mean([np.mean(declared[truth == c] == c) for c in np.unique(truth)]))


def auc(scores: np.ndarray, positive: np.ndarray) -> float | None:
    """Area under the ROC curve of ``scores`` for the ``positive`` samples: the probability that a positive
    scores above a negative, ties counting half (the Mann-Whitney U statistic over n1 n0); None unless both
    kinds are present. The ranks are averaged over ties, so tied scores count half exactly."""
    from scipy.stats import rankdata

    scores, positive = np.asarray(scores, dtype=np.float64), np.asarray(positive, dtype=bool)
    n1, n0 = int(positive.sum()), int((~positive).sum())
    if n1 == 0 or n0 == 0:
        return None
    ranks = rankdata(scores)
    return float((ranks[positive].sum() - n1 * (n1 + 1) / 2) / (n1 * n0))


def bootstrap_interval(declared: np.ndarray, truth: np.ndarray, draws: int = 1000,
                       baseline: np.ndarray | None = None) -> list[float]:
    """The 95 % percentile interval of the ``balanced_accuracy`` of ``declared`` over ``draws`` resamplings of
    the samples (with replacement, a fixed seed): how much the figure owes to which samples a split happened
    to hold.

    ``declared`` (samples,) or (runs, samples): several runs' decisions on the same samples (seeds of an
    agent) give the interval of their mean. ``baseline`` (samples,): another rule's decisions on the same
    samples; the interval is then that of the difference, declared's minus baseline's, both on each
    resampling, which a paired comparison needs: two rules that err on the same hard samples differ by much
    less than either interval's width.
    """
    declared, truth = np.atleast_2d(declared), np.asarray(truth)
    for name, given in (("declared", declared[0]), ("baseline", baseline)):
        if given is not None and np.shape(given) != truth.shape:
            raise ValueError(f"{name} of shape {np.shape(given)} must hold one decision per sample of truth "
                             f"{truth.shape}")
    rng = np.random.default_rng(0)
    picks = rng.integers(0, truth.size, size=(draws, truth.size))
    values = [np.mean([balanced_accuracy(run[i], truth[i]) for run in declared])
              - (0.0 if baseline is None else balanced_accuracy(baseline[i], truth[i])) for i in picks]
    return [float(v) for v in np.percentile(values, [2.5, 97.5])]
