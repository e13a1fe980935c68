"""Diagnosis against the machine's own healthy history, as condition monitoring does it.

A ``Reference`` is one machine's baseline: feature vectors (rows) of its healthy windows, at the loads it
ran at, in a log scale (``check.feature_matrix``: dB, or log10 of the magnitude). From it:

- the **normalized feature** of a new window: its log-ratio to the baseline mean per bin
  (``Reference.log_ratio``) and its z-score over the baseline's spread (``Reference.zscore``; the spread of
  each bin floored at the median spread over the bins, so that a bin the baseline happens not to vary in
  cannot dominate);
- the **novelty score** (``Reference.novelty``): the squared Mahalanobis distance of the window from the
  baseline mean under the baseline's covariance, as in the outlier analysis of Worden, Manson and Fieller
  (2000), with the covariance shrunk towards a scaled identity by Ledoit and Wolf's (2004) rule (a baseline
  has fewer windows than its features have bins, so its sample covariance is singular), divided by the
  median leave-one-out distance of the baseline's own windows: a score of 1 is as far as a typical baseline
  window is from the others. It is fitted on the baseline alone, without any fault label.

``relative_features`` and ``novelty_scores`` apply these to every later window of every machine of a split
(labels ``machine`` and ``baseline``), each against its own machine's baseline.

References
----------
K. Worden, G. Manson and N. R. J. Fieller, "Damage detection using outlier analysis", Journal of Sound and
Vibration 229(3), 647-667, 2000.

O. Ledoit and M. Wolf, "A well-conditioned estimator for large-dimensional covariance matrices", Journal
of Multivariate Analysis 88(2), 365-411, 2004.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gear_env.data.read import machine_windows

__all__ = ["ALARM_QUANTILE", "MIN_BASELINE", "Reference", "alarm_threshold", "leave_one_out_scores", "log_scale",
           "novelty_scores", "relative_features"]

MIN_BASELINE = 4
"""Fewest baseline windows a reference is fitted on: its leave-one-out scale needs three others."""
ALARM_QUANTILE = 95.0
"""The alarm threshold's percentile of a baseline's own leave-one-out scores: 5 % false alarms on windows like
the baseline's."""


def log_scale(values: np.ndarray, scale: str) -> np.ndarray:
    """(n, d) float64 of (n, ...) feature values: dB ones as they are, linear ones as log10 of the magnitude."""
    x = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    return x if scale == "dB" else np.log10(np.maximum(np.abs(x), 1e-30))


@dataclass(frozen=True)
class Reference:
    """One machine's healthy baseline in a feature space (see the module docstring).

    Attributes:
        mean: (d,) the baseline's mean.
        spread: (d,) its standard deviation per bin, floored at the median over the bins.
        centred: (k, d) the baseline windows minus their mean.
        shrinkage: Ledoit and Wolf's shrinkage of the covariance towards ``level`` times the identity.
        level: the mean variance over the bins (the trace of the sample covariance over d).
        scale: the median leave-one-out squared distance of the baseline's windows.
    """

    mean: np.ndarray
    spread: np.ndarray
    centred: np.ndarray
    shrinkage: float
    level: float
    scale: float

    @property
    def windows(self) -> int:
        """How many windows it was fitted on."""
        return self.centred.shape[0]

    @classmethod
    def fit(cls, baseline: np.ndarray, *, leave_one_out: bool = True) -> Reference:
        """The reference of (k, d) baseline feature vectors, k >= ``MIN_BASELINE``, all finite; without
        ``leave_one_out`` its scale is 1 (k fits saved where the scores are thresholded on their own)."""
        baseline = np.asarray(baseline, dtype=np.float64)
        if baseline.ndim != 2 or baseline.shape[0] < MIN_BASELINE:
            raise ValueError(f"baseline has shape {baseline.shape}: it must be (windows, features) with at least "
                             f"{MIN_BASELINE} healthy windows of the machine")
        if not np.isfinite(baseline).all():
            raise ValueError("baseline holds NaN or inf: every baseline window must give finite features")
        spread = baseline.std(axis=0, ddof=1)
        spread = np.maximum(spread, np.median(spread) or 1.0)
        if not leave_one_out:
            return cls._shrunk(baseline, spread, 1.0)
        loo = [cls._shrunk(np.delete(baseline, i, axis=0), spread, 1.0).novelty(baseline[i:i + 1])[0]
               for i in range(baseline.shape[0])]  # each baseline window against the others
        scale = float(np.median(loo))
        return cls._shrunk(baseline, spread, scale if scale > 0 else 1.0)

    @classmethod
    def _shrunk(cls, x: np.ndarray, spread: np.ndarray, scale: float) -> Reference:
        from sklearn.covariance import ledoit_wolf_shrinkage

        mean = x.mean(axis=0)
        centred = x - mean
        level = float(np.mean(centred**2))  # trace(S) / d, S = centred^T centred / k
        if level == 0.0:
            raise ValueError("baseline windows are all identical: a baseline needs the machine's spread")
        shrinkage = float(ledoit_wolf_shrinkage(x, assume_centered=False))
        return cls(mean=mean, spread=spread, centred=centred, shrinkage=shrinkage, level=level, scale=scale)

    def log_ratio(self, x: np.ndarray) -> np.ndarray:
        """(n, d): each window's log-scale feature minus the baseline mean."""
        return self._check(x) - self.mean

    def zscore(self, x: np.ndarray) -> np.ndarray:
        """(n, d): the log-ratio over the baseline's spread."""
        return self.log_ratio(x) / self.spread

    def novelty(self, x: np.ndarray) -> np.ndarray:
        """(n,): squared Mahalanobis distance from the baseline over its leave-one-out scale.

        The shrunk covariance is a I + b C' C (C the centred baseline, k rows, a = shrinkage x level,
        b = (1 - shrinkage) / k); its inverse by the Woodbury identity costs k^2 d, not d^3."""
        d = self.log_ratio(x)
        a = self.shrinkage * self.level
        b = (1.0 - self.shrinkage) / self.windows
        c = self.centred
        if a <= 0.0:  # no shrinkage: the sample covariance itself (full rank only where k > d)
            return np.einsum("ij,jk,ik->i", d, np.linalg.pinv(b * c.T @ c), d) / self.scale
        cd = d @ c.T  # (n, k)
        inner = np.linalg.solve(a / b * np.eye(self.windows) + c @ c.T, cd.T).T if b > 0 else 0.0 * cd
        return (np.sum(d**2, axis=1) - np.sum(cd * inner, axis=1)) / a / self.scale

    def _check(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))
        if x.shape[1:] != self.mean.shape:
            raise ValueError(f"window features have shape {x.shape[1:]}; the baseline's have {self.mean.shape} "
                             "(the same feature, made the same way, is needed)")
        return x


def leave_one_out_scores(baseline: np.ndarray) -> np.ndarray:
    """(k,): each baseline window's novelty against a reference fitted on the other k - 1 (k - 1 >=
    ``MIN_BASELINE``): the healthy scores an alarm threshold is set on without any other window."""
    baseline = np.asarray(baseline, dtype=np.float64)
    if baseline.ndim != 2 or baseline.shape[0] <= MIN_BASELINE:
        raise ValueError(f"baseline has shape {baseline.shape}: an alarm threshold needs at least "
                         f"{MIN_BASELINE + 1} healthy windows of the machine")
    return np.array([Reference.fit(np.delete(baseline, i, axis=0)).novelty(baseline[i:i + 1])[0]
                     for i in range(baseline.shape[0])])


def alarm_threshold(baseline: np.ndarray) -> float:
    """The novelty alarm threshold of a baseline: the ``ALARM_QUANTILE`` percentile of its leave-one-out scores."""
    return float(np.percentile(leave_one_out_scores(baseline), ALARM_QUANTILE))


def relative_features(x: np.ndarray, labels: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(indices of the later windows, (n, 3 d) features): each later window's features, their log-ratio to its
    machine's baseline mean and their z-score, side by side: the input of a baseline-aware classifier."""
    rows, parts = [], []
    for b, later in machine_windows(labels).values():
        ref = Reference.fit(x[b], leave_one_out=False)  # the scale is the novelty's alone
        parts.append(np.concatenate([x[later], ref.log_ratio(x[later]), ref.zscore(x[later])], axis=1))
        rows.append(later)
    return np.concatenate(rows), np.concatenate(parts)


def novelty_scores(x: np.ndarray, labels: dict[str, np.ndarray], *, leave_one_out: bool = False
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(indices, scores): the novelty score of each later window against its machine's baseline; with
    ``leave_one_out``, instead each baseline window's against the machine's other baseline windows (the
    healthy scores a threshold can be set on without any later window)."""
    rows, scores = [], []
    for b, later in machine_windows(labels).values():
        if not leave_one_out:
            rows.append(later)
            scores.append(Reference.fit(x[b]).novelty(x[later]))
            continue
        rows.append(b)
        scores.append(leave_one_out_scores(x[b]))
    return np.concatenate(rows), np.concatenate(scores)
