"""Angle-domain features: order tracking, order spectrum, time-synchronous average."""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq
from scipy.signal import find_peaks

from gear_env import ConstantLoad, Scenario, Sensor, ToothBreakage, simulate
from gear_env.features.order import OrderSpectrum, SynchronousAverage, _shaft_angle, order_track

FS = 20000.0


def fluctuating_angle(t):
    """Shaft angle [rev] for the speed 20 + 5 sin(2 pi 2 t) rev/s, theta(0) = 0."""
    return 20.0 * t + 5.0 / (4.0 * np.pi) * (1.0 - np.cos(4.0 * np.pi * t))


def ramp_angle(t):
    """Shaft angle [rev] for the speed 15 + 5 t rev/s: quadratic in t."""
    return 15.0 * t + 2.5 * t**2


def run(angle, duration_s):
    """Sample times and the exact pulse times (angle crossing each integer, to 1e-13 s)."""
    t = np.arange(round(duration_s * FS)) / FS
    revs = range(int(np.floor(angle(t[-1]))) + 1)
    pulses = np.array([brentq(lambda s, k=k: angle(s) - k, 0.0, t[-1], xtol=1e-13) for k in revs])
    return t, pulses


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.fixture(scope="module")
def fluctuating():
    return run(fluctuating_angle, 2.0)


def test_order_spectrum_resolves_orders_under_varying_speed(fluctuating):
    t, pulses = fluctuating
    theta = fluctuating_angle(t)
    x = np.sin(2 * np.pi * 20 * theta) + 0.5 * np.sin(2 * np.pi * 37 * theta)
    spec = OrderSpectrum()(x, FS, pulses)
    orders, amp = spec.axes["order"], spec.values
    peaks, _ = find_peaks(amp)
    top = peaks[np.argsort(amp[peaks])[::-1][:2]]
    assert orders[top] == pytest.approx([20.0, 37.0], abs=1e-9)
    # Measured 0.99988 and 0.49978: 39 whole revolutions put both orders on
    # bins; the small loss is the angle interpolation's phase error
    # (J0 of it), 2 % leaves room for other speed profiles' errors.
    assert amp[top] == pytest.approx([1.0, 0.5], rel=0.02)
    # The same Hann amplitude spectrum in time smears the orders over
    # 300-500 Hz and 555-925 Hz: measured peak 0.18.
    w = np.hanning(x.size)
    assert np.max(2 * np.abs(np.fft.rfft(x * w)) / w.sum()) < 0.5


def test_order_track_follows_shaft_angle(fluctuating):
    t, pulses = fluctuating
    track = order_track(np.sin(2 * np.pi * 20 * fluctuating_angle(t)), FS, pulses)
    angle = track.axes["angle_rev"]
    assert track.values.shape == ((pulses.size - 1) * 256,)
    assert angle[0] == 0.0 and angle[1] == 1 / 256 and angle[-1] == pulses.size - 1 - 1 / 256
    inner = (angle >= 1) & (angle < angle[-1] - 1)
    # Measured 0.0107 RMS: the limit of interpolating the angle through one
    # pulse per revolution, 10 per cycle of this fast (2 Hz, +-25 %) speed
    # fluctuation: the spline's ~5e-4 rev angle error is 0.06 rad at order 20.
    # (PCHIP through the same pulses measures 0.135.)
    assert rms(track.values[inner] - np.sin(2 * np.pi * 20 * angle[inner])) < 0.02


def test_order_track_is_exact_for_a_speed_ramp():
    # Under a linear speed ramp theta(t) is quadratic, which the not-a-knot
    # spline through the pulses reproduces exactly: what is left is the
    # resampling (cubic spline of a 300-500 Hz sine at 20 kHz, ~1e-5) and
    # the filter. Measured 3.9e-7 RMS inside, 1e-5 with the ends.
    t, pulses = run(ramp_angle, 2.0)
    track = order_track(np.sin(2 * np.pi * 20 * ramp_angle(t)), FS, pulses)
    angle = track.axes["angle_rev"]
    error = track.values - np.sin(2 * np.pi * 20 * angle)
    inner = (angle >= 1) & (angle < angle[-1] - 1)
    assert rms(error[inner]) < 1e-5
    assert rms(error) < 1e-4


def test_shaft_angle_stays_monotone_under_abrupt_speed_changes():
    # Revolutions of 50 ms and 5 ms alternating: the plain spline through the
    # pulses overshoots (runs backwards), the limited slopes keep theta(t)
    # non-decreasing and still interpolate the pulses.
    pulses = np.cumsum([0.0, 0.05, 0.05, 0.005, 0.005, 0.05, 0.05, 0.005, 0.05])
    dense = np.linspace(pulses[0], pulses[-1], 20001)
    assert np.min(CubicSpline(pulses, np.arange(pulses.size))(dense, 1)) < 0
    theta = _shaft_angle(pulses)
    assert np.all(np.diff(theta(dense)) >= 0)
    assert theta(pulses) == pytest.approx(np.arange(pulses.size), abs=1e-12)


def test_order_spectrum_scaling_and_crop():
    f = 25.0
    t = np.arange(8000) / FS
    pulses = np.arange(10) / f
    x = 2.0 + np.sin(2 * np.pi * 5 * f * t) + 0.1 * np.sin(2 * np.pi * 64 * f * t)
    lin = OrderSpectrum(max_order=10.0)(x, FS, pulses)
    orders = lin.axes["order"]
    assert orders[-1] == pytest.approx(10.0) and np.diff(orders) == pytest.approx(1 / 9)
    # Constant speed (exact angle): DC reads the offset (not doubled), an
    # on-bin order its amplitude; 1e-4 covers the spline resampling.
    assert lin.values[0] == pytest.approx(2.0, rel=1e-4)
    assert lin.values[np.argmin(np.abs(orders - 5))] == pytest.approx(1.0, rel=1e-4)
    db = OrderSpectrum(max_order=10.0, scale="dB")(x, FS, pulses)
    assert db.values.dtype == np.float32
    assert db.values == pytest.approx(20 * np.log10(np.maximum(lin.values, 1e-15)), abs=1e-3)
    # Order 64 (1600 Hz) lies below the anti-alias cutoff 0.8 * 128 * 25 =
    # 2560 Hz: kept, less the filter's 1 - 1/(1 + 0.625^16) = 5e-4.
    full = OrderSpectrum()(x, FS, pulses)
    assert full.axes["order"][-1] == 128.0
    assert full.values[np.argmin(np.abs(full.axes["order"] - 64))] == pytest.approx(0.1, rel=1e-3)


def test_anti_alias_filter_removes_orders_above_the_angular_nyquist():
    # Order 100 at 25 rev/s (2500 Hz) folds to order 28 with 128 samples per
    # revolution; the filter (cutoff 0.8 * 64 * 25 = 1280 Hz, 8th order
    # Butterworth applied twice) attenuates it by 1/(1 + (2500/1280)^16),
    # 2e-5: what is left at order 28 must be far below the 1.0 it would read.
    f = 25.0
    t = np.arange(8000) / FS
    pulses = np.arange(10) / f
    spec = OrderSpectrum(samples_per_rev=128)(np.sin(2 * np.pi * 100 * f * t), FS, pulses)
    assert spec.values[np.argmin(np.abs(spec.axes["order"] - 28))] < 1e-3


@pytest.fixture(scope="module")
def synchronous_run():
    t, pulses = run(fluctuating_angle, 5.0)
    theta = fluctuating_angle(t)
    synchronous = np.sin(2 * np.pi * 20 * theta) + 0.3 * np.sin(2 * np.pi * 3 * theta)
    asynchronous = np.sin(2 * np.pi * 137.3 * t)
    noise = 0.5 * np.random.default_rng(0).standard_normal(t.size)
    return pulses, synchronous, asynchronous, noise


def synchronous_waveform(angle):
    return np.sin(2 * np.pi * 20 * angle) + 0.3 * np.sin(2 * np.pi * 3 * angle)


def test_synchronous_average_keeps_what_is_synchronous(synchronous_run):
    pulses, synchronous, asynchronous, noise = synchronous_run
    assert pulses.size - 1 >= 80
    tsa = SynchronousAverage()
    average = tsa(synchronous + asynchronous + noise, FS, pulses)
    angle = average.axes["angle_rev"]
    assert average.values.shape == (256,) and angle == pytest.approx(np.arange(256) / 256)
    # Without interference the average matches to 1e-3 (measured 9.6e-4): the
    # angle interpolation's error follows the speed fluctuation, not the
    # revolution, and averages out.
    assert rms(tsa(synchronous, FS, pulses).values - synchronous_waveform(angle)) < 2e-3
    # With the 137.3 Hz line and the noise: measured 0.035 (the line's
    # remainder 0.029 and the noise's 0.019, 0.5 low-passed to 1.5 kHz then
    # averaged over 99 revolutions).
    assert rms(average.values - synchronous_waveform(angle)) < 0.05
    # The asynchronous line (RMS 0.71) is suppressed by more than 20 dB
    # (measured 0.029, 28 dB).
    assert rms(tsa(asynchronous, FS, pulses).values) < 0.1 * rms(asynchronous)


def test_residual_removes_the_mesh_harmonics(synchronous_run):
    pulses, synchronous, asynchronous, noise = synchronous_run
    residual = SynchronousAverage(residual=True, mesh_order=20)
    angle = np.arange(256) / 256
    kept = 0.3 * np.sin(2 * np.pi * 3 * angle)
    # Order 20 (amplitude 1) goes, order 3 stays: measured 5.5e-4 clean and
    # 0.034 with the line and the noise (their remainder, as in the TSA).
    assert rms(residual(synchronous, FS, pulses).values - kept) < 2e-3
    noisy = residual(synchronous + asynchronous + noise + 3.0, FS, pulses).values
    assert rms(noisy - kept) < 0.05
    lines = np.abs(np.fft.rfft(noisy))
    assert lines[0] == pytest.approx(0.0, abs=1e-3) and lines[20] == pytest.approx(0.0, abs=1e-3)


@pytest.fixture(scope="module")
def gearbox_runs():
    # Broken pinion tooth 4 against a healthy gearbox at constant load.
    runs = {}
    for name, fault in (("healthy", None), ("faulty", ToothBreakage("pinion", 4, 1.0))):
        scenario = Scenario(load=ConstantLoad(20.5), fault=fault, duration_s=0.5, sensor=Sensor(channels=("y1",)))
        runs[name] = simulate(scenario)
    return runs


def test_residual_finds_a_broken_tooth(gearbox_runs):
    z1 = gearbox_runs["faulty"].scenario.transmission.gearbox.pinion_teeth
    residual = SynchronousAverage(residual=True, mesh_order=z1)
    values = {}
    for name, r in gearbox_runs.items():
        assert r.tacho_times_s.size >= 11
        values[name] = residual(r.channel("y1"), r.scenario.sensor.sample_rate_Hz, r.tacho_times_s).values
    # Measured RMS 0.95 (healthy: synchronous up to numerical detail) and
    # 1.5e4 m/s^2 (faulty).
    assert rms(values["faulty"]) > 10 * rms(values["healthy"])
    # The pulse is tooth 0 engaging, so tooth k engages k / Z1 rev later.
    # Without tooth 4 the gears lose contact until tooth 5 engages; the impact
    # rings over the next teeth: measured strongest tooth window 5 (RMS 3.3e4
    # against a median of 7.4e3), the peak itself at 6.1 teeth.
    edges = np.round(np.arange(z1 + 1) * 256 / z1).astype(int)
    per_tooth = np.array([rms(values["faulty"][a:b]) for a, b in zip(edges[:-1], edges[1:], strict=True)])
    strongest = int(np.argmax(per_tooth))
    assert abs(strongest - 4) <= 2
    assert per_tooth[strongest] > 3 * np.median(per_tooth)


def test_batched_input_equals_a_loop(fluctuating):
    t, pulses = fluctuating
    rng = np.random.default_rng(1)
    theta = fluctuating_angle(t)
    x = (rng.uniform(0.5, 1.5, (2, 3, 1)) * np.sin(2 * np.pi * 20 * theta + rng.uniform(0, 6, (2, 3, 1)))
         + 0.1 * rng.standard_normal((2, 3, t.size)))
    extractors = {
        "track": lambda s: order_track(s, FS, pulses, samples_per_rev=64),
        "spectrum": lambda s: OrderSpectrum(samples_per_rev=64, max_order=30.0)(s, FS, pulses),
        "tsa": lambda s: SynchronousAverage(samples_per_rev=64)(s, FS, pulses),
        "residual": lambda s: SynchronousAverage(samples_per_rev=64, residual=True, mesh_order=20)(s, FS, pulses),
    }
    for name, extract in extractors.items():
        batched = extract(x)
        assert batched.values.dtype == np.float32, name
        assert batched.values.shape == (2, 3, *batched.shape), name
        for i in np.ndindex(2, 3):
            single = extract(x[i])
            # One spline / filter call over the batch against one per row:
            # equal up to float32 rounding.
            np.testing.assert_allclose(batched.values[i], single.values, rtol=1e-5, atol=1e-5, err_msg=name)


def test_revolutions_fix_the_shape(fluctuating):
    t, pulses = fluctuating
    x = np.sin(2 * np.pi * 20 * fluctuating_angle(t))
    spectrum = OrderSpectrum(revolutions=30, max_order=50.0)
    tsa = SynchronousAverage(revolutions=30)
    shapes = set()
    for last in (31, 35, pulses.size):
        spec = spectrum(x, FS, pulses[:last])
        assert spec.values.shape == (50 * 30 + 1,) and np.diff(spec.axes["order"]) == pytest.approx(1 / 30)
        shapes.add(tsa(x, FS, pulses[:last]).values.shape)
    assert shapes == {(256,)}
    with pytest.raises(ValueError, match=r"OrderSpectrum\.revolutions = 30 exceeds the 29 whole revolutions"):
        spectrum(x, FS, pulses[:30])
    with pytest.raises(ValueError, match=r"SynchronousAverage\.revolutions"):
        tsa(x, FS, pulses[:30])


@pytest.mark.parametrize(
    ("make", "name"),
    [
        (lambda: OrderSpectrum(samples_per_rev=0), r"OrderSpectrum\.samples_per_rev = 0"),
        (lambda: OrderSpectrum(samples_per_rev=6), r"OrderSpectrum\.samples_per_rev = 6"),
        (lambda: OrderSpectrum(samples_per_rev=65), r"OrderSpectrum\.samples_per_rev = 65"),
        (lambda: OrderSpectrum(samples_per_rev=64.0), r"OrderSpectrum\.samples_per_rev = 64\.0"),
        (lambda: OrderSpectrum(samples_per_rev=True), r"OrderSpectrum\.samples_per_rev = True"),
        (lambda: OrderSpectrum(max_order=0.0), r"OrderSpectrum\.max_order = 0\.0"),
        (lambda: OrderSpectrum(max_order=-5.0), r"OrderSpectrum\.max_order = -5\.0"),
        (lambda: OrderSpectrum(max_order=129.0), r"OrderSpectrum\.max_order = 129\.0 .*\(0, 128\]"),
        (lambda: OrderSpectrum(max_order=float("nan")), r"OrderSpectrum\.max_order = nan"),
        (lambda: OrderSpectrum(max_order="20"), r"OrderSpectrum\.max_order = '20'"),
        (lambda: OrderSpectrum(revolutions=0), r"OrderSpectrum\.revolutions = 0"),
        (lambda: OrderSpectrum(revolutions=2.5), r"OrderSpectrum\.revolutions = 2\.5"),
        (lambda: OrderSpectrum(scale="log"), r"OrderSpectrum\.scale = 'log'"),
        (lambda: SynchronousAverage(samples_per_rev=4), r"SynchronousAverage\.samples_per_rev = 4"),
        (lambda: SynchronousAverage(residual=True), r"SynchronousAverage\.mesh_order is required"),
        (lambda: SynchronousAverage(residual=1, mesh_order=20), r"SynchronousAverage\.residual = 1"),
        (lambda: SynchronousAverage(residual=True, mesh_order=0), r"SynchronousAverage\.mesh_order = 0"),
        (lambda: SynchronousAverage(residual=True, mesh_order=20.0), r"SynchronousAverage\.mesh_order = 20\.0"),
        (lambda: SynchronousAverage(residual=True, mesh_order=128), r"SynchronousAverage\.mesh_order = 128"),
        (lambda: SynchronousAverage(residual=True, mesh_order=4, samples_per_rev=8),
         r"SynchronousAverage\.mesh_order = 4 .*samples_per_rev / 2 = 4"),
        (lambda: SynchronousAverage(mesh_order=20), r"SynchronousAverage\.mesh_order = 20 is only used"),
        (lambda: SynchronousAverage(revolutions=-1), r"SynchronousAverage\.revolutions = -1"),
    ],
)
def test_invalid_parameters_name_the_field(make, name):
    with pytest.raises(ValueError, match=name):
        make()


T_OK = np.arange(200) / FS
PULSES_OK = np.array([0.0, 0.004, 0.008])
X_OK = np.sin(2 * np.pi * 1000 * T_OK)


@pytest.mark.parametrize(
    ("args", "name"),
    [
        ((X_OK, FS, PULSES_OK[:2]), r"tacho_times_s has 2 pulses"),
        ((X_OK, FS, PULSES_OK[None, :]), r"tacho_times_s must be a 1-D"),
        ((X_OK, FS, PULSES_OK.astype(str)), r"tacho_times_s must be a 1-D real array"),
        ((X_OK, FS, np.array([0.0, np.nan, 0.008])), r"tacho_times_s contains NaN"),
        ((X_OK, FS, np.array([0.0, 0.008, 0.004])), r"tacho_times_s must be strictly increasing"),
        ((X_OK, FS, np.array([0.0, 0.004, 0.004])), r"tacho_times_s must be strictly increasing"),
        ((X_OK, FS, PULSES_OK - 0.001), r"tacho_times_s spans .* outside"),
        ((X_OK, FS, PULSES_OK + 0.002), r"tacho_times_s spans .* outside"),
        ((X_OK, 0.0, PULSES_OK), r"fs_Hz = 0\.0"),
        ((X_OK, -FS, PULSES_OK), r"fs_Hz = -20000\.0"),
        ((X_OK, float("nan"), PULSES_OK), r"fs_Hz = nan"),
        ((X_OK.astype(str), FS, PULSES_OK), r"x must be a real array"),
        ((np.float64(1.0), FS, PULSES_OK), r"x must be a real array"),
        ((np.where(T_OK > 0.001, np.nan, X_OK), FS, PULSES_OK), r"x contains NaN"),
    ],
)
@pytest.mark.parametrize(
    "extract",
    [
        lambda *a: order_track(*a, samples_per_rev=8),
        lambda *a: OrderSpectrum(samples_per_rev=8)(*a),
        lambda *a: SynchronousAverage(samples_per_rev=8)(*a),
    ],
    ids=["order_track", "OrderSpectrum", "SynchronousAverage"],
)
def test_invalid_inputs_name_the_argument(extract, args, name):
    extract(X_OK, FS, PULSES_OK)
    with pytest.raises(ValueError, match=name):
        extract(*args)


@pytest.mark.parametrize("bad", [0, 7, 10.0, None])
def test_order_track_checks_samples_per_rev(bad):
    with pytest.raises(ValueError, match=r"order_track\.samples_per_rev"):
        order_track(X_OK, FS, PULSES_OK, samples_per_rev=bad)
