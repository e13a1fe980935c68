"""gear_env: labelled gearbox vibration under non-stationary load.

The physics core reproduces the 8-degree-of-freedom spur-gear transmission of
Chaari et al. (2012). A ``Scenario`` says what happens (machine, load, fault,
sensor, seed); ``simulate`` turns it into a ``Response``; a
``ScenarioSampler`` draws scenarios at random.
"""

from gear_env.physics.errors import ManufacturingErrors
from gear_env.physics.faults import ToothBreakage, ToothCrack, ToothSpall, Wear
from gear_env.physics.geometry import GearDesign, MotorNameplate, rig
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
from gear_env.physics.sensor_path import Resonance, SensorPath
from gear_env.realism import Realism
from gear_env.sampler import ScenarioSampler
from gear_env.scenario import Scenario, Sensor, SolverSettings
from gear_env.simulate import Response, simulate, simulate_batch
from gear_env.threading_layer import preload_tbb

preload_tbb()  # before the first parallel kernel (none runs at import): numba then takes TBB, which survives a fork

__all__ = [
    "ConstantLoad",
    "DiggingLoad",
    "GearDesign",
    "Gearbox",
    "HarmonicLoad",
    "ManufacturingErrors",
    "Motor",
    "MotorNameplate",
    "RampLoad",
    "RandomLoad",
    "Realism",
    "Resonance",
    "Response",
    "SawtoothLoad",
    "Scenario",
    "ScenarioSampler",
    "Sensor",
    "SensorPath",
    "SineLoad",
    "SolverSettings",
    "SquareLoad",
    "ToothBreakage",
    "ToothCrack",
    "ToothSpall",
    "Transmission",
    "Wear",
    "rig",
    "simulate",
    "simulate_batch",
]
__version__ = "0.1.0"

from gear_env.envs import register_envs  # noqa: E402 - after the names the envs import

register_envs()
