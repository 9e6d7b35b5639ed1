"""PX4's standard parameters for the ParameterStore, from the table in ``px4_params.toml``.

The table is PX4's own definitions (name, type, default, min/max, unit, group, descriptions,
enum values, bitmask bits, reboot_required), transcribed with each entry's PX4 source file.
Here each entry becomes a ``ParamSpec``; where the quantity is the vehicle's (battery cells,
voltages, capacity, resistance, hover thrust) the default comes from the vehicle config
(``VEHICLE_DEFAULTS``) and the parameter is read-only, since the simulated physics is built
from the config and would not follow a changed value.

``acted`` says whether the simulated flight software or endpoint acts on a value; the others
are stored, validated (type, PX4's range) and reported, so ground stations that read them
(QGroundControl's setup pages) find them, and docs/mavlink.md lists which is which.
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from functools import cache
from importlib import resources
from typing import Any

from voliro_core.model import VehicleModel
from voliro_core.model.vehicle import N_ROTORS

from voliro_sim.flight.param_spec import FLOAT_MAX, INT32_MAX, INT32_MIN, ParamSpec

# Flight-mode slots (COM_FLTMODE1..6): PX4 commander's module.yaml value list.
_FLTMODE_VALUES = {
    -1: "Unassigned", 0: "Manual", 1: "Altitude", 2: "Position", 9: "Position Slow",
    3: "Mission", 4: "Hold", 10: "Takeoff", 11: "Land", 5: "Return", 6: "Acro", 7: "Offboard",
    8: "Stabilized", 12: "Follow Me", 13: "Precision Land", 16: "Altitude Cruise",
    **{100 + i: f"External Mode {i + 1}" for i in range(8)},
}  # fmt: skip
# RC_MAP_*: 0 unassigned, 1..18 the channel (PX4 rc_update's @value list).
_RC_CHANNEL_VALUES = {0: "Unassigned", **{i: f"Channel {i}" for i in range(1, 19)}}
# PX4's @boolean parameters (px_process_params writes them as this two-value enum).
_BOOLEAN_VALUES = {0: "Disabled", 1: "Enabled"}


def _cell_resistance_ohm(m: VehicleModel) -> float:
    b = m.params.battery
    return b.pack_resistance_ohm * b.packs_parallel / b.cells_series


# The vehicle's quantities: ``vehicle = "<key>"`` in the table -> the value from the config.
VEHICLE_DEFAULTS: dict[str, Callable[[VehicleModel], float]] = {
    "battery.cells_series": lambda m: m.params.battery.cells_series,
    "battery.cell_full_v": lambda m: m.params.battery.cell_full_v,
    "battery.cell_empty_v": lambda m: m.params.battery.cell_empty_v,
    "battery.capacity_mah": lambda m: (
        m.params.battery.capacity_mah_per_pack * m.params.battery.packs_parallel
    ),
    "battery.cell_resistance_ohm": _cell_resistance_ohm,
    # Normalised thrust to hover: weight over all rotors' full thrust.
    "hover_thrust": lambda m: m.weight_n / (N_ROTORS * m.rotor_full_thrust_n),
}

# ParameterStore groups for the parameters defined in flight/params.py and by other modules
# (their ParamSpec leaves ``group`` empty): PX4's group of each PX4 prefix, ours for VX_/CA_.
PREFIX_GROUPS: tuple[tuple[str, str], ...] = (
    ("VX_", "VoliroX"),
    ("CA_SV_", "Geometry"),
    ("COM_", "Commander"),
    ("BAT", "Battery Calibration"),
    ("MPC_", "Multicopter Position Control"),
    ("MIS_", "Mission"),
    ("NAV_", "Mission"),
    ("RTL_", "Return Mode"),
    ("GF_", "Geofence"),
    ("SYS_", "System"),
    ("MAV_", "MAVLink"),
    ("SIM_", "Simulator"),
)


def group_of(spec: ParamSpec) -> str:
    """The spec's group, or the group of its name's prefix (``"Miscellaneous"`` for none)."""
    if spec.group:
        return spec.group
    for prefix, group in PREFIX_GROUPS:
        if spec.name.startswith(prefix):
            return group
    return "Miscellaneous"


@cache
def px4_table() -> dict[str, dict[str, Any]]:
    """The PX4 parameter table as read from ``px4_params.toml`` (name -> entry)."""
    text = resources.files("voliro_sim.flight").joinpath("px4_params.toml").read_text()
    return tomllib.loads(text)


def px4_specs(model: VehicleModel) -> list[ParamSpec]:
    """A ``ParamSpec`` for every entry of the PX4 table, vehicle defaults from ``model``."""
    return [_spec(name, entry, model) for name, entry in px4_table().items()]


def _spec(name: str, e: dict[str, Any], model: VehicleModel) -> ParamSpec:
    ptype = e["type"]
    if ptype not in ("int32", "float"):
        raise ValueError(f"px4_params.toml: {name} has type {ptype!r}")
    values = _values(e)
    lo_default, hi_default = (
        (INT32_MIN, INT32_MAX) if ptype == "int32" else (-FLOAT_MAX, FLOAT_MAX)
    )
    default: float | int = e["default"]
    if "vehicle" in e:
        default = VEHICLE_DEFAULTS[e["vehicle"]](model)
    elif "sim_default" in e:
        default = e["sim_default"]
    default = int(default) if ptype == "int32" else float(default)
    spec = ParamSpec(
        name, ptype, default,
        float(e.get("min", min(values) if values else lo_default)),
        float(e.get("max", max(values) if values else hi_default)),
        e.get("unit", ""), e["short"],
        read_only=bool(e.get("read_only", False)),
        group=e["group"],
        long_desc=e.get("long", ""),
        decimals=e.get("decimal"),
        increment=e.get("increment"),
        values=tuple(sorted(values.items())),
        bitmask=tuple(sorted((int(k), v) for k, v in e.get("bitmask", {}).items())),
        reboot_required=bool(e.get("reboot_required", False)),
        acted_on=bool(e.get("acted", False)),
        px4_default=e["default"],
        source=e["src"],
        differs=e.get("differs", ""),
    )  # fmt: skip
    if not spec.min <= spec.default <= spec.max:
        raise ValueError(
            f"{name}: default {spec.default!r} outside [{spec.min:g}, {spec.max:g}] "
            "(check the vehicle config)"
        )
    return spec


def _values(e: dict[str, Any]) -> dict[int, str]:
    if e.get("fltmode_slot"):
        return dict(_FLTMODE_VALUES)
    if e.get("rc_channel"):
        return dict(_RC_CHANNEL_VALUES)
    if e.get("boolean"):
        return dict(_BOOLEAN_VALUES)
    return {int(k): v for k, v in e.get("values", {}).items()}
