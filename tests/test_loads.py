import json
import math
import re

import numpy as np
import pytest

from gear_env.physics.loads import (
    LOAD_KINDS,
    ConstantLoad,
    DiggingLoad,
    HarmonicLoad,
    LoadProfile,
    RampLoad,
    RandomLoad,
    SawtoothLoad,
    SineLoad,
    SquareLoad,
)

DETERMINISTIC = [
    ConstantLoad(12.0),
    SawtoothLoad(low_Nm=5.0, high_Nm=25.0, frequency_Hz=7.0, rise_fraction=0.7),
    SawtoothLoad(),
    SineLoad(mean_Nm=15.0, amplitude_Nm=4.0, frequency_Hz=6.0, phase_rad=0.3),
    SquareLoad(low_Nm=8.0, high_Nm=18.0, frequency_Hz=4.0, duty=0.3),
    HarmonicLoad.with_random_phases(np.random.default_rng(7), mean_Nm=12.0, fundamental_Hz=3.0,
                                    amplitudes_Nm=(3.0, 1.5, 1.0, 0.5)),
    DiggingLoad(low_Nm=6.0, high_Nm=20.0, frequency_Hz=2.5, rise_fraction=0.75, variation=0.0),
    RampLoad(start_Nm=20.0, end_Nm=8.0, start_time_s=-0.2, ramp_duration_s=0.5),
    RampLoad(start_Nm=5.0, end_Nm=9.0, start_time_s=0.3, ramp_duration_s=0.0),
]
RANDOM = [
    RandomLoad(mean_Nm=15.0, deviation_Nm=5.0, bandwidth_Hz=8.0),
    DiggingLoad(low_Nm=6.0, high_Nm=20.0, frequency_Hz=2.5, rise_fraction=0.9, variation=0.4),
]
ALL = DETERMINISTIC + RANDOM
START, END = -0.5, 1.5
T = np.linspace(START, END, 2_000_001)  # 1 us spacing: at least 2e4 points per period


def ids(p):
    return type(p).__name__


def realizations(profile, count=3):
    return [profile.realize(np.random.default_rng(seed), START, END) for seed in range(count)]


def test_kinds_and_union():
    assert list(LOAD_KINDS) == ["constant", "sawtooth", "sine", "square", "harmonics", "random", "digging", "ramp"]
    assert all(LOAD_KINDS[cls.kind] is cls for cls in LOAD_KINDS.values())
    assert all(isinstance(cls(), LoadProfile) for cls in LOAD_KINDS.values())


@pytest.mark.parametrize("profile", ALL, ids=ids)
def test_vectorized_evaluation_keeps_shape(profile):
    t = np.linspace(0.0, 1.0, 12).reshape(3, 4)
    out = profile.realize(np.random.default_rng(0), START, END)(t)
    assert out.shape == (3, 4) and out.dtype == np.float64
    np.testing.assert_array_equal(out.ravel(), profile.realize(np.random.default_rng(0), START, END)(t.ravel()))


@pytest.mark.parametrize("profile", ALL, ids=ids)
def test_bounds_hold(profile):
    assert 0.0 <= profile.minimum_Nm <= profile.peak_Nm
    for signal in realizations(profile):
        values = signal(T)
        assert values.max() <= profile.peak_Nm + 1e-12
        assert values.min() >= profile.minimum_Nm - 1e-12


@pytest.mark.parametrize("profile", DETERMINISTIC, ids=ids)
def test_bounds_are_tight_for_deterministic_profiles(profile):
    values = profile(T)
    assert values.max() == pytest.approx(profile.peak_Nm, abs=1e-3)
    assert values.min() == pytest.approx(profile.minimum_Nm, abs=1e-3)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_harmonic_extrema_match_brute_force(seed):
    load = HarmonicLoad.with_random_phases(np.random.default_rng(seed), mean_Nm=10.0, fundamental_Hz=4.0,
                                           amplitudes_Nm=(2.0, 1.8, 1.2, 0.7, 0.3))
    values = load(np.arange(1_000_000) / 1e6 / load.fundamental_Hz)
    assert load.peak_Nm == pytest.approx(values.max(), abs=1e-7)
    assert load.minimum_Nm == pytest.approx(values.min(), abs=1e-7)
    assert load.peak_Nm >= values.max() - 1e-12 and load.minimum_Nm <= values.min() + 1e-12
    # The harmonics do not peak together: the bound is well below mean + sum(A).
    assert load.peak_Nm < 10.0 + sum(load.amplitudes_Nm) - 0.1


def test_harmonic_random_phases_come_from_rng():
    kwargs = {"mean_Nm": 10.0, "fundamental_Hz": 2.0, "amplitudes_Nm": (1.0, 1.0, 1.0)}
    a = HarmonicLoad.with_random_phases(np.random.default_rng(5), **kwargs)
    assert a == HarmonicLoad.with_random_phases(np.random.default_rng(5), **kwargs)
    assert a != HarmonicLoad.with_random_phases(np.random.default_rng(6), **kwargs)
    assert all(0.0 <= p < 2 * math.pi for p in a.phases_rad) and len(set(a.phases_rad)) == 3


def test_harmonic_values():
    load = HarmonicLoad(mean_Nm=20.0, fundamental_Hz=5.0, amplitudes_Nm=(4.0, 2.0), phases_rad=(0.0, math.pi / 2))
    t = np.array([0.0, 0.05, 0.1])
    np.testing.assert_allclose(load(t), 20.0 + 4.0 * np.cos(2 * np.pi * 5 * t) - 2.0 * np.sin(2 * np.pi * 10 * t))
    assert HarmonicLoad().peak_Nm == pytest.approx(27.0, abs=1e-9)
    assert HarmonicLoad(amplitudes_Nm=[4.0, 2.0, 1.0], phases_rad=[0, 0, 0]) == HarmonicLoad()  # stored as tuples


@pytest.mark.parametrize("profile", [cls() for cls in LOAD_KINDS.values()] + ALL, ids=ids)
def test_json_round_trip(profile):
    data = json.loads(json.dumps(profile.to_dict()))
    assert data["kind"] == profile.kind
    back = LOAD_KINDS[data["kind"]].from_dict(data)
    assert back == profile and type(back) is type(profile)


@pytest.mark.parametrize("cls", LOAD_KINDS.values(), ids=lambda c: c.__name__)
def test_unknown_key_is_rejected(cls):
    with pytest.raises(ValueError, match="unknown key 'torque_kNm'"):
        cls.from_dict({**cls().to_dict(), "torque_kNm": 1.0})


def test_characteristic_frequency():
    assert ConstantLoad().characteristic_frequency_Hz is None
    assert RampLoad().characteristic_frequency_Hz is None
    assert SawtoothLoad(frequency_Hz=7.0).characteristic_frequency_Hz == 7.0
    assert SineLoad(frequency_Hz=6.0).characteristic_frequency_Hz == 6.0
    assert SquareLoad(frequency_Hz=4.0).characteristic_frequency_Hz == 4.0
    assert HarmonicLoad(fundamental_Hz=3.0).characteristic_frequency_Hz == 3.0
    assert RandomLoad(bandwidth_Hz=8.0).characteristic_frequency_Hz == 8.0
    assert DiggingLoad(frequency_Hz=2.5).characteristic_frequency_Hz == 2.5


@pytest.mark.parametrize(
    ("cls", "kwargs", "field"),
    [
        (ConstantLoad, {"torque_Nm": -1.0}, "ConstantLoad.torque_Nm"),
        (ConstantLoad, {"torque_Nm": math.nan}, "ConstantLoad.torque_Nm"),
        (SawtoothLoad, {"low_Nm": -1.0}, "SawtoothLoad.low_Nm"),
        (SawtoothLoad, {"high_Nm": 5.0}, "SawtoothLoad.high_Nm"),
        (SawtoothLoad, {"frequency_Hz": 0.0}, "SawtoothLoad.frequency_Hz"),
        (SawtoothLoad, {"rise_fraction": 1.5}, "SawtoothLoad.rise_fraction"),
        (SineLoad, {"amplitude_Nm": -1.0}, "SineLoad.amplitude_Nm"),
        (SineLoad, {"amplitude_Nm": 25.0}, "SineLoad.mean_Nm"),
        (SineLoad, {"mean_Nm": math.inf}, "SineLoad.mean_Nm"),
        (SineLoad, {"frequency_Hz": -2.0}, "SineLoad.frequency_Hz"),
        (SineLoad, {"phase_rad": math.nan}, "SineLoad.phase_rad"),
        (SquareLoad, {"low_Nm": -0.5}, "SquareLoad.low_Nm"),
        (SquareLoad, {"high_Nm": 10.0}, "SquareLoad.high_Nm"),
        (SquareLoad, {"frequency_Hz": 0.0}, "SquareLoad.frequency_Hz"),
        (SquareLoad, {"duty": 0.0}, "SquareLoad.duty"),
        (SquareLoad, {"duty": 1.0}, "SquareLoad.duty"),
        (HarmonicLoad, {"amplitudes_Nm": (4.0, -2.0, 1.0)}, "HarmonicLoad.amplitudes_Nm[1]"),
        (HarmonicLoad, {"phases_rad": (0.0, 0.0)}, "HarmonicLoad.phases_rad"),
        (HarmonicLoad, {"amplitudes_Nm": (), "phases_rad": ()}, "HarmonicLoad.amplitudes_Nm"),
        (HarmonicLoad, {"phases_rad": (0.0, math.nan, 0.0)}, "HarmonicLoad.phases_rad[1]"),
        (HarmonicLoad, {"amplitudes_Nm": 4.0, "phases_rad": 0.0}, "HarmonicLoad.amplitudes_Nm"),
        (HarmonicLoad, {"fundamental_Hz": 0.0}, "HarmonicLoad.fundamental_Hz"),
        (HarmonicLoad, {"mean_Nm": 2.5}, "HarmonicLoad.mean_Nm"),  # the minimum would be 2.5 - 3 N m
        (RandomLoad, {"deviation_Nm": -1.0}, "RandomLoad.deviation_Nm"),
        (RandomLoad, {"deviation_Nm": 21.0}, "RandomLoad.mean_Nm"),
        (RandomLoad, {"bandwidth_Hz": 0.0}, "RandomLoad.bandwidth_Hz"),
        (DiggingLoad, {"low_Nm": -1.0}, "DiggingLoad.low_Nm"),
        (DiggingLoad, {"high_Nm": 9.0}, "DiggingLoad.high_Nm"),
        (DiggingLoad, {"frequency_Hz": math.nan}, "DiggingLoad.frequency_Hz"),
        (DiggingLoad, {"rise_fraction": 0.4}, "DiggingLoad.rise_fraction"),
        (DiggingLoad, {"rise_fraction": 1.0}, "DiggingLoad.rise_fraction"),
        (DiggingLoad, {"variation": 1.5}, "DiggingLoad.variation"),
        (RampLoad, {"start_Nm": -1.0}, "RampLoad.start_Nm"),
        (RampLoad, {"end_Nm": -1.0}, "RampLoad.end_Nm"),
        (RampLoad, {"start_time_s": math.inf}, "RampLoad.start_time_s"),
        (RampLoad, {"ramp_duration_s": -0.1}, "RampLoad.ramp_duration_s"),
    ],
)
def test_invalid_parameters_name_the_field(cls, kwargs, field):
    with pytest.raises(ValueError, match=re.escape(field)):
        cls(**kwargs)


def test_harmonic_minimum_boundary():
    # cos(x) + cos(2x) dips to -1.125 at cos(x) = -1/4.
    HarmonicLoad(mean_Nm=1.125 + 1e-9, amplitudes_Nm=(1.0, 1.0), phases_rad=(0.0, 0.0))
    with pytest.raises(ValueError, match=r"mean_Nm = 1.12.*allowed range \[1.125, inf\]"):
        HarmonicLoad(mean_Nm=1.125 - 1e-6, amplitudes_Nm=(1.0, 1.0), phases_rad=(0.0, 0.0))


@pytest.mark.parametrize("profile", ALL, ids=ids)
def test_invalid_interval_is_rejected(profile):
    with pytest.raises(ValueError, match=r"realize\.end_s"):
        profile.realize(np.random.default_rng(0), 1.0, 0.5)


@pytest.mark.parametrize("profile", DETERMINISTIC, ids=ids)
def test_deterministic_profiles_realize_to_themselves(profile):
    rng = np.random.default_rng(3)
    before = rng.bit_generator.state
    assert profile.realize(rng, START, END) is profile
    assert rng.bit_generator.state == before


@pytest.mark.parametrize("profile", RANDOM, ids=ids)
def test_random_profiles_depend_on_the_seed_only(profile):
    a, b, c = (profile.realize(np.random.default_rng(s), START, END)(T) for s in (11, 11, 12))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_random_digging_cannot_be_called_directly():
    with pytest.raises(TypeError, match="realize"):
        DiggingLoad(variation=0.1)(T)
    assert not callable(RandomLoad())


@pytest.mark.parametrize("profile", ALL, ids=ids)
def test_block_evaluation_equals_one_shot(profile):
    signal = profile.realize(np.random.default_rng(4), START, END)
    t = T[::7]
    cuts = np.sort(np.random.default_rng(0).integers(0, t.size, 40))
    blocks = np.concatenate([signal(b) for b in np.split(t, cuts)] + [signal(t[i : i + 1]) for i in range(5)])
    np.testing.assert_array_equal(blocks, np.concatenate([signal(t), signal(t[:5])]))


@pytest.mark.parametrize("profile", RANDOM, ids=ids)
def test_random_realization_rejects_times_it_does_not_cover(profile):
    signal = profile.realize(np.random.default_rng(0), 0.0, 1.0)
    signal(np.array([0.0, 0.5, 1.0]))
    with pytest.raises(ValueError, match="outside the realized interval"):
        signal(np.array([0.5, -1.0]))


def test_random_load_statistics():
    load = RandomLoad(mean_Nm=20.0, deviation_Nm=6.0, bandwidth_Hz=5.0)
    path = load.realize(np.random.default_rng(2024), 0.0, 2000.0 / load.bandwidth_Hz)
    h = 1.0 / (16.0 * load.bandwidth_Hz)
    np.testing.assert_allclose(np.diff(path.knots_s), h, rtol=1e-9)
    assert path.knots_s[0] == 0.0 and path.knots_s[-1] >= 2000.0 / load.bandwidth_Hz
    x = np.arctanh((path(path.knots_s) - load.mean_Nm) / load.deviation_Nm)
    assert abs(x.std() - 1.0) < 0.05
    rho = math.exp(-2.0 * math.pi * load.bandwidth_Hz * h)
    xc = x - x.mean()
    assert abs(np.dot(xc[:-1], xc[1:]) / np.dot(xc, xc) - rho) < 0.02
    # Linear between knots.
    mid = 0.5 * (path.knots_s[:-1] + path.knots_s[1:])
    np.testing.assert_allclose(np.arctanh((path(mid) - 20.0) / 6.0), 0.5 * (x[:-1] + x[1:]), atol=1e-9)


def test_sawtooth_values_unchanged():
    np.testing.assert_allclose(SawtoothLoad()(np.array([0.0, 1 / 30, 2 / 15])), [10.0, 20.75, 10.0])
    load = SawtoothLoad(low_Nm=10, high_Nm=30, frequency_Hz=10, rise_fraction=0.75)
    np.testing.assert_allclose(load(np.array([0.0, 0.0375, 0.075, 0.0875, 0.1])), [10, 20, 30, 20, 10], atol=1e-9)
    symmetric = SawtoothLoad(low_Nm=10, high_Nm=30, frequency_Hz=10, rise_fraction=0.5)
    x = np.linspace(0.0, 0.1, 101)
    np.testing.assert_allclose(symmetric(x), symmetric(0.1 - x), atol=1e-9)
    assert symmetric(np.array([0.05]))[0] == pytest.approx(30.0)


def test_square_duty():
    load = SquareLoad(low_Nm=15.0, high_Nm=25.0, frequency_Hz=5.0, duty=0.3)
    np.testing.assert_array_equal(load(np.array([0.0, 0.05, 0.059, 0.061, 0.19, 0.2, -0.05, -0.15])),
                                  [25, 25, 25, 15, 15, 25, 15, 25])
    t = np.linspace(0.0, 1.0, 100_000, endpoint=False)
    assert np.mean(load(t) == 25.0) == pytest.approx(0.3, abs=1e-4)


def test_ramp_values():
    ramp = RampLoad(start_Nm=10.0, end_Nm=25.0, start_time_s=0.1, ramp_duration_s=0.1)
    np.testing.assert_allclose(ramp(np.array([-1.0, 0.1, 0.125, 0.15, 0.2, 5.0])), [10, 10, 13.75, 17.5, 25, 25])
    step = RampLoad(start_Nm=10.0, end_Nm=5.0, start_time_s=-0.2, ramp_duration_s=0.0)
    np.testing.assert_array_equal(step(np.array([-1.0, -0.2000001, -0.2, 0.0])), [10, 10, 5, 5])


def test_digging_rises_then_falls():
    load = DiggingLoad(low_Nm=10.0, high_Nm=28.0, frequency_Hz=2.0, rise_fraction=0.8, variation=0.0)
    x = np.linspace(0.0, 1.0, 10_001)
    values = load((x - 3.0) / load.frequency_Hz)  # cycle k = -3: warm-up times behave the same
    top = np.argmax(values)
    assert x[top] == pytest.approx(0.8)
    assert values[0] == pytest.approx(10.0) and values[top] == pytest.approx(28.0)
    assert np.all(np.diff(values[1:top]) > 0) and np.all(np.diff(values[top + 1 : -1]) < 0)
    # Halfway up (x = r/2) and halfway down (x = r + (1 - r)/2), sin^2 and cos^2 are both 1/2.
    np.testing.assert_allclose(load(np.array([0.4, 0.9]) / load.frequency_Hz), [19.0, 19.0])


def test_digging_heights_vary_per_cycle():
    load = DiggingLoad(low_Nm=10.0, high_Nm=28.0, frequency_Hz=2.0, rise_fraction=0.8, variation=0.5)
    signal = load.realize(np.random.default_rng(9), -1.0, 5.0)
    peaks = signal((np.arange(-2, 10) + 0.8) / load.frequency_Hz)  # each cycle's top, cycles -2..9
    assert np.all(peaks <= 28.0) and np.all(peaks >= 10.0 + 18.0 * 0.5)
    assert np.unique(peaks).size == peaks.size and np.ptp(peaks) > 1.0
    lows = signal(np.arange(-2, 10) / load.frequency_Hz)
    np.testing.assert_allclose(lows, 10.0)
