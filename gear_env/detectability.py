"""How visible a fault is: its physical signature against the same machine without it.

A faulty scenario's label says what is wrong, not whether it shows: a shallow
crack under the sensor path's noise may leave no trace a model could find. The
detectability of a fault measures the trace, from a paired simulation of the
same scenario without the fault (same seed: the same gearbox, manufacturing
errors, sensor path, load and noise):

    detectability_dB = 10 log10( sum (r_f - r_h)^2 / sum r_h^2 )

where r_f and r_h are the residuals of the time-synchronous average of the first
channel over the faulty gear's shaft (``SynchronousAverage(residual=True)``:
the mesh harmonics removed, ``SAMPLES_PER_TOOTH`` angle samples per tooth), with
the fault and without. 0 dB: the fault changes the residual by as much as the
healthy machine's own residual (its manufacturing errors, its noise after
averaging); -20 dB: by a tenth of it in amplitude. It is a property of the
scenario, not of any feature: an upper bound on what a TSA-based indicator can
see in that window. Healthy scenarios carry NaN. Wear has it too (its residual
change is small by construction: wear is the same on every tooth).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from gear_env.features.order import SynchronousAverage
from gear_env.physics.faults import Wear
from gear_env.scenario import Scenario
from gear_env.simulation import Response, simulate_batch

__all__ = ["SAMPLES_PER_TOOTH", "detectability_dB"]

SAMPLES_PER_TOOTH = 16
"""Angle samples per tooth of the faulty gear's synchronous average (the residual keeps sidebands up to
about +-7 orders around each mesh harmonic)."""


def _shaft_pulses(response: Response, teeth: int) -> np.ndarray:
    """Times [s] at which the gear of ``teeth`` teeth completes a revolution (mesh phase a multiple of it)."""
    phase = response.mesh_phase
    first, last = math.ceil(phase[0] / teeth), math.floor(phase[-1] / teeth)
    return np.interp(np.arange(first, last + 1) * teeth, phase, response.time_s)


def _residual(response: Response, teeth: int) -> np.ndarray | None:
    pulses = _shaft_pulses(response, teeth)
    if pulses.size < 3:  # a synchronous average takes two revolutions at least
        return None
    tsa = SynchronousAverage(samples_per_rev=SAMPLES_PER_TOOTH * teeth, residual=True, mesh_order=teeth)
    x = response.acceleration[0]
    return tsa(x, response.scenario.sensor.sample_rate_Hz, pulses).values.astype(np.float64)


def detectability_dB(scenarios: Sequence[Scenario], responses: Sequence[Response]) -> np.ndarray:
    """Each scenario's detectability [dB] (see the module docstring), from its response: NaN where it is
    healthy or the window holds fewer than two revolutions of the faulty gear. The faulty ones' paired
    healthy scenarios are simulated here, as one batch."""
    if len(scenarios) != len(responses):
        raise ValueError(f"detectability_dB: {len(scenarios)} scenarios for {len(responses)} responses")
    out = np.full(len(scenarios), np.nan)
    faulty = [i for i, s in enumerate(scenarios) if s.fault is not None and s.fault.severity > 0]
    if not faulty:
        return out
    healthy = simulate_batch([dataclasses.replace(scenarios[i], fault=None) for i in faulty])
    for i, h in zip(faulty, healthy, strict=True):
        s = scenarios[i]
        gb = s.transmission.gearbox
        # Wear is on both gears; its residual is measured over the pinion's shaft.
        teeth = gb.wheel_teeth if not isinstance(s.fault, Wear) and s.fault.wheel == "wheel" else gb.pinion_teeth
        r_f, r_h = _residual(responses[i], teeth), _residual(h, teeth)
        if r_f is None or r_h is None:  # the pair runs at slightly different speeds: either may fall short
            continue
        change, base = float(np.sum((r_f - r_h) ** 2)), float(np.sum(r_h**2))
        out[i] = 10.0 * math.log10(change / base) if change > 0 and base > 0 else (-math.inf if base > 0 else math.inf)
    return out
