"""voliro_core.extrapolation: one kernel for Setpoint.advanced and for many times at once."""

from __future__ import annotations

import numpy as np
from voliro_core.extrapolation import ROW_SIZE, _advance_rows, advance_rows
from voliro_core.types import Setpoint


def _setpoint(seed: int) -> Setpoint:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=4)
    p, v, a, w, alpha = (rng.normal(size=3) for _ in range(5))
    return Setpoint(p, v, a, q / np.linalg.norm(q), w, alpha)


def test_rows_for_many_times_are_each_times_setpoint_advanced_bit_for_bit() -> None:
    sp = _setpoint(1)
    dts = np.array([0.0, 1e-14, 0.004, 0.008, 0.1])
    rows = np.empty((dts.size, ROW_SIZE))
    advance_rows(sp.to_row(), dts, rows)
    for dt, row in zip(dts, rows, strict=True):
        assert np.array_equal(row, sp.advanced(float(dt)).to_row())
    np.testing.assert_allclose(rows[0], sp.to_row(), rtol=0.0, atol=1e-15)  # dt = 0


def test_compiled_kernel_is_the_plain_function() -> None:
    sp = _setpoint(2)
    dts = np.linspace(0.0, 0.1, 11)
    compiled, plain = np.empty((11, ROW_SIZE)), np.empty((11, ROW_SIZE))
    advance_rows(sp.to_row(), dts, compiled)
    _advance_rows(sp.to_row(), dts, plain)
    np.testing.assert_allclose(compiled, plain, rtol=0.0, atol=1e-15)


def test_halves_keep_the_other_part() -> None:
    sp = _setpoint(3)
    full = sp.advanced(0.02)
    trans, rot = sp.translation_advanced(0.02), sp.rotation_advanced(0.02)
    assert np.array_equal(trans.position_m, full.position_m)
    assert np.array_equal(trans.quat_wxyz, sp.quat_wxyz)
    assert np.array_equal(rot.quat_wxyz, full.quat_wxyz)
    assert np.array_equal(rot.position_m, sp.position_m)
    assert np.array_equal(rot.angular_velocity_rad_s, full.angular_velocity_rad_s)
