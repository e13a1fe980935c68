"""Fast kurtogram (Antoni 2007) and the envelope order spectrum of its band."""

import math

import numpy as np
import pytest
from scipy import signal
from scipy.optimize import brentq

from gear_env.features.kurtogram import EnvelopeOrderSpectrum, FastKurtogram

FS = 20000.0


def ringing_train(t, resonance_Hz=3000.0, decay_per_s=1000.0, rate_Hz=23.0, amplitude=3.0):
    """Impulses every 1 / rate_Hz, each ringing a resonance (damping ratio 0.053, time constant 1 ms)."""
    x = np.zeros_like(t)
    for t0 in np.arange(0.005, t[-1], 1.0 / rate_Hz):
        tau = t[t >= t0] - t0
        x[t >= t0] += amplitude * np.exp(-decay_per_s * tau) * np.sin(2 * np.pi * resonance_Hz * tau)
    return x


@pytest.fixture(scope="module")
def bursts_in_noise():
    """1 s: the ringing train, unit white Gaussian noise and a 7 kHz sine of amplitude 5."""
    t = np.arange(20000) / FS
    rng = np.random.default_rng(0)
    return ringing_train(t) + rng.standard_normal(t.size) + 5.0 * np.sin(2 * np.pi * 7000.0 * t)


# --- A direct computation of one band, from the filters of Antoni's
# Fast_Kurtogram.m, one node at a time along the band's path in the tree (as
# its K_wpQ_filt does), independent of the module's vectorized tree.
_H = signal.firwin(17, 0.4) * np.exp(2j * np.pi * np.arange(17) / 8)
_G = np.array([(-1.0) ** (k + 1) * _H[15 - k] for k in range(16)])
_H1 = signal.firwin(25, 0.4 * 2 / 3) * np.exp(2j * np.pi * np.arange(25) / 12)
_THIRDS = [_H1, _H1 * np.exp(2j * np.pi * np.arange(25) / 6), _H1 * np.exp(2j * np.pi * np.arange(25) / 3)]


def direct_band_kurtosis(x, level, index):
    """E|c|^4 / (E|c|^2)^2 - 2 of band ``index`` of ``level`` (k, or k + log2 3 for a third of level k)."""
    c = x - x.mean()
    dyadic = int(math.floor(level + 1e-9))
    third = None
    if abs(level - round(level)) > 1e-9:  # a third of level k = level - log2(3)
        dyadic, third = int(round(level - math.log2(3))), index % 3
        index //= 3
    skip = 0
    for bit in (index >> np.arange(dyadic - 1, -1, -1)) & 1:  # root to leaf: 0 = low half, 1 = high half
        if bit == 0:
            c, skip = signal.lfilter(_H, 1.0, c)[1::2], 16
        else:
            c = signal.lfilter(_G, 1.0, c)[1::2]
            c, skip = c * (-1.0) ** np.arange(1, c.size + 1), 15
    if third is not None:
        c, skip = signal.lfilter(_THIRDS[third], 1.0, c)[2::3], 16
    c = c[skip:] - c[skip:].mean()
    p = np.abs(c) ** 2
    return np.mean(p**2) / np.mean(p) ** 2 - 2.0


def band_value(kurtogram, level, frequency_Hz):
    """Map entry of the band of ``level`` that contains ``frequency_Hz``."""
    feature = kurtogram.kurtosis
    row = int(np.argmin(np.abs(feature.axes["level"] - level)))
    col = int(np.argmin(np.abs(feature.axes["frequency_Hz"] - frequency_Hz)))
    return float(feature.values[row, col])


def test_kurtogram_finds_the_resonance_not_the_sine(bursts_in_noise):
    x = bursts_in_noise
    result = FastKurtogram(levels=6)(x, FS)
    low, high = result.band_Hz
    assert low < 3000.0 < high and not low < 7000.0 < high
    # Measured: level 5, [2812.5, 3125] Hz, K = 2.28: the 312.5 Hz band
    # matches the ringing's bandwidth (2 x 1000 / 2 pi = 318 Hz).
    assert result.level == 5.0 and result.bandwidth_Hz == 312.5 and result.centre_Hz == 2968.75
    assert result.max_kurtosis > 1.5
    index = int(result.centre_Hz / result.bandwidth_Hz)
    assert result.max_kurtosis == pytest.approx(direct_band_kurtosis(x, result.level, index), rel=1e-9)
    # The map holds the same value over the band's columns (float32).
    assert band_value(result, 5.0, 3000.0) == pytest.approx(result.max_kurtosis, rel=1e-6)
    # A 1/3 band, through the 3-band split: the thirds of level 3 (level
    # 3 + log2 3, 24 bands of 416.7 Hz); band 7, [2916.7, 3333.3] Hz, is the
    # middle third of node 2 of level 3 and holds the resonance.
    third_level = 3 + math.log2(3)
    assert band_value(result, third_level, 3000.0) == pytest.approx(
        direct_band_kurtosis(x, third_level, 7), rel=1e-6)
    # The tone dominates its band and the whole signal: negative kurtosis
    # (-1 for a pure tone; the real signal alone would be -1.5).
    assert band_value(result, 5.0, 7000.0) < -0.5
    assert result.kurtosis.values[0, 0] < -1.0


def test_kurtogram_shape_axes_and_dtype(bursts_in_noise):
    result = FastKurtogram(levels=4)(bursts_in_noise, FS)
    feature = result.kurtosis
    assert feature.values.dtype == np.float32 and feature.values.shape == (8, 48) == feature.shape
    np.testing.assert_allclose(feature.axes["level"],
                               [0, 1, math.log2(3), 2, 1 + math.log2(3), 3, 2 + math.log2(3), 4])
    np.testing.assert_allclose(feature.axes["frequency_Hz"], (np.arange(48) + 0.5) * FS / 96)
    # A band of level k fills 48 / 2^k columns: level 2, band 1 = columns 12-23.
    assert np.all(feature.values[3, 12:24] == feature.values[3, 12])
    assert feature.values[3, 11] != feature.values[3, 12]


def test_white_gaussian_noise_has_spectral_kurtosis_near_zero():
    n, levels = 2**15, 6
    x = np.random.default_rng(3).standard_normal(n)
    for measure, variance in (("kurtosis", 4.0), ("robust", 256 / math.pi**3 - 80 / math.pi**2)):
        result = FastKurtogram(levels=levels, measure=measure)(x, FS)
        values, axes = result.kurtosis.values, result.kurtosis.axes
        # A band of level l is a complex signal of n 2^-l samples; the
        # kurtosis of N circular complex Gaussian samples has standard
        # deviation sqrt(4 / N) (delta method on E p^2 / (E p)^2 for the
        # exponential p = |c|^2), the robust measure sqrt(0.151 / N); over
        # 200 signals the spread of the inner bands measured 0.94-1.07 times
        # these. 6 sigma: ~300 bands, and the estimate's tails are heavier
        # than Gaussian at a few hundred samples.
        for row, level in enumerate(axes["level"]):
            count = round(2**level)
            bands = values[row, :: values.shape[-1] // count]
            if row == 0:
                # The real signal: E x^4 / (E x^2)^2 - 3, sd sqrt(24 / n) (Gaussian: kurt; robust: smaller).
                assert abs(bands[0]) < 6 * math.sqrt(24 / n), measure
                continue
            sigma = math.sqrt(variance / (n * 2**-level))
            assert np.all(np.abs(bands[1:-1]) < 6 * sigma), (measure, level)
            # The bands touching 0 Hz and Nyquist: the SK of a real Gaussian
            # signal is 1 at those two frequencies (Antoni 2006), and the
            # short quasi-analytic filters take part of these bands' power
            # from across them (non-circular). Measured over 200 signals: a
            # bias of +0.09 to +0.19 (kurtosis), +0.015 to +0.03 (robust).
            bias = 0.2 if measure == "kurtosis" else 0.04
            assert np.all(bands[[0, -1]] > -6 * sigma), (measure, level)
            assert np.all(bands[[0, -1]] < bias + 6 * sigma), (measure, level)


def modulated_moments(m):
    """Closed forms for the envelope 1 + m cos: (kurtosis, robust) of the complex envelope."""
    # E(1 + m cos)^2 = 1 + m^2 / 2; E(1 + m cos)^4 = 1 + 3 m^2 + 3 m^4 / 8;
    # E(1 + m cos) = 1 (m <= 1, so the envelope is 1 + m cos itself).
    kurtosis = (1 + 3 * m**2 + 3 * m**4 / 8) / (1 + m**2 / 2) ** 2 - 2
    robust = (1 + m**2 / 2) - 4 / math.pi
    return kurtosis, robust


@pytest.mark.parametrize("centre_Hz, level, decimation", [
    (3750.0, 2.0, 4),              # band 1 of level 2, [2500, 5000] Hz
    (1875.0, 3.0, 8),              # band 1 of level 3, [1250, 2500] Hz
    (5000.0, math.log2(3), 3),     # the middle third, [3333, 6667] Hz
])
@pytest.mark.parametrize("m", [0.0, 0.5, 1.0])
def test_kurtosis_of_an_amplitude_modulated_tone_matches_the_closed_form(centre_Hz, level, decimation, m):
    # (1 + m cos(2 pi fm t)) cos(2 pi fc t) at a band's centre: its complex
    # envelope is (1 + m cos) e^(j phi) (the filter gain cancels). fm gives
    # exactly 80 cycles over the samples kept (n / decimation - 16), so the
    # sample means are the exact ones; what is left is the filters' gain
    # slope over the +-49 Hz sidebands (measured <= 3.2e-4).
    n = 2**15
    t = np.arange(n) / FS
    fm = 80 * FS / ((n // decimation - 16) * decimation)
    x = (1 + m * np.cos(2 * np.pi * fm * t + 0.7)) * np.cos(2 * np.pi * centre_Hz * t + 0.3)
    kurtosis, robust = modulated_moments(m)
    assert band_value(FastKurtogram(levels=5)(x, FS), level, centre_Hz) == pytest.approx(kurtosis, abs=1e-3)
    assert band_value(FastKurtogram(levels=5, measure="robust")(x, FS), level, centre_Hz) == pytest.approx(
        robust, abs=1e-3)


def test_level_zero_is_the_real_kurtosis_of_the_signal():
    # Level 0 is the signal itself, real: E x^4 / (E x^2)^2 - 3, for a sine
    # (3/8) / (1/2)^2 - 3 = -1.5.
    t = np.arange(2**14) / FS
    result = FastKurtogram(levels=4)(np.sin(2 * np.pi * 1234.5 * t), FS)
    assert result.kurtosis.values[0, 0] == pytest.approx(-1.5, abs=1e-3)
    # All bands <= 0 (a tone reads -1 in its band, ~0 elsewhere up to roundoff):
    # Antoni's selection on max(K, 0) then picks the whole band, level 0.
    assert result.max_kurtosis < 1e-3
    assert result.level == 0.0 and tuple(result.band_Hz) == (0.0, FS / 2)


# --- Envelope order spectrum under a varying speed --------------------------

def speed_angle(t):
    """Shaft angle [rev] for the speed 20 + 4 sin(pi t) rev/s, theta(0) = 0."""
    return 20.0 * t + 4.0 / np.pi * (1.0 - np.cos(np.pi * t))


@pytest.fixture(scope="module")
def varying_speed():
    """2 s at 20 kHz and the exact pulse times (the angle crossing each integer, to 1e-13 s)."""
    t = np.arange(40000) / FS
    revs = range(int(np.floor(speed_angle(t[-1]))) + 1)
    pulses = np.array([brentq(lambda s, k=k: speed_angle(s) - k, 0.0, t[-1], xtol=1e-13) for k in revs])
    return t, pulses


def fault_signal(t, rng, revolutions_per_hit=3, kappa=20.0):
    """A 3 kHz resonance excited once per ``revolutions_per_hit`` revolutions, in noise, with a strong tone."""
    theta = speed_angle(t)
    # A von Mises bump of the shaft angle: impulsive, and its squared
    # envelope's strongest line (besides 0) is its fundamental, I_1(2 kappa).
    envelope = np.exp(kappa * (np.cos(2 * np.pi * theta / revolutions_per_hit) - 1.0))
    return (2.0 * envelope * np.sin(2 * np.pi * 3000.0 * t) + rng.standard_normal(t.size)
            + 5.0 * np.sin(2 * np.pi * 7000.0 * t))


@pytest.mark.parametrize("revolutions_per_hit", [3, 4])
def test_envelope_order_spectrum_peaks_at_the_fault_order(varying_speed, revolutions_per_hit):
    t, pulses = varying_speed
    x = fault_signal(t, np.random.default_rng(revolutions_per_hit), revolutions_per_hit)
    extract = EnvelopeOrderSpectrum(samples_per_rev=64, max_order=5.0)
    low, high = extract.bands(x, FS)
    assert low < 3000.0 < high and not low < 7000.0 < high
    spectrum = extract(x, FS, pulses)
    orders, amplitude = spectrum.axes["order"], spectrum.values
    n_rev = pulses.size - 1
    assert spectrum.values.shape == (round(5.0 * n_rev) + 1,)
    assert orders[1] == pytest.approx(1.0 / n_rev)
    peak = orders[np.argmax(amplitude)]
    assert abs(peak - 1.0 / revolutions_per_hit) <= 1.0 / n_rev
    # The bumps' harmonics follow (I_j(2 kappa) decays slowly: measured 0.40,
    # 0.38, 0.35, ... for k = 3); every strong peak is one of them, within a
    # bin. Without order tracking they would smear over the speed's +-20 %.
    peaks, _ = signal.find_peaks(amplitude, height=0.3 * amplitude.max())
    harmonic = orders[peaks] * revolutions_per_hit
    assert peaks.size >= 4
    assert np.all(np.abs(harmonic - np.round(harmonic)) <= revolutions_per_hit / n_rev)


def test_envelope_order_spectrum_reads_the_modulation_amplitude(varying_speed):
    # A carrier of amplitude A at 3 kHz, modulated as 1 + m cos(2 pi theta / 3):
    # squared envelope A^2 (1 + m^2 / 2 + 2 m cos + m^2 / 2 cos 2(.)), so order
    # 1/3 reads 2 m A^2 and order 2/3 reads m^2 A^2 / 2. 30 revolutions put
    # both on bins.
    t, pulses = varying_speed
    a, m = 1.5, 0.4
    x = a * (1 + m * np.cos(2 * np.pi * speed_angle(t) / 3)) * np.cos(2 * np.pi * 3000.0 * t)
    spectrum = EnvelopeOrderSpectrum(samples_per_rev=64, max_order=2.0, revolutions=30,
                                     band_Hz=(2000.0, 4000.0))(x, FS, pulses)
    orders, amplitude = spectrum.axes["order"], spectrum.values
    assert orders[10] == pytest.approx(1 / 3) and orders[20] == pytest.approx(2 / 3)
    # Measured: relative errors 6e-8 and 6e-7 (a slow speed change, which the
    # spline through the pulses follows closely, and a flat band).
    assert amplitude[10] == pytest.approx(2 * m * a**2, rel=1e-3)
    assert amplitude[20] == pytest.approx(m**2 * a**2 / 2, rel=1e-3)
    # The mean is removed over the angle; what is left at order 0 is the
    # Hann-weighted mean (measured 1.1e-3 of the line).
    assert amplitude[0] < 1e-2 * amplitude[10]
    db = EnvelopeOrderSpectrum(samples_per_rev=64, max_order=2.0, revolutions=30, band_Hz=(2000.0, 4000.0),
                               scale="dB")(x, FS, pulses)
    assert db.values[10] == pytest.approx(20 * np.log10(amplitude[10]), abs=1e-4)


def test_batches_give_each_signal_the_same_bits_as_a_call_alone(varying_speed):
    t, pulses = varying_speed
    rng = np.random.default_rng(7)
    x = np.stack([fault_signal(t, rng, 3), fault_signal(t, rng, 4), rng.standard_normal(t.size),
                  fault_signal(t, rng, 3)[::-1]]).reshape(2, 2, -1)
    kurtogram = FastKurtogram(levels=5)
    extract = EnvelopeOrderSpectrum(samples_per_rev=32, max_order=3.0)
    batch_map, batch_spectrum = kurtogram(x, FS), extract(x, FS, pulses)
    assert batch_map.kurtosis.values.shape == (2, 2, 10, 96) and batch_map.band_Hz.shape == (2, 2, 2)
    assert batch_spectrum.values.shape == (2, 2, *batch_spectrum.shape)
    for i in np.ndindex(2, 2):
        alone = kurtogram(x[i], FS)
        np.testing.assert_array_equal(batch_map.kurtosis.values[i], alone.kurtosis.values)
        np.testing.assert_array_equal(batch_map.band_Hz[i], alone.band_Hz)
        assert batch_map.max_kurtosis[i] == alone.max_kurtosis
        np.testing.assert_array_equal(batch_spectrum.values[i], extract(x[i], FS, pulses).values)
    # Deterministic: the same call twice gives the same bits.
    np.testing.assert_array_equal(extract(x, FS, pulses).values, batch_spectrum.values)
    np.testing.assert_array_equal(kurtogram(x, FS).kurtosis.values, batch_map.kurtosis.values)


@pytest.mark.parametrize("make, match", [
    (lambda: FastKurtogram(levels=0), r"FastKurtogram\.levels = 0 must be a positive integer"),
    (lambda: FastKurtogram(levels=2.5), r"FastKurtogram\.levels = 2\.5"),
    (lambda: FastKurtogram(levels=True), r"FastKurtogram\.levels = True"),
    (lambda: FastKurtogram(measure="kurt2"), r"FastKurtogram\.measure = 'kurt2' must be one of"),
    (lambda: EnvelopeOrderSpectrum(samples_per_rev=31), r"EnvelopeOrderSpectrum\.samples_per_rev = 31.*>= 8"),
    (lambda: EnvelopeOrderSpectrum(samples_per_rev=64, max_order=40.0),
     r"EnvelopeOrderSpectrum\.max_order = 40\.0 is outside"),
    (lambda: EnvelopeOrderSpectrum(max_order=0.0), r"EnvelopeOrderSpectrum\.max_order = 0\.0"),
    (lambda: EnvelopeOrderSpectrum(revolutions=0), r"EnvelopeOrderSpectrum\.revolutions = 0"),
    (lambda: EnvelopeOrderSpectrum(band_Hz=[100.0, 200.0]), r"EnvelopeOrderSpectrum\.band_Hz = \[100\.0, 200\.0\]"),
    (lambda: EnvelopeOrderSpectrum(band_Hz=(300.0, 200.0)), r"EnvelopeOrderSpectrum\.band_Hz\[1\] = 200\.0"),
    (lambda: EnvelopeOrderSpectrum(band_Hz=(-1.0, 200.0)), r"EnvelopeOrderSpectrum\.band_Hz\[0\] = -1\.0"),
    (lambda: EnvelopeOrderSpectrum(levels=-1), r"EnvelopeOrderSpectrum\.levels = -1"),
    (lambda: EnvelopeOrderSpectrum(filter_order=0), r"EnvelopeOrderSpectrum\.filter_order = 0"),
    (lambda: EnvelopeOrderSpectrum(scale="log"), r"EnvelopeOrderSpectrum\.scale = 'log' must be one of"),
])
def test_bad_parameters_are_refused_by_name(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_bad_inputs_are_refused_clearly(varying_speed):
    t, pulses = varying_speed
    x = np.random.default_rng(0).standard_normal(t.size)
    kurtogram, extract = FastKurtogram(levels=4), EnvelopeOrderSpectrum(samples_per_rev=32, levels=4)
    with pytest.raises(ValueError, match=r"FastKurtogram\.fs_Hz = 0\.0"):
        kurtogram(x, 0.0)
    with pytest.raises(ValueError, match="NaN or inf"):
        kurtogram(np.r_[x[:-1], np.nan], FS)
    with pytest.raises(ValueError, match="must be a real array"):
        kurtogram(x.astype(complex), FS)
    with pytest.raises(ValueError, match=r"EnvelopeOrderSpectrum\.fs_Hz = -1\.0"):
        extract(x, -1.0, pulses)
    with pytest.raises(ValueError, match="strictly increasing"):
        extract(x, FS, pulses[::-1])
    with pytest.raises(ValueError, match="at least 3"):
        extract(x, FS, pulses[:2])
    with pytest.raises(ValueError, match="outside the signal"):
        extract(x[: x.size // 2], FS, pulses)
    with pytest.raises(ValueError, match=r"EnvelopeOrderSpectrum\.revolutions = 500 exceeds the \d+ whole"):
        EnvelopeOrderSpectrum(samples_per_rev=32, revolutions=500, levels=4)(x, FS, pulses)
    # The band is checked against the call's Nyquist frequency.
    with pytest.raises(ValueError, match=r"EnvelopeOrderSpectrum\.band_Hz\[1\] = 12000\.0 is outside"):
        EnvelopeOrderSpectrum(band_Hz=(1000.0, 12000.0))(x, FS, pulses)


def test_a_signal_too_short_for_the_levels_is_refused():
    x = np.random.default_rng(0).standard_normal(2**13)
    # Fast_Kurtogram.m's rule: levels <= log2(n) - 7, 128 samples per finest band.
    assert FastKurtogram(levels=6)(x, FS).kurtosis.shape == (12, 192)
    with pytest.raises(ValueError, match=r"8191 samples, too short for FastKurtogram\.levels = 6.*at least "
                                         r"2\*\*\(levels \+ 7\) = 8192.*use levels <= 5"):
        FastKurtogram(levels=6)(x[:-1], FS)
    t = np.arange(2**13 - 1) / FS
    pulses = np.arange(0.0, t[-1], 0.05)
    with pytest.raises(ValueError, match=r"too short for EnvelopeOrderSpectrum\.levels = 6"):
        EnvelopeOrderSpectrum(levels=6)(x[:-1], FS, pulses)
    # A given band needs no kurtogram, so no minimum length.
    spectrum = EnvelopeOrderSpectrum(samples_per_rev=16, levels=6, band_Hz=(2000.0, 4000.0))(x[:-1], FS, pulses)
    assert spectrum.values.shape == (8 * (pulses.size - 1) + 1,)


@pytest.mark.parametrize(("fs_Hz", "duration_s", "levels"), [(20000.0, 0.25, 5), (12800.0, 0.25, 4),
                                                             (20000.0, 0.5, 5), (2048.0, 0.25, 1)])
def test_auto_levels_go_as_deep_as_the_window_allows(fs_Hz, duration_s, levels):
    """``levels = "auto"`` (the shipped recipes' block) gives the bits of the deepest level the window allows,
    at most 5: at 12.8 kHz a 0.25 s window (3200 samples) takes 4, where the 5 the block used to give
    aborted; a window too short for any level is named."""
    t = np.arange(int(round(fs_Hz * duration_s))) / fs_Hz
    x = ringing_train(t, resonance_Hz=fs_Hz / 6.0) + np.random.default_rng(1).standard_normal(t.size)
    pulses = np.arange(0.0, t[-1], 0.02)
    auto = EnvelopeOrderSpectrum(samples_per_rev=32, levels="auto")
    assert auto.bands(x, fs_Hz).tolist() == EnvelopeOrderSpectrum(samples_per_rev=32, levels=levels).bands(
        x, fs_Hz).tolist()
    np.testing.assert_array_equal(auto(x, fs_Hz, pulses).values,
                                  EnvelopeOrderSpectrum(samples_per_rev=32, levels=levels)(x, fs_Hz, pulses).values)
    with pytest.raises(ValueError, match=r"the signal has 255 samples, too short for any kurtogram "
                                         r"\(EnvelopeOrderSpectrum\.levels = 'auto'\)"):
        auto(x[:255], fs_Hz, pulses[pulses < 254 / fs_Hz])
    with pytest.raises(ValueError, match=r"EnvelopeOrderSpectrum\.levels = 'deep' must be an integer or 'auto'"):
        from gear_env.serialize import from_dict

        from_dict(EnvelopeOrderSpectrum, {"levels": "deep"})
