"""Flight software as firmware runs it (modes, arming checks, failsafes, parameters, the
250 Hz control loop), the ``Simulator`` facade and the ``Runner`` time modes.
Contract: docs/architecture.md "voliro_sim.flight"."""

from voliro_sim.flight.firmware import FlightSoftware
from voliro_sim.flight.modes import CommandResult, FlightMode
from voliro_sim.flight.params import ParameterStore, ParamSpec
from voliro_sim.flight.runner import Runner
from voliro_sim.flight.simulator import SimSnapshot, Simulator
from voliro_sim.physics.config import SimConfig

__all__ = [
    "CommandResult",
    "FlightMode",
    "FlightSoftware",
    "ParamSpec",
    "ParameterStore",
    "Runner",
    "SimConfig",
    "SimSnapshot",
    "Simulator",
]
