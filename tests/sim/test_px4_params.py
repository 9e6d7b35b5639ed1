"""PX4's standard parameters in the ParameterStore: PX4's names, types, defaults and ranges,
the vehicle's own quantities from the vehicle config (read-only), one definition per name,
and the acted-on ones acting as PX4 (COM_DISARM_LAND 0 = no auto-disarm)."""

from __future__ import annotations

import pytest
from voliro_core.mavlink.px4 import MAV_TYPE_DODECAROTOR
from voliro_core.model import VehicleModel
from voliro_sim.flight import FlightMode, ParameterStore, Simulator
from voliro_sim.flight.px4_params import px4_table

MODEL = VehicleModel.default()


def test_px4_params_names_types_and_defaults_as_px4() -> None:
    store = ParameterStore(MODEL)
    expected = {  # name: (type, PX4 default) for the ones PX4 and the simulator agree on
        "SYS_AUTOCONFIG": ("int32", 0), "MAV_SYS_ID": ("int32", 1), "MAV_COMP_ID": ("int32", 1),
        "COM_DL_LOSS_T": ("int32", 10), "COM_RC_LOSS_T": ("float", 0.5),
        "COM_RC_IN_MODE": ("int32", 3), "NAV_DLL_ACT": ("int32", 0), "NAV_RCL_ACT": ("int32", 2),
        "COM_OBL_RC_ACT": ("int32", 0), "COM_FLTMODE6": ("int32", -1),
        "BAT1_SOURCE": ("int32", 0), "BAT_EMERGEN_THR": ("float", 0.05),
        "SDLOG_MODE": ("int32", 0), "SDLOG_PROFILE": ("int32", 1), "SENS_BOARD_ROT": ("int32", 0),
        "COM_OF_LOSS_T": ("float", 1.0), "COM_DISARM_LAND": ("float", 2.0),
    }  # fmt: skip
    for name, (ptype, default) in expected.items():
        assert store.type_of(name) == ptype, name
        assert store.get(name) == pytest.approx(default), name
    assert store.get("MAV_TYPE") == MAV_TYPE_DODECAROTOR
    for name in ("CAL_ACC0_ID", "CAL_GYRO0_ID", "CAL_MAG0_ID", "SYS_AUTOSTART"):
        assert store.get(name) != 0, name  # ground stations read the vehicle as set up


def test_px4_params_vehicle_quantities_from_config_and_read_only() -> None:
    store = ParameterStore(MODEL)
    b = MODEL.params.battery
    assert store.get("BAT1_N_CELLS") == b.cells_series
    assert store.get("BAT1_V_CHARGED") == pytest.approx(b.cell_full_v)
    assert store.get("BAT1_V_EMPTY") == pytest.approx(b.cell_empty_v)
    assert store.get("BAT1_CAPACITY") == pytest.approx(b.capacity_mah_per_pack * b.packs_parallel)
    assert store.get("MPC_THR_HOVER") == pytest.approx(
        MODEL.weight_n / (12 * MODEL.rotor_full_thrust_n)
    )
    assert "read-only" in (store.set("BAT1_N_CELLS", 4) or "")
    assert "read-only" in (store.set("MPC_THR_HOVER", 0.5) or "")
    assert store.set("BAT1_N_CELLS", b.cells_series) is None  # the same value is no change


def test_px4_params_range_and_type_validated_as_px4_defines() -> None:
    store = ParameterStore(MODEL)
    assert "out of range" in (store.set("COM_DL_LOSS_T", 4) or "")  # PX4: 5 .. 300 s
    assert "integer" in (store.set("COM_FLTMODE1", 2.5) or "")
    assert store.set("COM_FLTMODE1", 2) is None and store.get("COM_FLTMODE1") == 2
    assert "out of range" in (store.set("NAV_RCL_ACT", 0) or "")  # PX4: 1 .. 6


def test_px4_params_table_has_no_name_of_flight_params_and_every_entry_sourced() -> None:
    ours = {"COM_OF_LOSS_T", "COM_DISARM_LAND", "BAT_LOW_THR", "BAT_CRIT_THR", "MIS_TAKEOFF_ALT",
            "MPC_TKO_SPEED", "MPC_LAND_SPEED", "SYS_FAILURE_EN", "SIM_GPS_USED"}
    table = px4_table()
    assert not ours & set(table)  # one definition per name (the store also refuses two)
    for name, entry in table.items():
        assert entry["src"].startswith("src/") and entry["group"] and entry["short"], name


# The keys px4_params.py reads; any other is a typo it would silently ignore.
_TABLE_KEYS = {
    "src", "group", "type", "default", "sim_default", "vehicle", "min", "max", "unit", "decimal",
    "increment", "reboot_required", "read_only", "acted", "short", "long", "values", "bitmask",
    "boolean", "fltmode_slot", "rc_channel", "differs",
}  # fmt: skip


def test_px4_params_table_keys_known_and_values_consistent() -> None:
    for name, entry in px4_table().items():
        assert set(entry) <= _TABLE_KEYS, (name, set(entry) - _TABLE_KEYS)
        assert entry["src"].endswith((".yaml", ".c")), name  # a PX4 definition file
    store = ParameterStore(MODEL)
    for spec in store.specs():
        if spec.values:  # an enum's value is one of its values (as QGroundControl shows it)
            assert store.get(spec.name) in dict(spec.values), spec.name
        if spec.bitmask:  # a bitmask's value sets only its defined bits
            bits = sum(1 << i for i, _ in spec.bitmask)
            assert int(store.get(spec.name)) & ~bits == 0, spec.name
        if spec.source:  # a PX4 parameter: PX4's definition file and group
            assert spec.source.startswith("src/") and spec.group, spec.name


def test_com_disarm_land_zero_keeps_vehicle_armed_after_landing_as_px4() -> None:
    sim = Simulator(MODEL, seed=3)
    assert sim.params.set("COM_DISARM_LAND", 0.0) is None
    sim.run_for(0.05)
    assert sim.arm().accepted and sim.takeoff(1.0).accepted
    sim.run_for(5.0)
    assert sim.land().accepted
    sim.run_for(8.0)
    s = sim.snapshot()
    assert s.landed and s.armed and s.mode == FlightMode.LAND
