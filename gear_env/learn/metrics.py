"""Classification metrics, from predicted probabilities and true labels."""

from __future__ import annotations

import numpy as np

__all__ = ["classification_metrics"]


def classification_metrics(probabilities: np.ndarray, labels: np.ndarray, classes: list[str],
                           bins: int = 10) -> dict:
    """Accuracy, balanced accuracy, per-class recall, confusion matrix and expected calibration error.

    Balanced accuracy is the mean recall over the classes present in ``labels``. The expected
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
    present = [r for r in recall.values() if r is not None]
    confidence = probabilities.max(axis=1)
    correct = pred == labels
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.digitize(confidence, edges[1:-1]), 0, bins - 1)
    ece = sum(abs(correct[which == b].mean() - confidence[which == b].mean()) * np.mean(which == b)
              for b in range(bins) if np.any(which == b))
    return {
        "samples": int(labels.size),
        "accuracy": float(correct.mean()),
        "balanced_accuracy": float(np.mean(present)),
        "per_class_recall": recall,
        "confusion_matrix": confusion.tolist(),
        "classes": list(classes),
        "expected_calibration_error": float(ece),
    }
