"""The offboard assembler: SET_POSITION_TARGET_LOCAL_NED + SET_ATTITUDE_TARGET -> one Setpoint."""

from __future__ import annotations

import math

import numpy as np
import pytest
from voliro_core.mavlink import frames
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.so3 import quat_to_euler_zyx
from voliro_core.types import KinematicState, Setpoint
from voliro_sim.mavlink.offboard import OffboardAssembler, SetpointError

M = mavlink
VEL_IGNORE = (
    M.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | M.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | M.POSITION_TARGET_TYPEMASK_VZ_IGNORE
)
ACC_IGNORE = (
    M.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | M.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | M.POSITION_TARGET_TYPEMASK_AZ_IGNORE
)
POS_IGNORE = (
    M.POSITION_TARGET_TYPEMASK_X_IGNORE
    | M.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | M.POSITION_TARGET_TYPEMASK_Z_IGNORE
)
YAW_IGNORE = M.POSITION_TARGET_TYPEMASK_YAW_IGNORE | M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE


def _pstl(
    mask: int,
    pos: tuple[float, float, float] = (1.0, 2.0, -3.0),
    vel: tuple[float, float, float] = (0.1, 0.2, -0.3),
    acc: tuple[float, float, float] = (0.01, 0.02, -0.03),
    yaw: float = 0.0,
    yaw_rate: float = 0.0,
    frame: int = M.MAV_FRAME_LOCAL_NED,
) -> object:
    return M.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, frame, mask, *pos, *vel, *acc, yaw, yaw_rate
    )


def _sat(mask: int, q: list[float], rates: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> object:
    return M.MAVLink_set_attitude_target_message(0, 1, 1, mask, q, *rates, 0.5)


def _state() -> KinematicState:
    return KinematicState(position_m=np.array([5.0, 6.0, 7.0]))


def test_offboard_position_velocity_acceleration_converted_to_enu() -> None:
    sp = OffboardAssembler().position_target(_pstl(YAW_IGNORE), _state(), None)
    np.testing.assert_allclose(sp.position_m, [2.0, 1.0, 3.0])
    np.testing.assert_allclose(sp.velocity_m_s, [0.2, 0.1, 0.3])
    np.testing.assert_allclose(sp.acceleration_m_s2, [0.02, 0.01, 0.03])
    np.testing.assert_allclose(sp.quat_wxyz, [1.0, 0.0, 0.0, 0.0])  # held attitude = estimate


def test_offboard_ignored_fields_hold_estimate_and_zero_rates() -> None:
    mask = POS_IGNORE & ~M.POSITION_TARGET_TYPEMASK_Z_IGNORE | ACC_IGNORE | YAW_IGNORE
    sp = OffboardAssembler().position_target(_pstl(mask), _state(), None)
    # x, y ignored -> the estimate's (ENU x = 5, y = 6); z from the message (down -3 -> up 3).
    np.testing.assert_allclose(sp.position_m, [5.0, 6.0, 3.0])
    np.testing.assert_allclose(sp.acceleration_m_s2, 0.0)
    np.testing.assert_allclose(sp.velocity_m_s, [0.2, 0.1, 0.3])


def test_offboard_ignored_values_may_be_nan() -> None:
    mask = VEL_IGNORE | ACC_IGNORE | YAW_IGNORE
    msg = _pstl(mask, vel=(math.nan,) * 3, acc=(math.nan,) * 3, yaw=math.nan, yaw_rate=math.nan)
    sp = OffboardAssembler().position_target(msg, _state(), None)
    assert np.all(np.isfinite(sp.velocity_m_s)) and np.all(np.isfinite(sp.quat_wxyz))


def test_offboard_yaw_and_yaw_rate_from_position_target() -> None:
    mask = VEL_IGNORE | ACC_IGNORE
    sp = OffboardAssembler().position_target(
        _pstl(mask, yaw=math.radians(30), yaw_rate=0.2), _state(), None
    )
    _, _, yaw = quat_to_euler_zyx(frames.quat_enu_flu_to_ned_frd_array(sp.quat_wxyz))
    assert math.degrees(yaw) == pytest.approx(30.0)
    np.testing.assert_allclose(sp.angular_velocity_rad_s, [0.0, 0.0, -0.2])  # NED down -> up


def test_offboard_attitude_target_overrides_yaw_and_combines_with_position() -> None:
    a = OffboardAssembler()
    a.position_target(_pstl(VEL_IGNORE | ACC_IGNORE, yaw=1.0), _state(), None)
    roll = 0.4
    q_ned = [math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0]
    sp = a.attitude_target(
        _sat(M.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE, q_ned, (0.1, 0.2, 0.3)), _state(), None
    )
    np.testing.assert_allclose(sp.position_m, [2.0, 1.0, 3.0])  # kept from the position target
    r, p, _ = quat_to_euler_zyx(frames.quat_enu_flu_to_ned_frd_array(sp.quat_wxyz))
    assert (r, p) == pytest.approx((roll, 0.0))
    np.testing.assert_allclose(sp.angular_velocity_rad_s, [0.1, -0.2, -0.3])  # FRD -> FLU
    # A later position target keeps the attitude target's attitude.
    sp2 = a.position_target(
        _pstl(VEL_IGNORE | ACC_IGNORE, pos=(0.0, 0.0, -1.0), yaw=2.0), _state(), None
    )
    np.testing.assert_allclose(sp2.quat_wxyz, sp.quat_wxyz)


def test_offboard_attitude_only_holds_the_held_position() -> None:
    held = Setpoint.hold(np.array([1.0, 1.0, 2.0]), np.array([1.0, 0.0, 0.0, 0.0]))
    sp = OffboardAssembler().attitude_target(
        _sat(M.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE, [1.0, 0.0, 0.0, 0.0]), _state(), held
    )
    np.testing.assert_allclose(sp.position_m, [1.0, 1.0, 2.0])


def test_offboard_quaternion_near_unit_is_normalised() -> None:
    sp = OffboardAssembler().attitude_target(
        _sat(M.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE, [1.05, 0.0, 0.0, 0.0]), _state(), None
    )
    assert float(np.linalg.norm(sp.quat_wxyz)) == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("msg", "reason"),
    [
        (_pstl(YAW_IGNORE, pos=(math.nan, 0.0, 0.0)), "x is not finite"),
        (_pstl(YAW_IGNORE, vel=(0.0, math.inf, 0.0)), "vy is not finite"),
        (_pstl(YAW_IGNORE, pos=(0.0, 0.0, -5000.0)), "|z|"),
        (_pstl(YAW_IGNORE, acc=(500.0, 0.0, 0.0)), "|afx|"),
        (_pstl(VEL_IGNORE | ACC_IGNORE, yaw_rate=1e3), "|yaw_rate|"),
        (_pstl(YAW_IGNORE, frame=M.MAV_FRAME_BODY_NED), "frame"),
        (_pstl(YAW_IGNORE | M.POSITION_TARGET_TYPEMASK_FORCE_SET), "force"),
        (_sat(0, [math.nan, 0.0, 0.0, 0.0]), "q[0] is not finite"),
        (_sat(0, [0.0, 0.0, 0.0, 0.0]), "|q|"),
        (
            _sat(
                M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE, [1.0, 0.0, 0.0, 0.0], (99.0, 0.0, 0.0)
            ),
            "|roll_rate|",
        ),
        (
            _sat(M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE | 0b111, [1.0, 0.0, 0.0, 0.0]),
            "ignores everything",
        ),
    ],
)
def test_offboard_bad_message_refused_whole_with_reason(msg: object, reason: str) -> None:
    a = OffboardAssembler()
    good = a.position_target(_pstl(YAW_IGNORE), _state(), None)
    with pytest.raises(SetpointError, match=None) as err:
        if msg.get_type() == "SET_ATTITUDE_TARGET":  # type: ignore[attr-defined]
            a.attitude_target(msg, _state(), None)
        else:
            a.position_target(msg, _state(), None)
    assert reason in str(err.value)
    # The previous targets stay in force.
    again = a.attitude_target(
        _sat(M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE, [1, 0, 0, 0], (0.0, 0.0, 0.1)),
        _state(),
        None,
    )
    np.testing.assert_allclose(again.position_m, good.position_m)
