"""Vehicle model: validated parameters (TOML) and the paper's geometry and allocation matrices."""

from voliro_core.model.params import DEFAULT_CONFIG_PATH, ConfigError, VehicleParams
from voliro_core.model.vehicle import ARM_OF_ROTOR, N_ARMS, N_ROTORS, VehicleModel, u_from

__all__ = [
    "ARM_OF_ROTOR",
    "DEFAULT_CONFIG_PATH",
    "N_ARMS",
    "N_ROTORS",
    "ConfigError",
    "VehicleModel",
    "VehicleParams",
    "u_from",
]
