"""Anti-alias filtering and decimation against direct convolution and analytic tones."""

import numpy as np
import pytest

from gear_env.physics.decimate import Decimator

FS = 20000.0


def cell_means(f_Hz: float, rate_Hz: float, n: int) -> np.ndarray:
    """Means of cos(2 pi f t) over the cells [i - 1/2, i + 1/2] / rate: what the integrators deliver."""
    edges = (np.arange(n + 1) - 0.5) / rate_Hz
    return np.diff(np.sin(2 * np.pi * f_Hz * edges)) * rate_Hz / (2 * np.pi * f_Hz)


@pytest.mark.parametrize("factor", [4, 36])
def test_streaming_in_any_pieces_equals_one_push_and_direct_convolution(factor):
    count = 300
    first = Decimator(factor, FS, 10**9, count).span
    n = 2 * first + (count - 1) * factor + 1
    x = np.random.default_rng(0).standard_normal((2, n))
    whole = Decimator(factor, FS, first, count).push(x)
    stream = Decimator(factor, FS, first, count)
    cuts = np.sort(np.random.default_rng(1).integers(0, n, 7))
    pieces = np.concatenate([stream.push(p) for p in np.split(x, cuts, axis=-1)], axis=-1)
    np.testing.assert_array_equal(pieces, whole)
    # Independent route: each stage as a full convolution, sampled at its output centres.
    y = x
    for stage in Decimator(factor, FS, first, count).stages:
        full = np.stack([np.convolve(row, stage.h) for row in y])[:, stage.half:]  # centred on the input
        y = full[:, stage.next_center:: stage.factor][:, : stage.count]
    np.testing.assert_allclose(whole, y, rtol=0, atol=1e-12 * np.abs(whole).max())


@pytest.mark.parametrize("factor", [4, 8, 36])
def test_cell_mean_tones_keep_their_amplitude_and_the_stopband_is_rejected(factor):
    """The last stage undoes the boxcar droop of the cell means: 1.6 % at 8 kHz for factor 4 uncorrected."""
    count = 2000
    span = Decimator(factor, FS, 10**9, count).span
    n = 2 * span + (count - 1) * factor + 1
    for f0, expected, tol in ((1000.0, 1.0, 2e-4), (6000.0, 1.0, 5e-4), (8000.0, 1.0, 1e-3), (11000.0, 0.0, 2e-4)):
        y = Decimator(factor, FS, span, count).push(cell_means(f0, FS * factor, n)[None])[0]
        t = np.arange(count) / FS
        # Least-squares amplitude of the tone at the output samples (the filter has no delay).
        basis = np.stack([np.cos(2 * np.pi * f0 * t), np.sin(2 * np.pi * f0 * t)], axis=1)
        coef = np.linalg.lstsq(basis, y, rcond=None)[0]
        assert np.hypot(*coef) == pytest.approx(expected, abs=tol), (f0, np.hypot(*coef))
