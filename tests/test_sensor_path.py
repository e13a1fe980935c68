"""The sensor path: orientation, transfer resonances, gain, pink noise, mains, spikes."""

import math

import numpy as np
import pytest
import scipy.signal

from gear_env import Scenario, Sensor, SolverSettings, simulate
from gear_env.physics.sensor_path import Resonance, SensorPath

FS = 20000.0


def _path_output(path: SensorPath, x: np.ndarray, lead: int, seed: int = 0) -> np.ndarray:
    return path.apply(x, FS, lead, np.random.default_rng(seed))


def _amplitude(y: np.ndarray, f: float) -> complex:
    """Least-squares complex amplitude A of y = Re(A e^{i 2 pi f t})."""
    t = np.arange(y.size) / FS
    basis = np.stack([np.cos(2 * np.pi * f * t), -np.sin(2 * np.pi * f * t)], axis=1)
    a, b = np.linalg.lstsq(basis, y, rcond=None)[0]
    return a + 1j * b


def test_orientation_projects_both_axes_of_the_block():
    base = Scenario(duration_s=0.05, sensor=Sensor(channels=("x1", "y1", "y2")),
                    solver=SolverSettings(method="exact", warmup_s=0.02))
    clean = simulate(base)
    turned = simulate(Scenario(**vars(base) | {"sensor": Sensor(channels=("y1", "y2"),
                                                                path=SensorPath(orientation_deg=25.0))}))
    c, s = math.cos(math.radians(25.0)), math.sin(math.radians(25.0))
    x1, y1 = clean.channel("x1"), clean.channel("y1")
    np.testing.assert_allclose(turned.channel("y1"), c * y1 - s * x1, rtol=1e-12, atol=1e-9 * np.abs(y1).max())
    y2_clean = simulate(Scenario(**vars(base) | {"sensor": Sensor(channels=("x2", "y2"))}))
    np.testing.assert_allclose(turned.channel("y2"), c * y2_clean.channel("y2") - s * y2_clean.channel("x2"),
                               rtol=1e-12, atol=1e-9 * np.abs(y1).max())


@pytest.mark.parametrize("f", [600.0, 2500.0, 3000.0, 6000.0])
def test_resonance_gain_is_the_prewarped_analog_response(f):
    """Bilinear transform: the digital response at f equals the analog one at 2 fs tan(pi f / fs) with the
    resonance pre-warped the same way, so at f_i exactly 1 + g. Filtered from rest ``lead`` samples before
    t = 0, the output is the steady state from its first sample (within 1e-3 of the amplitude), which
    starting at t = 0 is not."""
    r = Resonance(frequency_Hz=3000.0, damping_ratio=0.04, gain=2.5)
    path = SensorPath(resonances=(r,))
    lead = math.ceil(path.lead_s * FS)
    n = 4000
    t = (np.arange(lead + n) - lead) / FS
    y = _path_output(path, np.cos(2 * np.pi * f * t), lead)
    wd = 2 * FS * math.tan(math.pi * f / FS)
    wi = 2 * FS * math.tan(math.pi * r.frequency_Hz / FS)
    s = 1j * wd
    expected = 1 + r.gain * (2 * r.damping_ratio * wi * s) / (s * s + 2 * r.damping_ratio * wi * s + wi * wi)
    if f == 3000.0:
        assert expected == pytest.approx(1 + r.gain, rel=1e-12)
    steady = np.real(expected * np.exp(2j * np.pi * f * t[lead:]))
    assert np.abs(y - steady).max() < 1e-3 * abs(expected)
    cold = _path_output(path, np.cos(2 * np.pi * f * t[lead:]), 0)
    if abs(f - 3000.0) < 1000.0:  # near the resonance the filter's start is visible without the lead
        assert np.abs(cold - steady).max() > 1e-2 * abs(expected)


def test_resonances_act_in_parallel_with_residues_of_either_sign():
    """H = 1 + sum_i g_i B_i(s): two modes of opposite residues give the sum of their band-passes (not their
    cascade), and the negative one pulls the response below the direct path's 1 at its mode (1 + g there)."""
    a = Resonance(frequency_Hz=2000.0, damping_ratio=0.03, gain=2.0)
    b = Resonance(frequency_Hz=2600.0, damping_ratio=0.03, gain=-1.5)
    both = SensorPath(resonances=(a, b))
    lead = math.ceil(both.lead_s * FS)
    x = np.random.default_rng(3).standard_normal(lead + 8000)
    y = _path_output(both, x, lead)
    one, other = (_path_output(SensorPath(resonances=(r,)), x, lead) - x[lead:] for r in (a, b))
    np.testing.assert_allclose(y, x[lead:] + one + other, atol=1e-9 * np.abs(y).max())
    f = 2600.0
    t = (np.arange(lead + 8000) - lead) / FS
    s = 2j * FS * math.tan(math.pi * f / FS)

    def band(r):
        w = 2 * FS * math.tan(math.pi * r.frequency_Hz / FS)
        return 2 * r.damping_ratio * w * s / (s * s + 2 * r.damping_ratio * w * s + w * w)

    expected = 1 + a.gain * band(a) + b.gain * band(b)
    assert abs(expected) < 0.8
    assert _amplitude(_path_output(both, np.cos(2 * np.pi * f * t), lead), f) == pytest.approx(expected, abs=1e-3)


def test_the_resonance_bank_is_scipys_filters_summed_bit_for_bit():
    """Second route: the one-pass bank (a compiled loop over samples and modes) against scipy.signal.lfilter of
    each mode's (b0, 0, -b0) / (1, a1, a2) from rest, summed in the modes' order: the same bits."""
    from gear_env.physics.sensor_path import _bandpass, _resonance_bank

    rng = np.random.default_rng(5)
    modes = [Resonance(frequency_Hz=f, damping_ratio=z, gain=g) for f, z, g in
             zip(rng.uniform(300.0, 9000.0, 24), rng.uniform(0.01, 0.1, 24), rng.uniform(-1.0, 3.0, 24), strict=True)]
    x = rng.standard_normal(6000)
    expected = x
    for r in modes:
        b0, a1, a2 = _bandpass(r, FS)
        expected = expected + r.gain * scipy.signal.lfilter([b0, 0.0, -b0], [1.0, a1, a2], x)
    got = _resonance_bank(x, np.array([(*_bandpass(r, FS), r.gain) for r in modes]))
    assert np.array_equal(got, expected)


def test_bearing_noise_is_white_at_its_level_before_the_resonances():
    t = np.arange(40000) / FS
    x = np.sin(2 * np.pi * 1000.0 * t)
    y = _path_output(SensorPath(bearing_noise_dB=-10.0), x, 0)
    noise = y - x
    assert np.sqrt(np.mean(noise**2)) == pytest.approx(10 ** (-10 / 20) / math.sqrt(2), rel=0.02)
    f, psd = scipy.signal.welch(noise, fs=FS, nperseg=1024)
    assert psd[1:].std() / psd[1:].mean() < 0.2  # flat: white
    shaped = _path_output(SensorPath(bearing_noise_dB=-10.0, resonances=(Resonance(3000.0, 0.03, 4.0),)), x, 0)
    f, psd = scipy.signal.welch(shaped - _path_output(SensorPath(resonances=(Resonance(3000.0, 0.03, 4.0),)), x, 0),
                                fs=FS, nperseg=1024)
    assert psd[np.argmin(np.abs(f - 3000.0))] > 10 * np.median(psd)  # the housing's mode shapes it


def test_gain_and_pink_noise_levels():
    t = np.arange(40000) / FS
    x = np.sin(2 * np.pi * 1000.0 * t)
    y = _path_output(SensorPath(gain=1.2, pink_snr_dB=10.0), x, 0)
    noise = y - 1.2 * x
    rms = 1.2 / math.sqrt(2)
    assert np.sqrt(np.mean(noise**2)) == pytest.approx(rms * 10 ** (-10 / 20), rel=1e-9)
    f, psd = scipy.signal.welch(noise, fs=FS, nperseg=4096)
    band = (f > 20) & (f < 5000)
    slope = np.polyfit(np.log(f[band]), np.log(psd[band]), 1)[0]
    assert slope == pytest.approx(-1.0, abs=0.1)


def test_mains_lines_at_their_levels():
    t = np.arange(20000) / FS
    x = np.sin(2 * np.pi * 1013.0 * t)
    y = _path_output(SensorPath(mains_Hz=60.0, mains_lines=((1, -20.0), (3, -30.0))), x, 0)
    rms = 1 / math.sqrt(2)
    for k, level in ((1, -20.0), (3, -30.0)):
        line_rms = abs(_amplitude(y, 60.0 * k)) / math.sqrt(2)
        assert line_rms == pytest.approx(rms * 10 ** (level / 20), rel=1e-6)


def test_spikes_are_rare_impulses_drawn_from_the_stream():
    x = np.zeros(200000)
    x[::2] = 1.0  # RMS 1/sqrt(2)
    path = SensorPath(spike_rate_Hz=20.0, spike_dB=20.0)
    y = _path_output(path, x, 0, seed=1) - x
    peaks = scipy.signal.find_peaks(np.abs(y), height=0.5 * 10 / math.sqrt(2), distance=20)[0]
    assert 150 <= peaks.size <= 250  # Poisson: 200 expected in 10 s
    assert np.abs(y).max() <= 10 / math.sqrt(2) * 2 + 1e-9  # two at most overlap
    np.testing.assert_array_equal(y, _path_output(path, x, 0, seed=1) - x)


def test_sensor_path_round_trips_and_is_deterministic():
    path = SensorPath(orientation_deg=-8.0, resonances=(Resonance(2500.0, 0.05, 1.5), Resonance(5200.0, 0.08, 0.7)),
                      gain=0.9, pink_snr_dB=25.0, mains_Hz=50.0, mains_lines=((1, -30.0),), spike_rate_Hz=3.0,
                      spike_dB=10.0)
    s = Scenario(duration_s=0.05, sensor=Sensor(channels=("y1",), snr_dB=30.0, path=path),
                 solver=SolverSettings(method="exact", warmup_s=0.02))
    assert Scenario.from_json(s.to_json()) == s
    np.testing.assert_array_equal(simulate(s).acceleration, simulate(Scenario.from_json(s.to_json())).acceleration)


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: SensorPath(mains_Hz=55.0), r"mains_Hz = 55.0 must be 50 or 60 .* set allow_any_mains"),
        (lambda: SensorPath(mains_lines=((1, -20.0),)), r"mains_lines is set but mains_Hz is None"),
        (lambda: SensorPath(mains_Hz=60.0, mains_lines=((0, -20.0),)), r"mains_lines\[0\] = \(0, -20.0\) must be"),
        (lambda: SensorPath(gain=0.0), r"SensorPath.gain = 0.0 is outside the allowed range \[0.1, 10\]"),
        (lambda: SensorPath(pink_snr_dB=float("nan")), r"pink_snr_dB = nan must be finite"),
        (lambda: SensorPath(resonances=(3000.0,)), r"resonances = \(3000.0,\) must be a tuple of Resonance"),
        (lambda: Resonance(damping_ratio=0.0), r"Resonance.damping_ratio = 0.0 is outside"),
        (lambda: Sensor(sample_rate_Hz=5000.0, path=SensorPath(resonances=(Resonance(3000.0),))),
         r"resonances\[0\].frequency_Hz = 3000.0 must lie below half the sensor rate, 2500 Hz"),
        (lambda: Sensor(sample_rate_Hz=2000.0, path=SensorPath(mains_Hz=60.0, mains_lines=((17, -40.0),))),
         r"harmonic 17 of 60 Hz lies above half the sensor rate"),
    ],
)
def test_invalid_paths_name_the_field(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def test_the_warm_up_must_hold_the_paths_lead():
    path = SensorPath(resonances=(Resonance(1000.0, 0.02, 1.0),))  # 9 decays: 72 ms
    with pytest.raises(ValueError, match=r"warmup_s = 0.05 is shorter than the sensor path needs, 0.07\d+ s: "
                                         r"9 decay times of its slowest resonance \(1000 Hz, damping 0.02\)"):
        Scenario(sensor=Sensor(path=path), solver=SolverSettings(warmup_s=0.05))
    Scenario(sensor=Sensor(path=path), solver=SolverSettings(warmup_s=0.08))


def test_any_mains_frequency_when_forced():
    assert SensorPath(mains_Hz=400.0, allow_any_mains=True).mains_Hz == 400.0
