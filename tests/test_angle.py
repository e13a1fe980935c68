"""Angle-domain maps against signals whose orders are known: the mesh keeps its order whatever the speed."""

import numpy as np
import pytest

from gear_env.features import STFT, OrderSTFT, OrderWignerVille, WignerVille

FS = 20000.0


def shaft(mean_rev_s: float, swing: float, rate_Hz: float, duration_s: float = 0.5):
    """Time grid, shaft angle theta(t) [rev] of f(t) = mean (1 + swing sin 2 pi rate t), and its pulse times."""
    t = np.arange(int(duration_s * FS)) / FS
    w = 2 * np.pi * rate_Hz
    theta = mean_rev_s * (t + swing * (1 - np.cos(w * t)) / w)
    pulses = np.interp(np.arange(1, int(theta[-1])), theta, t)  # theta is monotone: invert by interpolation
    return t, theta, pulses


def mesh(theta: np.ndarray, modulation: float = 0.0) -> np.ndarray:
    """A 20-tooth mesh: orders 20 and 60, amplitude-modulated once per revolution by ``modulation``."""
    carrier = np.cos(2 * np.pi * 20 * theta) + 0.5 * np.cos(2 * np.pi * 60 * theta)
    return carrier * (1 + modulation * np.cos(2 * np.pi * theta))


def test_order_stft_holds_the_mesh_orders_where_the_time_stft_smears_them():
    _, theta, pulses = shaft(22.0, 0.15, 3.0)  # 18.7-25.3 rev/s: the mesh sweeps 374-506 Hz
    x = mesh(theta)
    m = OrderSTFT(samples_per_rev=256, revolutions=8, window_length=512, hop=128, scale="linear")(x, FS, pulses)
    assert list(m.axes) == ["order", "revolution"] and m.values.shape == (257, 13)
    orders = m.axes["order"]
    np.testing.assert_allclose(orders[np.argmax(m.values, axis=0)], 20.0)  # every column, whatever the speed
    third = orders[np.argmax(np.where(orders[:, None] > 40, m.values, 0), axis=0)]
    np.testing.assert_allclose(third, 60.0)
    # Amplitudes: the one-sided STFT magnitude of a unit cosine is 1 (0.5 for the third harmonic).
    np.testing.assert_allclose(m.values.max(axis=0), 1.0, rtol=2e-3)
    # The time-domain STFT sees the mesh line wander by the speed swing.
    peaks = STFT(fs_Hz=FS, window_length=1024, hop=512, scale="linear")(x)
    wander = peaks.axes["frequency_Hz"][np.argmax(peaks.values, axis=0)]
    assert wander.max() - wander.min() > 80.0


def test_order_maps_do_not_depend_on_the_speed_profile():
    """The same angle signal run at constant speed and under two fluctuations: the maps agree to the error of
    the angle spline through the pulses. Once-per-revolution pulses sample the speed at the shaft rate, so
    that error grows with the fluctuation's rate and depth and with the order: measured 0.4 % of the peak for
    +-5 % at 1.5 Hz, 2.2 % for +-15 % at 3 Hz (at order 60, at the map's edges; ~3e-4 rev of angle)."""
    def maps(mean, swing, rate):
        _, theta, pulses = shaft(mean, swing, rate)
        x = mesh(theta, modulation=0.4)
        return (OrderSTFT(samples_per_rev=256, revolutions=6, window_length=512, hop=128, scale="linear")(
                    x, FS, pulses).values,
                OrderWignerVille(samples_per_rev=256, revolutions=6, n_freqs=128, hop=64, lag_window_length=127)(
                    x, FS, pulses).values)

    steady = maps(20.0, 0.0, 1.0)
    for profile, tolerance in (((19.0, 0.05, 1.5), 5e-3), ((22.0, 0.15, 3.0), 3e-2)):
        for a, b in zip(maps(*profile), steady, strict=True):
            assert np.max(np.abs(a - b)) < tolerance * np.max(np.abs(b)), profile


def test_order_stft_resolves_the_sidebands_of_a_once_per_revolution_modulation():
    _, theta, pulses = shaft(22.0, 0.15, 3.0)
    m = OrderSTFT(samples_per_rev=256, revolutions=8, window_length=1024, hop=256, scale="linear",
                  band_orders=(15.0, 25.0))(mesh(theta, modulation=0.4), FS, pulses)
    orders, column = m.axes["order"], m.values[:, 1]
    assert orders[0] >= 15.0 and orders[-1] <= 25.0
    for order, amplitude in ((19.0, 0.2), (20.0, 1.0), (21.0, 0.2)):  # AM: m / 2 at 20 +- 1
        assert column[np.argmin(np.abs(orders - order))] == pytest.approx(amplitude, rel=5e-3)


def test_order_wigner_ville_is_the_time_wvd_of_the_tracked_signal_on_order_axes():
    """At constant speed the tracked signal is the time signal resampled: the order WVD's ridge sits at order
    20 and equals WignerVille run with fs = samples_per_rev on the angle signal."""
    _, theta, pulses = shaft(20.0, 0.0, 2.0)
    x = np.cos(2 * np.pi * 20 * theta)
    feature = OrderWignerVille(samples_per_rev=128, revolutions=6, n_freqs=128, hop=32, lag_window_length=127)
    m = feature(x, FS, pulses)
    assert m.values.shape == (128, 24)
    np.testing.assert_allclose(m.axes["order"][np.argmax(m.values, axis=0)], 20.0)
    angle = np.arange(6 * 128) / 128
    # The tracked signal starts at the first pulse, where theta = 1: a whole revolution, the same phase.
    direct = WignerVille(fs_Hz=128.0, n_freqs=128, hop=32, lag_window_length=127)(np.cos(2 * np.pi * 20 * angle))
    np.testing.assert_allclose(m.values, direct.values, atol=1e-4 * np.abs(direct.values).max())
    np.testing.assert_allclose(m.axes["revolution"], direct.axes["time_s"])


def test_batches_equal_single_calls_and_bad_input_is_named():
    _, theta, pulses = shaft(22.0, 0.15, 3.0)
    x = np.stack([mesh(theta), mesh(theta, 0.3)])
    for feature in (OrderSTFT(samples_per_rev=128, revolutions=6, window_length=256, hop=64),
                    OrderWignerVille(samples_per_rev=128, revolutions=6, n_freqs=64, hop=32, lag_window_length=63,
                                     time_window_length=31)):
        batch = feature(x, FS, pulses).values
        for b in range(2):
            np.testing.assert_array_equal(batch[b], feature(x[b], FS, pulses).values)
        with pytest.raises(ValueError, match=r"revolutions = 6 exceeds the \d+ whole revolutions"):
            feature(x[:, : int(0.25 * FS)], FS, pulses[pulses < 0.25])
    with pytest.raises(ValueError, match=r"OrderSTFT.window_length = 2048 exceeds revolutions \* samples_per_rev"):
        OrderSTFT(samples_per_rev=128, revolutions=6, window_length=2048)
    with pytest.raises(ValueError, match=r"OrderSTFT.band_orders\[1\] = 500.0 is outside the allowed range "
                                         r"\(10, 64\] \(on the angle grid"):
        OrderSTFT(samples_per_rev=128, revolutions=6, window_length=256, band_orders=(10.0, 500.0))
    with pytest.raises(ValueError, match=r"OrderWignerVille.revolutions = 0 must be"):
        OrderWignerVille(revolutions=0)
    with pytest.raises(ValueError, match=r"OrderWignerVille.samples_per_rev = 100\.5"):
        OrderWignerVille(samples_per_rev=100.5)


def test_order_stft_on_torch_agrees_with_numpy():
    _, theta, pulses = shaft(22.0, 0.15, 3.0)
    x = np.stack([mesh(theta), mesh(theta, 0.3)])
    kw = dict(samples_per_rev=128, revolutions=6, window_length=255, hop=64, scale="linear")
    a = OrderSTFT(**kw)(x, FS, pulses)
    b = OrderSTFT(backend="torch", device="cpu", **kw)(x, FS, pulses)
    np.testing.assert_allclose(b.values, a.values, rtol=1e-6, atol=1e-6 * np.abs(a.values).max())
    assert all(np.array_equal(a.axes[k], b.axes[k]) for k in a.axes)


def test_featurize_runs_time_and_angle_extractors_as_their_direct_calls():
    from gear_env.features import Spectrum, featurize

    _, theta, pulses = shaft(22.0, 0.15, 3.0)
    x = np.stack([mesh(theta)[None], mesh(theta, 0.3)[None]])  # (2 signals, 1 channel, n)
    angle = OrderSTFT(samples_per_rev=128, revolutions=6, window_length=256, hop=64)
    time = Spectrum(fs_Hz=FS)
    out = featurize({"a": angle, "t": time}, x, FS, [pulses, pulses])
    np.testing.assert_array_equal(out["a"].values[1], angle(x[1], FS, pulses).values)
    np.testing.assert_array_equal(out["t"].values, time(x).values)
    assert list(out["a"].axes) == ["order", "revolution"] and out["a"].values.shape[:2] == (2, 1)
    with pytest.raises(ValueError, match=r"feature 'a' \(OrderSTFT\) is in the angle domain: it needs one "
                                         r"tachometer pulse train per signal \(2\); got none"):
        featurize({"a": angle}, x, FS)
    with pytest.raises(ValueError, match=r"feature 't' \(Spectrum\) was built for fs_Hz = 20000.0; the signals are "
                                         r"at 10000.0 Hz"):
        featurize({"t": time}, x, 10000.0)
    with pytest.raises(ValueError, match=r"signals has shape \(2, \d+\); featurize takes \(signals, channels"):
        featurize({"t": time}, x[:, 0], FS)
