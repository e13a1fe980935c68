"""Speed from the vibration without a tachometer: against analytic speeds, the simulator, and bad input."""

import numpy as np
import pytest

from gear_env import RandomLoad, Scenario, Sensor, simulate
from gear_env.features import OrderSpectrum
from gear_env.features.speed import MIN_CONTRAST, STRONG_CONTRAST, band_limited, estimate_speed
from gear_env.scenario import SolverSettings

FS = 20000.0
Z = 20
MARGIN = int(0.1 * FS)  # both ends: the low-pass's settling (about 1 / B, B = 8.3 Hz here) is not compared
RANGE = (1000.0, 1600.0)


def rms_percent(estimate, reference):
    relative = (estimate - reference) / reference
    return 100.0 * float(np.sqrt(np.mean(relative[MARGIN:-MARGIN] ** 2)))


def synthetic(kind, duration_s, seed):
    """(t, speed [rev/s], angle [rev], x): 8 mesh harmonics of a known angle, amplitudes 1/k, at 10 dB SNR."""
    t = np.arange(round(duration_s * FS)) / FS
    if kind == "sine":  # 22 rev/s +- 4 % at 2 Hz
        speed = 22.0 * (1.0 + 0.04 * np.sin(4.0 * np.pi * t))
        angle = 22.0 * t + 22.0 * 0.04 * (1.0 - np.cos(4.0 * np.pi * t)) / (4.0 * np.pi)
    else:  # a linear chirp from 20 to 24 rev/s
        rate = 4.0 / duration_s
        speed, angle = 20.0 + rate * t, 20.0 * t + 0.5 * rate * t**2
    rng = np.random.default_rng(seed)
    x = sum(np.cos(2.0 * np.pi * Z * k * angle + rng.uniform(0.0, 2.0 * np.pi)) / k for k in range(1, 9))
    return t, speed, angle, x + rng.standard_normal(t.size) * np.sqrt(np.mean(x**2) / 10.0)


@pytest.mark.parametrize("kind, duration_s, seed", [("sine", 1.0, 0), ("chirp", 0.5, 1)])
def test_speed_and_pulses_match_the_analytic_ones(kind, duration_s, seed):
    t, speed, angle, x = synthetic(kind, duration_s, seed)
    est = estimate_speed(x, FS, mesh_order=Z, speed_range_rpm=RANGE)
    assert est.bandwidth_Hz == pytest.approx(RANGE[0] / 120.0)
    # Measured 0.015-0.031 % over 12 such signals (both kinds, 0.5 and 1 s, 3 seeds): the track reads between
    # candidates 0.07 % apart and the noise is white at 10 dB. 0.1 % leaves a factor 3; a track that slips to a
    # wrong harmonic or loses the line errs by > 1 %. Both speeds lie well inside B (gain > 0.999 at 2 Hz), so
    # the raw analytic speed is held to the same bound as the band-limited one.
    assert rms_percent(est.speed_rpm, band_limited(60.0 * speed, FS, est.bandwidth_Hz)) < 0.1
    assert rms_percent(est.speed_rpm, 60.0 * speed) < 0.1
    # Pulse k where the integrated angle is k: measured within 0.22 ms of the analytic crossings over the same
    # 12 signals (0.5 % of a revolution), the integral of the speed error; 0.5 ms is 1 % of a revolution.
    pulses = est.tacho_times_s()
    exact = np.interp(np.arange(np.floor(angle[-1]) + 1), angle, t)
    assert pulses[0] == 0.0
    assert abs(pulses.size - exact.size) <= 1  # a last pulse within the error of the signal's end may differ
    n = min(pulses.size, exact.size)
    assert np.abs(pulses[:n] - exact[:n]).max() < 5e-4


@pytest.fixture(scope="module")
def response():
    sensor = Sensor(channels=("y1",), sample_rate_Hz=FS, snr_dB=10.0)
    return simulate(Scenario(load=RandomLoad(), duration_s=0.5, sensor=sensor, seed=1,
                             solver=SolverSettings(method="exact")))


def test_simulated_speed_within_the_measured_error(response):
    x = response.channel("y1")
    est = estimate_speed(x, FS, mesh_order=Z, speed_range_rpm=(1000.0, 1500.0))
    # Measured 0.228 % against the band-limited speed (B = 8.3 Hz) and 1.17 % against the raw one, whose
    # random load has content far above B; seeds 2 and 3 give 0.37 % and 0.20 %. The run is deterministic: the
    # margin covers other platforms' roundoff in the simulator and the FFTs.
    assert rms_percent(est.speed_rpm, band_limited(response.speed_rpm, FS, est.bandwidth_Hz)) < 0.3
    assert est.contrast.max() > MIN_CONTRAST
    assert not est.weak  # measured contrasts 21.1, 6.8, 6.6, 4.4, ...


def test_a_track_that_one_harmonic_alone_holds_is_weak():
    t, _, angle, x = synthetic("sine", 1.0, 0)
    many = estimate_speed(x, FS, mesh_order=Z, speed_range_rpm=RANGE)
    # Eight harmonics at 10 dB: measured contrasts 7.7, 6.4, 5.8, 4.8, 3.8, 3.0, 2.5, 1.9.
    assert not many.weak and many.strong_harmonics == np.sum(many.contrast >= STRONG_CONTRAST) >= 4
    rng = np.random.default_rng(0)
    one = np.cos(2.0 * np.pi * 3 * Z * angle)
    one += rng.standard_normal(t.size) * np.sqrt(np.mean(one**2) / 10.0)
    est = estimate_speed(one, FS, mesh_order=Z, speed_range_rpm=RANGE)
    # One harmonic, order 3 Z, at 10 dB: measured 3.2 for it, at most 0.4 for every other. It is found (above
    # MIN_CONTRAST), and weak: no second harmonic confirms it.
    assert est.contrast.max() > MIN_CONTRAST and np.sum(est.contrast >= 1.0) == 1
    assert est.weak and est.strong_harmonics == 1


def test_channels_are_fused():
    """One channel as (1, n) gives the bits of (n,); the channels of one gearbox are fused: beside a channel
    of noise alone the estimate stays where the live channel puts it, and four channels each at -9 dB
    (independent noise) err about half as much as one."""
    t, speed, angle, x = synthetic("sine", 1.0, 0)
    alone = estimate_speed(x, FS, mesh_order=Z, speed_range_rpm=RANGE)
    one = estimate_speed(x[None], FS, mesh_order=Z, speed_range_rpm=RANGE)
    np.testing.assert_array_equal(one.speed_rpm, alone.speed_rpm)
    noise = np.random.default_rng(9).standard_normal(t.size)
    beside = estimate_speed(np.stack([x, noise]), FS, mesh_order=Z, speed_range_rpm=RANGE)
    reference = band_limited(60.0 * speed, FS, alone.bandwidth_Hz)
    assert rms_percent(beside.speed_rpm, reference) < 0.1  # the harmonic sum of noise is flat
    rng = np.random.default_rng(3)
    clean = sum(np.cos(2.0 * np.pi * Z * k * angle) / k for k in range(1, 9))
    quiet = np.stack([clean + rng.standard_normal(t.size) * np.sqrt(np.mean(clean**2) * 10**0.9) for _ in range(4)])
    single, fused = (rms_percent(estimate_speed(c, FS, mesh_order=Z, speed_range_rpm=RANGE).speed_rpm, reference)
                     for c in (quiet[0], quiet))
    # Measured 0.435 % for one channel, 0.350 % for two, 0.224 % for four (at -3, -6, -12 dB: 0.142 / 0.089,
    # 0.249 / 0.144, 0.652 / 0.300): averaging the compressed spectrograms halves the error with four channels.
    assert fused < 0.6 * single and fused < 0.3, (single, fused)


def test_synthetic_tachometer_puts_the_mesh_line_at_its_order(response):
    x = response.channel("y1")
    pulses = estimate_speed(x, FS, mesh_order=Z, speed_range_rpm=(1000.0, 1500.0)).tacho_times_s()
    revolutions = min(pulses.size, response.tacho_times_s.size) - 1
    spectrum = OrderSpectrum(samples_per_rev=256, revolutions=revolutions, max_order=80)
    near = None
    for tacho in (response.tacho_times_s, pulses):
        feature = spectrum(x, FS, tacho)
        orders, amp = feature.axes["order"], feature.values
        near = (orders > Z - 1) & (orders < Z + 1)
        # The line stands out (measured 3.6 and 2.9 times the median with the true and the synthetic pulses)
        # and peaks within one bin (1 / revolutions order) of Z (measured: on Z, one bin above).
        assert amp[orders == Z][0] > 2.0 * np.median(amp)
        assert abs(orders[near][np.argmax(amp[near])] - Z) <= 1.0 / revolutions + 1e-9
    assert near is not None


def test_same_input_same_output(response):
    x = response.channel("y1")
    a = estimate_speed(x, FS, mesh_order=Z, speed_range_rpm=(1000.0, 1500.0))
    b = estimate_speed(x.copy(), FS, mesh_order=Z, speed_range_rpm=(1000.0, 1500.0))
    assert np.array_equal(a.speed_rpm, b.speed_rpm)
    assert np.array_equal(a.tacho_times_s(), b.tacho_times_s())


def test_band_limited_is_the_stated_filter():
    t = np.arange(20000) / FS
    for f, gain in ((2.0, 1.0), (10.0, 0.5), (30.0, 0.0)):
        out = band_limited(1000.0 + np.sin(2 * np.pi * f * t), FS, 10.0) - 1000.0
        assert np.max(np.abs(out[MARGIN:-MARGIN])) == pytest.approx(gain, abs=0.01)


def good_signal():
    return synthetic("sine", 1.0, 0)[3]


@pytest.mark.parametrize(
    "change, match",
    [
        ({"x": np.r_[good_signal()[:-1], np.nan]}, "x contains NaN or inf"),
        ({"x": np.ones((2, 2, 20000))}, r"x must be one signal \(n,\) or the channels of one gearbox \(channels, "
                                        r"n\); got shape \(2, 2, 20000\)"),
        ({"fs_Hz": 0.0}, r"estimate_speed\.fs_Hz = 0\.0 is outside the allowed range"),
        ({"fs_Hz": -20000.0}, r"estimate_speed\.fs_Hz = -20000\.0 is outside"),
        ({"mesh_order": 0}, r"estimate_speed\.mesh_order = 0 must be a positive integer"),
        ({"mesh_order": 2.5}, r"estimate_speed\.mesh_order = 2\.5 must be a positive integer"),
        ({"speed_range_rpm": (0.0, 1500.0)}, r"speed_range_rpm\[0\] = 0\.0 is outside the allowed range \(0, inf\]"),
        ({"speed_range_rpm": (1500.0, 1000.0)}, r"speed_range_rpm\[1\] = 1000\.0 is outside the allowed range "
                                                r"\(1500, inf\]"),
        ({"speed_range_rpm": (1000.0, 1000.0)}, r"speed_range_rpm\[1\] = 1000\.0 is outside"),
        ({"speed_range_rpm": 1500.0}, r"speed_range_rpm = 1500\.0 must be a \(low, high\) pair"),
        ({"speed_range_rpm": (1000.0, 40000.0)}, r"speed_range_rpm = \(1000\.0, 40000\.0\) with mesh_order = 20 "
                                                 r"puts the mesh frequency up to 13333\.3 Hz, not below fs_Hz / 2"),
        ({"x": good_signal()[:4000]}, r"x has 4000 samples \(0\.2 s\), 3\.33 revolutions at 1000 rpm: fewer than "
                                      r"the 4 needed; give at least 4800 samples"),
        ({"bandwidth_Hz": 20.0}, r"estimate_speed\.bandwidth_Hz = 20\.0 is outside the allowed range \(0, 16\.6"),
        ({"bandwidth_Hz": 0.0}, r"estimate_speed\.bandwidth_Hz = 0\.0 is outside"),
        ({"x": np.random.default_rng(0).standard_normal(20000)}, r"no mesh harmonic found above the noise: the "
                                                                r"best, order \d+, has a contrast of"),
    ],
)
def test_bad_input_is_refused_with_its_name(change, match):
    args = {"x": good_signal(), "fs_Hz": FS, "mesh_order": Z, "speed_range_rpm": (1000.0, 1600.0),
            "bandwidth_Hz": None} | change
    x, fs = args.pop("x"), args.pop("fs_Hz")
    with pytest.raises(ValueError, match=match):
        estimate_speed(x, fs, **args)


def test_band_limited_refuses_a_bandwidth_past_nyquist():
    with pytest.raises(ValueError, match=r"band_limited\.bandwidth_Hz = 20000\.0 is outside"):
        band_limited(np.ones(1000), FS, 20000.0)
