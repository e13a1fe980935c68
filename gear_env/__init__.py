"""gear_env: labelled gearbox vibration under non-stationary load.

The physics core reproduces the 8-degree-of-freedom spur-gear transmission of
Chaari et al. (2012); see ``gear_env.simulate`` for the entry point.
"""

from gear_env.physics.loads import ConstantLoad, SawtoothLoad
from gear_env.physics.params import Gearbox, Motor, Transmission
from gear_env.simulate import Response, Scenario, SolverSettings, simulate, simulate_batch

__all__ = [
    "ConstantLoad",
    "Gearbox",
    "Motor",
    "Response",
    "SawtoothLoad",
    "Scenario",
    "SolverSettings",
    "Transmission",
    "simulate",
    "simulate_batch",
]
__version__ = "0.1.0"
