"""MAVLink protocol pieces both ends share: dialect, frames, PX4 modes, parameter codec."""
