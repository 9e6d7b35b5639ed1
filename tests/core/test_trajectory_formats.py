"""Parsing trajectory files: CSV, JSON, YAML (valid and invalid), with issue indices."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from voliro_core.so3 import quat_from_axis_angle, quat_to_rot
from voliro_core.trajectory import (
    MAX_ISSUES_PER_KIND,
    TrajectoryError,
    builtin_trajectory,
    euler_deg_to_quat,
    load_trajectory,
    parse_trajectory,
    trajectory_to_text,
)

EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"

CSV_OK = """# a comment line
t,x,y,z,qw,qx,qy,qz
0,0,0,1.5,1,0,0,0
2,0.5,0,1.5,1,0,0,0
4,1.0,0,1.5,0.9659258,0,0,0.2588190
"""


def _issues(text: str | bytes, fmt: str) -> list:  # type: ignore[type-arg]
    with pytest.raises(TrajectoryError) as e:
        parse_trajectory(text, fmt)  # type: ignore[arg-type]
    return e.value.issues


def test_parse_csv_valid_reads_keyframes() -> None:
    traj = parse_trajectory(CSV_OK, "csv", name="csv-ok")
    assert traj.name == "csv-ok"
    assert traj.n_keyframes == 3
    assert traj.duration_s == pytest.approx(4.0)
    np.testing.assert_allclose(traj.position_m[2], [1.0, 0.0, 1.5])
    assert traj.keyframes[1].velocity_m_s is None


def test_parse_csv_optional_velocity_columns_are_used() -> None:
    text = (
        "t,x,y,z,qw,qx,qy,qz,vx,vy,vz,wx,wy,wz\n0,0,0,1,1,0,0,0,0,0,0,0,0,0\n"
        "1,0.5,0,1,1,0,0,0,0.7,0,0,0,0,0\n2,1,0,1,1,0,0,0,0,0,0,0,0,0\n"
    )
    traj = parse_trajectory(text.encode(), "csv")
    np.testing.assert_allclose(traj.sample(1.0).velocity_m_s, [0.7, 0.0, 0.0], atol=1e-12)


def test_parse_csv_errors_name_every_bad_row() -> None:
    text = (
        "t,x,y,z,qw,qx,qy,qz\n"
        "0,0,0,1.5,1,0,0,0\n"
        "1,nan,0,1.5,1,0,0,0\n"  # row 1: NaN
        "0.5,0,0,1.5,1,0,0,0\n"  # row 2: time goes back
        "3,0,0,1.5,0.5,0,0,0\n"  # row 3: |q| = 0.5
        "4,0,zero,1.5,1,0,0,0\n"  # row 4: not a number
        "5,0,0,1.5,1,0,0\n"  # row 5: missing field
    )
    issues = _issues(text, "csv")
    by_row = {(i.index, i.field) for i in issues}
    assert (1, "x") in by_row  # the cell: row 1, column x
    assert (2, "t") in by_row
    assert (3, "quat_wxyz") in by_row
    assert (4, "y") in by_row
    assert (5, "row") in by_row
    assert all(i.index is not None for i in issues)


def test_parse_csv_missing_column_is_file_level_issue() -> None:
    issues = _issues("t,x,y,qw,qx,qy,qz\n0,0,0,1,0,0,0\n1,0,0,1,0,0,0\n", "csv")
    assert [(i.index, i.field) for i in issues] == [(None, "header")]
    assert "'z'" in issues[0].message


def test_parse_csv_without_header_is_rejected() -> None:
    issues = _issues("0,0,0,1.5,1,0,0,0\n1,0,0,1.5,1,0,0,0\n", "csv")
    assert issues[0].field == "header"


def test_parse_csv_unknown_and_partial_columns_are_reported() -> None:
    issues = _issues("t,x,y,z,qw,qx,qy,qz,vx,speed\n0,0,0,1,1,0,0,0,0,0\n", "csv")
    messages = " ".join(i.message for i in issues)
    assert "'speed'" in messages and "vx,vy,vz" in messages


def test_parse_many_bad_rows_caps_issues_per_kind() -> None:
    rows = "".join(f"{i},0,0,1,2,0,0,0\n" for i in range(500))  # all |q| = 2
    issues = _issues("t,x,y,z,qw,qx,qy,qz\n" + rows, "csv")
    assert len(issues) == MAX_ISSUES_PER_KIND + 1
    assert issues[0].index is None and "500 in total" in issues[0].message  # file-level first


def test_parse_json_valid_with_euler_and_quaternion() -> None:
    doc = {
        "name": "json-ok",
        "frame": "world_enu",
        "keyframes": [
            {"t": 0, "position": [0, 0, 1.5], "quat_wxyz": [1, 0, 0, 0]},
            {
                "t": 3,
                "position": [0, 0, 1.5],
                "euler_deg": [0, 0, 90],
                "angular_velocity": [0, 0, 0],
            },
        ],
    }
    traj = parse_trajectory(json.dumps(doc), "json")
    assert traj.name == "json-ok"
    np.testing.assert_allclose(
        abs(traj.quat_wxyz[1] @ quat_from_axis_angle([0, 0, 1], np.pi / 2)), 1.0
    )


def test_euler_deg_convention_is_z_y_x_intrinsic() -> None:
    q = euler_deg_to_quat(10.0, 20.0, 30.0)
    R = quat_to_rot(q)
    Rz = quat_to_rot(quat_from_axis_angle([0, 0, 1], np.radians(30)))
    Ry = quat_to_rot(quat_from_axis_angle([0, 1, 0], np.radians(20)))
    Rx = quat_to_rot(quat_from_axis_angle([1, 0, 0], np.radians(10)))
    np.testing.assert_allclose(R, Rz @ Ry @ Rx, atol=1e-12)


def test_parse_json_errors_name_keyframe_and_field() -> None:
    doc = {
        "keyframes": [
            {"t": 0, "position": [0, 0, 1.5], "quat_wxyz": [1, 0, 0, 0]},
            {"t": 1, "position": [0, 0], "quat_wxyz": [1, 0, 0, 0]},
            {"t": "soon", "position": [0, 0, 1.5], "quat_wxyz": [1, 0, 0, 0]},
            {"t": 3, "position": [0, 0, 1.5]},
            {"t": 4, "position": [0, 0, 1.5], "quat_wxyz": [1, 0, 0, 0], "colour": "red"},
        ],
        "units": "SI",
    }
    issues = _issues(json.dumps(doc), "json")
    got = {(i.index, i.field) for i in issues}
    assert {(1, "position"), (2, "t"), (3, "quat_wxyz"), (4, "keys"), (None, "keys")} <= got
    unknown = {i.index: i.message for i in issues if i.field == "keys"}
    assert "'colour'" in unknown[4] and "'units'" in unknown[None]


def test_parse_json_syntax_error_is_file_level() -> None:
    issues = _issues('{"keyframes": [', "json")
    assert issues[0].index is None and "line 1" in issues[0].message


def test_parse_yaml_valid() -> None:
    text = """
name: yaml-ok
keyframes:
  - {t: 0, position: [0, 0, 1.5], quat_wxyz: [1, 0, 0, 0]}
  - t: 2.5
    position: [0.5, 0, 1.5]
    euler_deg: [20, 0, 0]
"""
    traj = parse_trajectory(text, "yaml")
    assert traj.name == "yaml-ok" and traj.n_keyframes == 2


def test_parse_yaml_exponent_without_dot_is_a_number() -> None:
    text = (
        "keyframes:\n - {t: 0, position: [0, 0, 1.5], quat_wxyz: [1, 0, 0, 0]}\n"
        " - {t: 2e0, position: [1e-1, 0, 1.5], quat_wxyz: [1, 0, 0, 0]}\n"
    )
    traj = parse_trajectory(text, "yaml")
    assert traj.duration_s == pytest.approx(2.0)
    assert traj.position_m[1, 0] == pytest.approx(0.1)


def test_parse_yaml_syntax_error_names_line() -> None:
    issues = _issues("keyframes:\n  - {t: 0, position: [0, 0\n  - t: 1\n", "yaml")
    assert (
        issues[0].index is None
        and "invalid YAML" in issues[0].message
        and "line" in issues[0].message
    )


def test_parse_yaml_nan_quaternion_is_not_finite() -> None:
    text = (
        "keyframes:\n"
        " - {t: 0, position: [0,0,1], quat_wxyz: [.nan,0,0,0]}\n"
        " - {t: 1, position: [0,0,1], quat_wxyz: [1,0,0,0]}\n"
    )
    issues = _issues(text, "yaml")
    assert (0, "quat_wxyz") in {(i.index, i.field) for i in issues}
    assert any(i.limit == "finite" for i in issues)


@pytest.mark.parametrize("fmt", ["csv", "json", "yaml"])
def test_trajectory_text_round_trip_preserves_samples(fmt: str) -> None:
    traj = builtin_trajectory("paper-cartwheel")
    back = parse_trajectory(trajectory_to_text(traj, fmt), fmt)  # type: ignore[arg-type]
    ts = np.linspace(0.0, traj.duration_s, 500)
    a, b = traj.sample_many(ts), back.sample_many(ts)
    np.testing.assert_allclose(b.position_m, a.position_m, atol=1e-6)
    np.testing.assert_allclose(b.angular_velocity_rad_s, a.angular_velocity_rad_s, atol=1e-6)


def test_load_trajectory_unknown_suffix_is_rejected(tmp_path: Path) -> None:
    p = tmp_path / "traj.txt"
    p.write_text(CSV_OK)
    with pytest.raises(TrajectoryError) as e:
        load_trajectory(p)
    assert e.value.issues[0].field == "format"


@pytest.mark.parametrize("name", ["square.csv", "square.json", "flip.yaml"])
def test_load_trajectory_documented_examples_parse(name: str) -> None:
    traj = load_trajectory(EXAMPLES / name)
    assert traj.name == Path(name).stem
    assert traj.duration_s > 0.0


def test_load_trajectory_documented_invalid_example_lists_several_errors() -> None:
    with pytest.raises(TrajectoryError) as e:
        load_trajectory(EXAMPLES / "invalid.csv")
    assert len({i.index for i in e.value.issues}) >= 3
