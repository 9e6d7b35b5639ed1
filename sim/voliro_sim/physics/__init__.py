"""Simulated VoliroX hardware: rigid body (RK4), rotors, tilt servos, coaxial and airflow
interference, power and battery, ground contact, motion-capture estimate and wind.

The hot step is compiled with numba (``physics.step``); ``physics.reference`` is the same
step in plain numpy. ``SimConfig`` holds the simulator-only settings.
"""

from voliro_sim.physics.config import SimConfig, SimConfigError
from voliro_sim.physics.engine import PhysicsEngine, warm_up_jit
from voliro_sim.physics.estimator import MocapEstimator, true_state
from voliro_sim.physics.layout import coaxial_lower_factor
from voliro_sim.physics.wind import WindModel

__all__ = [
    "MocapEstimator",
    "PhysicsEngine",
    "SimConfig",
    "SimConfigError",
    "WindModel",
    "coaxial_lower_factor",
    "true_state",
    "warm_up_jit",
]
