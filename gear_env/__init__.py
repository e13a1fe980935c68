"""gear_env: labelled gearbox vibration under non-stationary load.

The physics core reproduces the 8-degree-of-freedom spur-gear transmission of
Chaari et al. (2012). A ``Scenario`` says what happens (machine, load, fault,
sensor, seed); ``simulate`` turns it into a ``Response``; a
``ScenarioSampler`` draws scenarios at random.
"""

from gear_env.physics.faults import ToothBreakage, ToothCrack, ToothSpall, Wear
from gear_env.physics.loads import (
    ConstantLoad,
    DiggingLoad,
    HarmonicLoad,
    RampLoad,
    RandomLoad,
    SawtoothLoad,
    SineLoad,
    SquareLoad,
)
from gear_env.physics.params import Gearbox, Motor, Transmission
from gear_env.sampler import ScenarioSampler
from gear_env.scenario import Scenario, Sensor, SolverSettings
from gear_env.simulate import Response, simulate, simulate_batch

__all__ = [
    "ConstantLoad",
    "DiggingLoad",
    "Gearbox",
    "HarmonicLoad",
    "Motor",
    "RampLoad",
    "RandomLoad",
    "Response",
    "SawtoothLoad",
    "Scenario",
    "ScenarioSampler",
    "Sensor",
    "SineLoad",
    "SolverSettings",
    "SquareLoad",
    "ToothBreakage",
    "ToothCrack",
    "ToothSpall",
    "Transmission",
    "Wear",
    "simulate",
    "simulate_batch",
]
__version__ = "0.1.0"

from gear_env.envs import register_envs  # noqa: E402 - after the names the envs import

register_envs()
