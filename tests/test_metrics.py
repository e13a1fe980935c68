"""The benchmark's metrics against independent routes: AUC by counting pairs, false alarms by hand."""

import numpy as np
import pytest

from gear_env.learn.metrics import auc, balanced_accuracy, bootstrap_interval, classification_metrics
from gear_env.learn.train import independent_labels


def _pairs_auc(scores, positive):
    """The definition: P(a positive scores above a negative), ties counting half, over every pair."""
    pos, neg = scores[positive], scores[~positive]
    diff = pos[:, None] - neg[None, :]
    return float(np.mean((diff > 0) + 0.5 * (diff == 0)))


@pytest.mark.parametrize("seed", range(5))
def test_auc_equals_the_pair_count_with_ties(seed):
    rng = np.random.default_rng(seed)
    scores = rng.integers(0, 6, 200) / 5.0  # many ties
    positive = rng.random(200) < 0.3 + 0.1 * scores
    assert auc(scores, positive) == pytest.approx(_pairs_auc(scores, positive), abs=1e-12)


def test_auc_ends_and_undefined_cases():
    y = np.array([False, False, True, True])
    assert auc(np.array([0.1, 0.2, 0.8, 0.9]), y) == 1.0
    assert auc(np.array([0.9, 0.8, 0.2, 0.1]), y) == 0.0
    assert auc(np.full(4, 0.5), y) == 0.5
    assert auc(np.array([0.1, 0.2]), np.array([True, True])) is None


def test_binary_metrics_add_auc_and_false_alarms():
    p = np.array([0.2, 0.7, 0.4, 0.9, 0.6, 0.1])  # p(faulty)
    y = np.array([0, 0, 0, 1, 1, 1])
    m = classification_metrics(np.stack([1 - p, p], axis=1), y, ["healthy", "faulty"])
    assert m["false_alarm_rate"] == pytest.approx(1 / 3)  # 0.7 of the three healthy
    assert m["per_class_recall"]["faulty"] == pytest.approx(2 / 3)
    assert m["auc"] == pytest.approx(_pairs_auc(p, y == 1))
    only_faulty = classification_metrics(np.stack([1 - p[3:], p[3:]], axis=1), y[3:], ["healthy", "faulty"])
    assert only_faulty["auc"] is None and only_faulty["false_alarm_rate"] is None
    three = classification_metrics(np.eye(3)[[0, 1, 2]], np.array([0, 1, 2]), ["a", "b", "c"])
    assert "auc" not in three


def test_independent_labels_deal_every_class_each_label_in_proportion():
    rng = np.random.default_rng(0)
    y = np.repeat([0, 1], [48, 48])
    z = independent_labels(y, rng)
    assert z[:48].mean() == z[48:].mean() == 0.5 and sorted(z) == sorted(y)
    y = np.repeat([0, 1, 2], [20, 40, 60])
    z = independent_labels(y, rng)
    for c in range(3):
        shares = np.bincount(z[y == c], minlength=3) / np.sum(y == c)
        assert np.allclose(shares, [1 / 6, 2 / 6, 3 / 6], atol=0.05)
    assert not np.array_equal(independent_labels(y, np.random.default_rng(1)), independent_labels(
        y, np.random.default_rng(2)))


def test_balanced_accuracy_is_the_mean_recall_over_the_classes_present():
    truth = np.array([0, 0, 0, 1, 1, 2])
    declared = np.array([0, 0, -1, 1, 0, 2])  # -1: no decision, wrong for any class
    assert balanced_accuracy(declared, truth) == (2 / 3 + 1 / 2 + 1) / 3
    assert balanced_accuracy(declared[:5], truth[:5]) == (2 / 3 + 1 / 2) / 2  # class 2 absent: not averaged


def test_the_bootstrap_interval_holds_the_figure_and_widens_with_fewer_episodes():
    rng = np.random.default_rng(3)
    truth = rng.integers(0, 2, 400)
    declared = np.where(rng.random(400) < 0.7, truth, 1 - truth)  # right 70 % of the time
    value = balanced_accuracy(declared, truth)
    wide, narrow = bootstrap_interval(declared[:100], truth[:100]), bootstrap_interval(declared, truth)
    assert narrow[0] < value < narrow[1]
    # the half-width of a proportion over n episodes goes as 1 / sqrt(n): about 0.045 at 400, 0.09 at 100
    assert 0.03 < (narrow[1] - narrow[0]) / 2 < 0.06 and 0.06 < (wide[1] - wide[0]) / 2 < 0.12
    assert bootstrap_interval(declared, truth) == narrow  # a fixed seed


def test_the_paired_interval_is_that_of_the_difference_on_the_same_resamplings():
    rng = np.random.default_rng(4)
    truth = rng.integers(0, 2, 400)
    base = np.where(rng.random(400) < 0.7, truth, 1 - truth)
    better = np.where((base != truth) & (rng.random(400) < 0.1), truth, base)  # fixes a tenth of base's errors
    gain = balanced_accuracy(better, truth) - balanced_accuracy(base, truth)
    low, high = bootstrap_interval(better, truth, baseline=base)
    assert 0.0 <= low < gain < high  # never worse on any resampling, so the interval starts at 0 or above
    alone = bootstrap_interval(base, truth)
    assert high - low < (alone[1] - alone[0]) / 3  # the shared errors cancel: far narrower than either interval
    assert bootstrap_interval(base, truth, baseline=base) == [0.0, 0.0]
    # several runs on the same samples: the interval of their mean, which a single run repeated equals
    assert bootstrap_interval(np.stack([base, base]), truth) == alone
    pair = bootstrap_interval(np.stack([base, better]), truth, baseline=base)
    assert low / 2 - 1e-12 <= pair[0] < pair[1] <= high / 2 + 1e-12
    with pytest.raises(ValueError, match=r"declared of shape \(10,\) must hold one decision per sample of truth"):
        bootstrap_interval(base[:10], truth)
    with pytest.raises(ValueError, match=r"baseline of shape \(10,\) must hold one decision per sample of truth"):
        bootstrap_interval(base, truth, baseline=base[:10])

