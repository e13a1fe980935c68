"""Spectra, STFT, Wigner-Ville family and compact observations."""

import numpy as np
import pytest
from scipy import signal

from gear_env.features import STFT, EnvelopeSpectrum, Feature, Spectrum, WignerVille, compact, harmonic_band
from gear_env.features.stft import _torch_stft

FS = 20000.0
T = np.arange(8000) / FS


def peak(feature, axis_name="frequency_Hz"):
    """Frequency and value of the largest entry (2-D maps: max over time first)."""
    v = feature.values if feature.values.ndim == 1 else feature.values.max(axis=-1)
    i = int(np.argmax(v))
    return feature.axes[axis_name][i], float(v[i])


@pytest.mark.parametrize("f0", [437.3, 1234.5, 3100.0, 7777.7])
def test_spectrum_reads_the_tone_amplitude_at_its_frequency(f0):
    x = 1.7 * np.cos(2 * np.pi * f0 * T + 0.3)
    f, a = peak(Spectrum(fs_Hz=FS, window="flattop", segment_length=2048, scale="linear")(x))
    assert abs(f - f0) <= FS / 2048 and a == pytest.approx(1.7, rel=1e-3)  # flat-top: < 0.01 dB scalloping
    f, a = peak(Spectrum(fs_Hz=FS, segment_length=2048, scale="linear")(x))
    assert abs(f - f0) <= FS / 2048 and 1.7 * 0.84 <= a <= 1.7 * 1.0001  # Hann: up to 1.42 dB scalloping loss
    db = Spectrum(fs_Hz=FS, window="flattop", segment_length=2048)(x)
    assert peak(db)[1] == pytest.approx(20 * np.log10(1.7), abs=0.01) and db.values.dtype == np.float32


@pytest.mark.parametrize("fm", [11.0, 22.0, 61.0])
def test_envelope_spectrum_reads_the_modulation(fm):
    x = 2.0 * (1 + 0.3 * np.cos(2 * np.pi * fm * T)) * np.cos(2 * np.pi * 1320.0 * T)
    env = EnvelopeSpectrum.around_harmonic(fs_Hz=FS, mesh_frequency_Hz=440.0, harmonic=3, window="flattop",
                                           segment_length=4096, scale="linear")
    f, a = peak(env(x))
    assert abs(f - fm) <= FS / 4096 and a == pytest.approx(0.6, rel=0.02)  # A m; 2 % for the filter's ripple


def test_stft_wraps_short_time_fft_and_reads_tone_amplitudes():
    stft = STFT(fs_Hz=FS, window_length=400, hop=50, scale="linear")
    k_bins = [22, 61, 170]  # bin-centred tones (fs / 400 = 50 Hz bins): no scalloping
    amps = []
    for k in k_bins:
        x = 0.8 * np.cos(2 * np.pi * k * 50.0 * T)
        feat = stft(x)
        f, a = peak(feat)
        assert f == pytest.approx(k * 50.0)
        amps.append(a)
    np.testing.assert_allclose(amps, 0.8, rtol=1e-6)  # float32 output
    sft = signal.ShortTimeFFT(signal.get_window("hann", 400), hop=50, fs=FS, scale_to="magnitude")
    p0, p1 = stft.slices(T.size)
    direct = np.abs(sft.stft(x, p0=p0, p1=p1))
    np.testing.assert_allclose(feat.values[1:-1], (2 * direct[1:-1]).astype(np.float32), rtol=1e-6)
    np.testing.assert_allclose(feat.axes["time_s"], sft.t(T.size, p0=p0, p1=p1))
    assert feat.axes["time_s"][0] >= 200 / FS and feat.axes["time_s"][-1] <= (T.size - 200) / FS  # inside only


def wvd_direct(x, points, h, g, k):
    """The textbook definition, loop by loop (independent of the library's vectorization)."""
    z = signal.hilbert(x)
    n = len(z)
    lag, m = len(h) // 2, len(g) // 2

    def at(i):
        return z[i] if 0 <= i < n else 0.0

    out = np.zeros((k, len(points)))
    for col, t in enumerate(points):
        for b in range(k):
            acc = 0j
            for tau in range(-lag, lag + 1):
                inner = sum(g[u + m] * at(t + u + tau) * np.conj(at(t + u - tau)) for u in range(-m, m + 1))
                acc += h[tau + lag] * inner * np.exp(-2j * np.pi * b * tau / k)
            out[b, col] = acc.real
    return out


@pytest.mark.parametrize("lag,time", [(None, None), (15, None), (15, 7), (9, 13)])
def test_wigner_ville_equals_the_textbook_loops(lag, time):
    x = np.random.default_rng(1).standard_normal(180)
    w = WignerVille(fs_Hz=1000.0, n_freqs=24, hop=17, lag_window_length=lag, time_window_length=time)
    ref = wvd_direct(x, w.time_points(x.size), w.lag_window, w.time_window, 24)
    np.testing.assert_allclose(w.distribution(x), ref, rtol=0, atol=1e-10 * np.abs(ref).max())


@pytest.mark.parametrize("kw", [dict(), dict(time_window_length=None), dict(lag_window_length=None,
                                                                             time_window_length=None)])
def test_wigner_ville_tones_peak_at_their_frequency_with_equal_amplitudes(kw):
    w = WignerVille(fs_Hz=FS, n_freqs=256, hop=100, **kw)
    bins = [30, 77, 150, 201]  # bin-centred tones f = k fs / (2 K)
    values = []
    for k in bins:
        f0 = k * FS / (2 * 256)
        d = w.distribution(1.3 * np.cos(2 * np.pi * f0 * T))[:, 10:-10]  # away from the ends
        assert np.all(d.argmax(axis=0) == k)
        values.append(d.max(axis=0))
    expected = 1.3**2 * w.lag_window.sum()  # A^2 sum(h)
    np.testing.assert_allclose(np.concatenate(values), expected, rtol=2e-3)  # analytic signal of a finite tone


def test_wigner_ville_follows_a_chirp_and_its_time_marginal_is_the_energy():
    f0, rate = 500.0, 9000.0  # Hz, Hz/s: 500 -> 4100 Hz over 0.4 s
    x = np.cos(2 * np.pi * (f0 * T + 0.5 * rate * T**2))
    w = WignerVille(fs_Hz=FS, n_freqs=512, hop=80, lag_window_length=None, time_window_length=None)
    d = w.distribution(x)
    t = w.time_points(T.size) / FS
    inside = (t > 0.03) & (t < T[-1] - 0.03)
    ridge = w.frequencies_Hz[d.argmax(axis=0)]
    assert np.abs(ridge - (f0 + rate * t))[inside].max() <= FS / (2 * 512)  # within one bin
    z = signal.hilbert(x)
    np.testing.assert_allclose(d.sum(axis=0), 512 * np.abs(z[w.time_points(T.size)]) ** 2, rtol=1e-10)
    sm = WignerVille(fs_Hz=FS, n_freqs=512, hop=80)  # the smoothed pseudo WVD follows it too (3 bins)
    ridge = sm.frequencies_Hz[sm.distribution(x).argmax(axis=0)]
    assert np.abs(ridge - (f0 + rate * t))[inside].max() <= 3 * FS / (2 * 512)


def test_torch_backend_agrees_with_numpy():
    x = np.random.default_rng(2).standard_normal((2, 3, 3000))
    for kw in (dict(), dict(time_window_length=None), dict(band_Hz=(1000.0, 4000.0), n_freqs=256, hop=25)):
        a = WignerVille(fs_Hz=FS, **kw)
        b = WignerVille(fs_Hz=FS, backend="torch", device="cpu", **kw)
        ref = a.distribution(x)
        np.testing.assert_allclose(b.distribution(x), ref, rtol=0, atol=1e-10 * np.abs(ref).max())
        fa, fb = a(x), b(x)
        assert fb.values.shape == fa.values.shape == (2, 3) + fa.shape and fb.values.dtype == np.float32
        np.testing.assert_allclose(fb.values, fa.values, rtol=1e-5, atol=1e-5 * np.abs(fa.values).max())


def test_torch_stft_agrees_with_scipy_s():
    """The torch STFT takes the same slices as ``ShortTimeFFT`` (even and odd windows, a hop that does not
    divide the window, a band): float64 maps within 1e-12 of their peak, the same axes."""
    x = np.random.default_rng(4).standard_normal((2, 3, 3001))
    for kw in (dict(), dict(window_length=255, hop=37, window="hamming", band_Hz=(1000.0, 4000.0), scale="linear"),
               dict(window_length=256, hop=256, scale="linear")):
        a, b = STFT(fs_Hz=FS, **kw), STFT(fs_Hz=FS, backend="torch", device="cpu", **kw)
        p0, p1 = a.slices(x.shape[-1])
        ref = np.abs(a.transform.stft(x, p0=p0, p1=p1, axis=-1))
        np.testing.assert_allclose(_torch_stft(x, b.transform, p0, p1, "cpu"), ref, rtol=0,
                                   atol=1e-12 * ref.max())
        fa, fb = a(x), b(x)
        assert fb.values.shape == fa.values.shape == (2, 3) + fa.shape and fb.values.dtype == np.float32
        np.testing.assert_allclose(fb.values, fa.values, rtol=1e-6, atol=1e-6 * np.abs(fa.values).max())
        assert all(np.array_equal(fa.axes[k], fb.axes[k]) for k in fa.axes)


def test_batches_give_the_same_as_one_signal_at_a_time():
    x = np.random.default_rng(3).standard_normal((2, 2, 4096))
    for ext in (Spectrum(fs_Hz=FS, segment_length=1024), STFT(fs_Hz=FS), WignerVille(fs_Hz=FS, hop=64),
                EnvelopeSpectrum(fs_Hz=FS, band_Hz=(1000.0, 2000.0), segment_length=1024)):
        batch = ext(x)
        assert batch.values.shape == (2, 2) + batch.shape
        np.testing.assert_allclose(batch.values[1, 0], ext(x[1, 0]).values, rtol=1e-6, atol=1e-6)


def test_wigner_ville_and_compact_give_each_signal_the_same_bits_in_any_batch():
    """More signals than the compiled kernel takes per call (16): each map is the one it gets alone."""
    x = np.random.default_rng(4).standard_normal((20, 2000))
    w = WignerVille(fs_Hz=FS, n_freqs=128, hop=40, lag_window_length=63, time_window_length=15)
    batch = w(x)
    packed = compact(batch, size=(16, 8))
    for i in (0, 15, 16, 19):
        alone = w(x[i])
        np.testing.assert_array_equal(batch.values[i], alone.values)
        np.testing.assert_array_equal(packed.values[i], compact(alone, size=(16, 8)).values)


def test_compact_rebins_normalizes_and_crops():
    f = np.arange(512) * 20.0
    t = np.arange(300) * 0.01
    power = np.outer(1.0 + f, np.ones_like(t))
    c = compact(Feature(power, {"frequency_Hz": f, "time_s": t}), size=(32, 10), band_Hz=(1000.0, 5000.0))
    assert c.values.shape == (32, 10) and c.values.dtype == np.float32
    assert abs(float(c.values.mean())) < 1e-5 and float(c.values.std()) == pytest.approx(1.0, rel=1e-5)
    # Bins 1000..5000 Hz span edges 990..5010 Hz: 32 bins of 125.625 Hz.
    np.testing.assert_allclose(c.axes["frequency_Hz"], 990.0 + 125.625 * (np.arange(32) + 0.5))
    assert c.axes["time_s"].size == 10
    np.testing.assert_allclose(np.diff(c.values, axis=1), 0.0, atol=1e-6)  # constant in time stays constant
    assert np.all(np.diff(c.values[:, 0]) > 0)
    assert harmonic_band(440.0, (2.5, 3.5)) == (1100.0, 1540.0)
    with pytest.raises(ValueError, match=r"compact: size = \(64,\) must have one entry per feature axis"):
        compact(Feature(power, {"frequency_Hz": f, "time_s": t}), size=(64,))


@pytest.mark.parametrize("make,match", [
    (lambda: Spectrum(fs_Hz=0.0), r"Spectrum.fs_Hz = 0.0 is outside"),
    (lambda: Spectrum(fs_Hz=FS, segment_length=0), r"Spectrum.segment_length = 0 must be a positive integer"),
    (lambda: Spectrum(fs_Hz=FS, overlap=1.0), r"Spectrum.overlap = 1.0 is outside"),
    (lambda: Spectrum(fs_Hz=FS, window="nope"), r"Spectrum.window = 'nope' is not a scipy.signal window"),
    (lambda: Spectrum(fs_Hz=FS, band_Hz=(0.0, 12000.0)), r"Spectrum.band_Hz\[1\] = 12000.0 is outside"),
    (lambda: Spectrum(fs_Hz=FS, scale="log"), r"Spectrum.scale = 'log' must be one of"),
    (lambda: EnvelopeSpectrum(fs_Hz=FS, band_Hz=(0.0, 500.0)), r"EnvelopeSpectrum.band_Hz = \(0.0, 500.0\) must lie"),
    (lambda: EnvelopeSpectrum(fs_Hz=FS, band_Hz=(100.0, 500.0), max_frequency_Hz=-1.0),
     r"EnvelopeSpectrum.max_frequency_Hz = -1.0 is outside"),
    (lambda: EnvelopeSpectrum.around_harmonic(fs_Hz=FS, mesh_frequency_Hz=440.0, harmonic=0),
     r"EnvelopeSpectrum.harmonic = 0 must be a positive integer"),
    (lambda: STFT(fs_Hz=FS, hop=0), r"STFT.hop = 0 must be a positive integer"),
    (lambda: STFT(fs_Hz=FS, window_length=2.5), r"STFT.window_length = 2.5 must be a positive integer"),
    (lambda: WignerVille(fs_Hz=FS, n_freqs=511), r"WignerVille.n_freqs = 511 must be even"),
    (lambda: WignerVille(fs_Hz=FS, lag_window_length=254), r"WignerVille.lag_window_length = 254 must be odd"),
    (lambda: WignerVille(fs_Hz=FS, n_freqs=128, lag_window_length=255),
     r"WignerVille.lag_window_length = 255 must be at most n_freqs - 1 = 127"),
    (lambda: WignerVille(fs_Hz=FS, time_window_length=62), r"WignerVille.time_window_length = 62 must be odd"),
    (lambda: WignerVille(fs_Hz=FS, lag_window_length=None, time_window_length=63),
     r"WignerVille.time_window_length = 63 needs a lag_window_length"),
    (lambda: WignerVille(fs_Hz=FS, backend="jax"), r"WignerVille.backend = 'jax' must be one of"),
    (lambda: WignerVille(fs_Hz=FS, hop=-3), r"WignerVille.hop = -3 must be a positive integer"),
])
def test_invalid_parameters_name_the_field(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_bad_signals_are_clear_errors():
    with pytest.raises(ValueError, match="x contains NaN or inf"):
        Spectrum(fs_Hz=FS)(np.array([0.0, np.nan] * 5000))
    with pytest.raises(ValueError, match="fewer than segment_length = 4096"):
        Spectrum(fs_Hz=FS)(np.zeros(100))
    with pytest.raises(ValueError, match="fewer than STFT.window_length = 512"):
        STFT(fs_Hz=FS)(np.zeros(100))
    with pytest.raises(ValueError, match="x must be a real array"):
        WignerVille(fs_Hz=FS)(np.zeros(100, dtype=complex))
