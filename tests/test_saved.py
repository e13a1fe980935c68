"""Saved classifiers run in numpy (``gear_env.learn.saved``) give torch's probabilities."""

import numpy as np
import pytest
import torch

from gear_env.learn import FeatureClassifier, SavedClassifier, load_model, save_model
from gear_env.learn.saved import weight_shapes
from gear_env.learn.train import predict

# Shapes that do not divide the pooling grids (128 bins, 32 x 32 maps) on either side: the adaptive pooling's
# overlapping and repeated cells, and channels > 1.
SHAPES = [(1, 2049), (4, 37), (1, 129, 77), (2, 20, 300), (3, 32, 32)]


def _network(shape, n_classes, seed=0):
    """A network whose probabilities move with its input: the initial weights doubled and random biases, so
    that an error anywhere in the pass shows in the output."""
    torch.manual_seed(seed)
    model = FeatureClassifier(shape, n_classes)
    with torch.no_grad():
        for name, p in model.named_parameters():
            if name.endswith("weight"):
                p.mul_(2.0)
            else:
                p.normal_(0.0, 0.1)
    return model.eval()


def _inputs(shape, n, seed):
    """Samples that differ in pattern and level, not only in noise."""
    rng = np.random.default_rng(seed)
    pattern = rng.normal(0.0, 2.0, size=(n,) + (1,) * len(shape)) * rng.normal(size=shape)
    return (rng.normal(size=(n, *shape)) + pattern).astype(np.float32)


@pytest.mark.parametrize("shape", SHAPES, ids=str)
def test_the_numpy_pass_gives_torchs_probabilities(shape):
    model = _network(shape, 3)
    weights = {k: v.numpy() for k, v in model.state_dict().items()}
    assert {k: v.shape for k, v in weights.items()} == weight_shapes(shape, 3)
    x = _inputs(shape, 40, seed=1)
    expected = predict(model, x)
    assert expected.std(axis=0).min() > 0.02  # every class's probability moves with the input: this can fail
    got = SavedClassifier(shape, weights).predict_proba(x)
    assert got.dtype == np.float64 and got.shape == (40, 3)
    # float32 sums in another order: 1e-8 seen; 1e-5 leaves room for other BLAS builds.
    np.testing.assert_allclose(got, expected, atol=1e-5)


def test_a_saved_model_loads_as_it_was_trained(tmp_path):
    model = _network((1, 300), 2, seed=3)
    record = {"config": {"input_shape": [1, 300], "classes": ["healthy", "faulty"]},
              "signal": {"feature_params": {"kind": "spectrum"}, "sample_rate_Hz": 20000.0, "teeth": [20, 40],
                         "window_samples": 5000}}
    save_model(model, tmp_path / "m", record)
    loaded, read = load_model(tmp_path / "m")
    assert read == record
    x = _inputs((1, 300), 16, seed=2)
    np.testing.assert_allclose(loaded.predict_proba(x), predict(model, x), atol=1e-5)
    with pytest.raises(ValueError, match=r"inputs of shape \(1, 299\); the model takes \(1, 300\)"):
        loaded.predict_proba(x[..., :299])
