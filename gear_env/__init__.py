"""gear_env: labelled gearbox vibration under non-stationary load.

The physics core reproduces the 8-degree-of-freedom spur-gear transmission of
Chaari et al. (2012). A ``Scenario`` says what happens (machine, load, fault,
sensor, seed); ``simulate`` turns it into a ``Response``; a
``ScenarioSampler`` draws scenarios at random.

The names below are imported on first use (PEP 562): ``import gear_env``
registers the envs and loads none of numba, scipy or the physics, so a
process that only asks for ``--help`` or a dataset's info starts fast.
"""

import importlib

from gear_env.registration import register_envs
from gear_env.threading_layer import preload_tbb

_EXPORTS = {
    "ManufacturingErrors": "gear_env.physics.errors",
    **dict.fromkeys(("ToothBreakage", "ToothCrack", "ToothSpall", "Wear"), "gear_env.physics.faults"),
    **dict.fromkeys(("GearDesign", "MotorNameplate", "rig"), "gear_env.physics.geometry"),
    **dict.fromkeys(("ConstantLoad", "DiggingLoad", "HarmonicLoad", "RampLoad", "RandomLoad", "SawtoothLoad",
                     "SineLoad", "SquareLoad"), "gear_env.physics.loads"),
    **dict.fromkeys(("Gearbox", "Motor", "Transmission"), "gear_env.physics.params"),
    **dict.fromkeys(("Resonance", "SensorPath"), "gear_env.physics.sensor_path"),
    "Realism": "gear_env.realism",
    "ScenarioSampler": "gear_env.sampler",
    **dict.fromkeys(("Scenario", "Sensor", "SolverSettings"), "gear_env.scenario"),
    **dict.fromkeys(("Response", "simulate", "simulate_batch"), "gear_env.simulation"),
}

__all__ = sorted(_EXPORTS)
__version__ = "0.1.0"


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'gear_env' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


preload_tbb()  # before the first parallel kernel (none runs at import): numba then takes TBB, which survives a fork
register_envs()
