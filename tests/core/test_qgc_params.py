"""QGroundControl's .params format (voliro_core.mavlink.qgc_params) against a file QGC wrote
(tests/data/qgc, from PX4 1.12.3 SITL): read as QGC reads it, each line written back byte for
byte as QGC writes it, and malformed lines refused with their number."""

from __future__ import annotations

from pathlib import Path

import pytest
from voliro_core.mavlink import qgc_params

QGC_FILE = Path(__file__).parents[1] / "data" / "qgc" / "SITL_RC_MANUAL_SYSID_BASELINE.params"


def test_params_file_reads_a_file_qgc_wrote() -> None:
    rows = qgc_params.parse(QGC_FILE.read_text())
    assert len(rows) == 34
    by_name = {r.name: r for r in rows}
    assert by_name["BAT_N_CELLS"].value == 4 and by_name["BAT_N_CELLS"].param_type == 6
    assert by_name["BAT_CRIT_THR"].param_type == 9
    assert by_name["BAT_CRIT_THR"].value == pytest.approx(0.07, rel=1e-7)
    assert by_name["ASPD_FS_T_START"].value == -1
    assert {(r.system_id, r.component_id) for r in rows} == {(1, 1)}
    assert rows[0].line == 9  # after QGC's 8 header lines


def test_params_file_writes_every_line_as_qgc_does() -> None:
    lines = QGC_FILE.read_text().splitlines()
    for r in qgc_params.parse(QGC_FILE.read_text()):
        ours = qgc_params.serialise([(r.name, r.value, r.param_type)], system_id=1, component_id=1)
        assert ours.splitlines()[-1] == lines[r.line - 1]
    # QGC's header lines as QGC writes them (ParameterManager::writeParametersToStream)
    text = qgc_params.serialise([("VX_KP", 49.0, 9)], system_id=3, component_id=1)
    assert text.splitlines()[0] == "# Onboard parameters for Vehicle 3"
    assert qgc_params.HEADER_COLUMNS in text.splitlines()
    assert text.endswith("3\t1\tVX_KP\t49.000000000000000000\t9\n")


def test_params_file_round_trip_keeps_float32_values() -> None:
    values = [("A_FLOAT", 0.07, 9), ("B_INT", -3, 6), ("C_BIG", 123456.789, 9)]
    back = qgc_params.parse(qgc_params.serialise(values, system_id=1, component_id=1))
    assert [(r.name, r.param_type) for r in back] == [(n, t) for n, _, t in values]
    assert back[1].value == -3
    assert qgc_params.format_value(back[0].value, 9) == qgc_params.format_value(0.07, 9)


@pytest.mark.parametrize(
    ("line", "error"),
    [
        ("1\t1\tVX_KP 2", "line 3: 3 tab-separated fields"),
        ("1\t1\tVX_KP\tabc\t9", "line 3: VX_KP: value 'abc' is not a number"),
        ("1\t1\tVX_KP\t1.5\t6", "line 3: VX_KP: value '1.5' is not an integer (INT32)"),
        ("1\t1\tVX_KP\t1\t42", "line 3: VX_KP: type 42 is not a MAV_PARAM_TYPE"),
        ("x\t1\tVX_KP\t1\t9", "line 3: Vehicle-Id, Component-Id and Type must be integers"),
        ("1\t1\tTHIS_NAME_IS_TOO_LONG\t1\t9", "line 3: parameter name 'THIS_NAME_IS_TOO_LONG'"),
        ("1\t1\tVX_KP\tnan\t9", "line 3: VX_KP: value 'nan' is not finite"),
        ("1\t1\tVX_KD\t1\t9", "line 3: VX_KD is already set on line 2"),
    ],
)
def test_params_file_malformed_line_named(line: str, error: str) -> None:
    text = f"# Vehicle-Id Component-Id Name Value Type\n1\t1\tVX_KD\t2\t9\n{line}\n"
    with pytest.raises(qgc_params.ParamsFileError) as exc:
        qgc_params.parse(text)
    assert str(exc.value).startswith(error)
