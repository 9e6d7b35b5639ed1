"""The paper's geometric 6-DOF controller (eq. f_d with Lee 2010 errors)."""

from voliro_sim.control.geometric import ControlOutput, GeometricController, attitude_error

__all__ = ["ControlOutput", "GeometricController", "attitude_error"]
