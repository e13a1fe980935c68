"""The detectability label: a fault's trace against the same scenario without it."""

import dataclasses
import math

import numpy as np
import pytest

from gear_env import ConstantLoad, Scenario, Sensor, ToothBreakage, ToothCrack, Wear, simulate, simulate_batch
from gear_env.detectability import SAMPLES_PER_TOOTH, detectability_dB
from gear_env.features import SynchronousAverage

BASE = Scenario(load=ConstantLoad(20.0), duration_s=0.3, sensor=Sensor(channels=("y1",), snr_dB=30.0), seed=5)


def _residual(response, teeth):
    """The residual TSA over the gear of ``teeth`` teeth, its pulses from the mesh phase (independent route)."""
    phase, t = response.mesh_phase, response.time_s
    k = np.arange(math.ceil(phase[0] / teeth), math.floor(phase[-1] / teeth) + 1)
    pulses = np.interp(k * teeth, phase, t)
    tsa = SynchronousAverage(samples_per_rev=SAMPLES_PER_TOOTH * teeth, residual=True, mesh_order=teeth)
    return tsa(response.acceleration[0], response.scenario.sensor.sample_rate_Hz, pulses).values.astype(float)


def test_it_is_the_residual_energy_of_the_paired_difference():
    faulty = dataclasses.replace(BASE, fault=ToothBreakage("wheel", 7, 0.6))
    healthy = dataclasses.replace(BASE, fault=None)
    rf, rh = simulate(faulty), simulate(healthy)
    a, b = _residual(rf, 40), _residual(rh, 40)  # a wheel fault: the wheel's 40 teeth, its own shaft
    expected = 10 * np.log10(np.sum((a - b) ** 2) / np.sum(b**2))
    assert detectability_dB([faulty], [rf])[0] == pytest.approx(expected, abs=1e-9)
    assert math.isnan(detectability_dB([healthy], [rh])[0])  # a healthy window has none


def test_it_grows_with_the_fault_and_orders_the_kinds():
    faults = [ToothCrack("pinion", 2, 0.1), ToothBreakage("pinion", 2, 0.3), ToothBreakage("pinion", 2, 1.0),
              Wear(0.1)]
    scenarios = [dataclasses.replace(BASE, fault=f) for f in faults]
    d = detectability_dB(scenarios, simulate_batch(scenarios))
    crack, partial, broken, wear = d
    assert crack < partial < broken and broken > 10.0  # a missing tooth is far above the healthy residual
    assert wear < partial  # wear is the same on every tooth: little residual change
    assert np.all(np.isfinite(d))


@pytest.mark.parametrize("duration_s", [0.08, 0.15])
def test_a_window_shorter_than_two_revolutions_has_none(duration_s):
    """Under one revolution of the wheel (0.08 s at about 11 rev/s) and between one and two (0.15 s: two
    pulses, which a synchronous average refused with a ValueError that stopped a dataset build)."""
    short = dataclasses.replace(BASE, fault=ToothBreakage("wheel", 0, 1.0), duration_s=duration_s)
    assert np.isnan(detectability_dB([short], [simulate(short)])[0])
    with pytest.raises(ValueError, match="detectability_dB: 1 scenarios for 0 responses"):
        detectability_dB([short], [])
