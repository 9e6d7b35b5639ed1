"""Hostile trajectory files: every one is refused with issues naming the problem, cheaply.

Alias bombs, numbers no float64 holds, enormous headers and key sets, too many keyframes
(voliro_core.trajectory.safe_load and formats). The sizes are those of the attacks that once
froze or crashed the ground station; no test here measures time.
"""

from __future__ import annotations

import json

import pytest
from _support.hostile_files import CSV_HEADER, HUGE_INT, alias_bomb, keyframes_yaml, wide_csv
from voliro_core.trajectory import TrajectoryError, TrajectoryIssue, parse_trajectory
from voliro_core.trajectory.csv_cells import MAX_CSV_COLUMNS
from voliro_core.trajectory.formats import MAX_KEYFRAMES
from voliro_core.trajectory.safe_load import (
    BOUNDED_LOADERS,
    YAML_MIN_NODE_BUDGET,
    OutOfRangeNumber,
    YamlBudgetError,
    load_yaml,
    short_repr,
)

HEADER = CSV_HEADER + "\n"
HUGER_INT = "9" * 10_000  # past the int() limit as well


def _issues(text: str | bytes, fmt: str) -> list[TrajectoryIssue]:
    with pytest.raises(TrajectoryError) as e:
        parse_trajectory(text, fmt)  # type: ignore[arg-type]
    return e.value.issues


def yaml_with_first_x(first_position: str) -> str:
    return (
        "keyframes:\n"
        f"  - {{t: 0, position: [{first_position}, 0, 1.5], quat_wxyz: [1, 0, 0, 0]}}\n"
        "  - {t: 1, position: [0, 0, 1.5], quat_wxyz: [1, 0, 0, 0]}\n"
    )


def json_with_first_x(first_position: str) -> str:
    return (
        '{"keyframes": ['
        f'{{"t": 0, "position": [{first_position}, 0, 1.5], "quat_wxyz": [1, 0, 0, 0]}}, '
        '{"t": 1, "position": [0, 0, 1.5], "quat_wxyz": [1, 0, 0, 0]}]}'
    )


# ---------------------------------------------------------------------- YAML aliases
def test_yaml_alias_bomb_refused_as_over_the_node_budget() -> None:
    bomb = alias_bomb()
    assert 1300 < len(bomb) < 1600  # the 1.4 KB attack: ~10**12 nodes once expanded
    issues = _issues(bomb, "yaml")
    assert len(issues) == 1
    assert issues[0].index is None
    assert "aliases" in issues[0].message
    assert str(YAML_MIN_NODE_BUDGET) in issues[0].message
    assert "line " in issues[0].message  # where the budget ran out


@pytest.mark.parametrize("loader", BOUNDED_LOADERS, ids=lambda c: c.__name__)
def test_yaml_every_bounded_loader_refuses_the_bomb_and_keeps_anchors(loader: type) -> None:
    # libyaml's parser and PyYAML's pure-Python one (the fallback) behave the same
    with pytest.raises(YamlBudgetError) as e:
        load_yaml(alias_bomb(), loader)
    assert e.value.problem_mark is not None and e.value.problem_mark.line > 0
    doc = load_yaml(f"a: &v [1, 2e0, {HUGE_INT}]\nb: *v\n", loader)
    assert doc["a"] is doc["b"] and doc["a"][:2] == [1, 2.0]
    assert isinstance(doc["a"][2], OutOfRangeNumber) and doc["a"][2].chars == 4000


def test_yaml_anchors_for_repeated_values_still_accepted() -> None:
    text = (
        "keyframes:\n"
        "  - {t: 0, position: &p [0, 0, 1.5], quat_wxyz: &level [1, 0, 0, 0]}\n"
        "  - {t: 2, position: *p, quat_wxyz: *level}\n"
        "  - {t: 4, position: [1, 0, 1.5], quat_wxyz: *level}\n"
    )
    assert parse_trajectory(text, "yaml").n_keyframes == 3


def test_yaml_alias_free_document_larger_than_the_floor_loads() -> None:
    # the budget is one node per byte: an alias-free document has fewer nodes than bytes
    doc = load_yaml(keyframes_yaml(2000))
    nodes_without_aliases = 1 + 2 + 2000 * (1 + 6 + 4 + 5)
    assert nodes_without_aliases > YAML_MIN_NODE_BUDGET  # past the floor, within the budget
    assert len(doc["keyframes"]) == 2000


def test_yaml_recursive_alias_reported_not_expanded() -> None:
    issues = _issues("keyframes: &k [*k, *k]\n", "yaml")
    assert any(i.field == "keyframe" and "expected an object" in i.message for i in issues)


def test_short_repr_of_a_huge_nested_value_is_short() -> None:
    nested: list[object] = ["lol"] * 10
    for _ in range(9):
        nested = [nested] * 10
    assert len(short_repr(nested)) <= 60
    assert len(short_repr(int(HUGE_INT) ** 2)) <= 60  # past the str-digits limit: no error


# ---------------------------------------------------------------------- numbers
@pytest.mark.parametrize("literal", [HUGE_INT, HUGER_INT, "-" + HUGE_INT])
def test_json_huge_integer_names_the_json_path(literal: str) -> None:
    issues = _issues(json_with_first_x(literal), "json")
    assert [(i.index, i.field) for i in issues] == [(0, "position")]
    assert "keyframes[0].position[0]" in issues[0].message
    assert f"{len(literal)}-character number" in issues[0].message
    assert issues[0].limit == "finite"


@pytest.mark.parametrize("literal", [HUGE_INT, HUGER_INT, "0x" + "f" * 900, "1:" * 300 + "1"])
def test_yaml_huge_integer_names_the_path(literal: str) -> None:
    # decimal, past int()'s limit, hexadecimal and sexagesimal (YAML 1.1) integers
    issues = _issues(yaml_with_first_x(literal), "yaml")
    assert [(i.index, i.field) for i in issues] == [(0, "position")]
    assert "keyframes[0].position[0]" in issues[0].message
    assert "beyond the float64 range" in issues[0].message


def test_yaml_integer_of_309_digits_overflows_float_and_is_named() -> None:
    # short enough to be read as an int, too large for a float: OverflowError, not a 500
    issues = _issues(yaml_with_first_x("9" * 320), "yaml")
    assert "keyframes[0].position[0]" in issues[0].message
    assert "bits is beyond the float64 range" in issues[0].message


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity", "1e400"])
def test_json_non_finite_number_names_the_json_path(literal: str) -> None:
    issues = _issues(json_with_first_x(literal), "json")
    assert "keyframes[0].position[0]" in issues[0].message
    assert issues[0].limit == "finite"


def test_json_huge_time_names_t() -> None:
    text = json_with_first_x("0").replace('"t": 0,', f'"t": {HUGE_INT},')
    issues = _issues(text, "json")
    assert (0, "t") in {(i.index, i.field) for i in issues}
    assert any("keyframes[0].t" in i.message for i in issues)


def test_csv_huge_integer_names_row_line_and_column() -> None:
    text = HEADER + "0,0,0,1.5,1,0,0,0\n" + f"1,0,{HUGE_INT},1.5,1,0,0,0\n"
    issues = _issues(text, "csv")
    assert [(i.index, i.field) for i in issues] == [(1, "y")]
    assert "line 3, column 3" in issues[0].message
    assert "4000-character number" in issues[0].message
    assert len(issues[0].message) < 200


def test_csv_infinite_cell_named_and_neighbouring_time_order_still_checked() -> None:
    text = HEADER + "0,0,0,1.5,1,0,0,0\n2,inf,0,1.5,1,0,0,0\n1,0,0,1.5,1,0,0,0\n"
    got = {(i.index, i.field) for i in _issues(text, "csv")}
    assert (1, "x") in got  # the cell
    assert (2, "t") in got  # row 1's time is a number: going back from it is still caught


# ---------------------------------------------------------------------- CSV columns, rows
def test_csv_twenty_thousand_duplicated_columns_refused_by_the_column_cap() -> None:
    issues = _issues(wide_csv(20_000), "csv")
    assert len(issues) == 1
    assert "20008 columns" in issues[0].message
    assert issues[0].limit == f"<= {MAX_CSV_COLUMNS} columns"


def test_csv_repeated_and_unknown_columns_one_issue_each() -> None:
    text = HEADER.strip() + ",x,x,foo,bar\n0,0,0,1.5,1,0,0,0,0,0,0,0\n"
    issues = _issues(text, "csv")
    messages = [i.message for i in issues]
    assert len(issues) == 2
    assert any("repeated columns: 'x' x3" in m for m in messages)
    assert any("unknown columns: 'foo', 'bar'" in m for m in messages)


def test_csv_more_rows_than_the_keyframe_cap_refused() -> None:
    text = HEADER + "".join(f"{k},0,0,1.5,1,0,0,0\n" for k in range(MAX_KEYFRAMES + 1))
    issues = _issues(text, "csv")
    assert len(issues) == 1
    assert f"{MAX_KEYFRAMES + 1} data rows" in issues[0].message


def test_json_more_keyframes_than_the_cap_refused() -> None:
    doc = {"keyframes": [{}] * (MAX_KEYFRAMES + 1)}
    issues = _issues(json.dumps(doc), "json")
    assert len(issues) == 1 and issues[0].limit == f"<= {MAX_KEYFRAMES} keyframes"


# ---------------------------------------------------------------------- unknown keys
@pytest.mark.parametrize("fmt", ["json", "yaml"])
def test_many_unknown_keys_are_one_issue_with_and_n_more(fmt: str) -> None:
    n = 150_000 if fmt == "json" else 5_000  # PyYAML is slow; the shape is the same
    doc: dict[str, object] = {f"key{k}": 1 for k in range(n)}
    doc["keyframes"] = [
        {"t": 0, "position": [0, 0, 1.5], "quat_wxyz": [1, 0, 0, 0]},
        {"t": 1, "position": [0, 0, 1.5], "quat_wxyz": [1, 0, 0, 0], "colour": "red"},
    ]
    issues = _issues(json.dumps(doc), fmt)  # JSON is YAML too
    unknown = [i for i in issues if i.field == "keys"]
    assert len(issues) == 2 and len(unknown) == 2
    doc_level = next(i for i in unknown if i.index is None)
    assert doc_level.message.startswith("the document: unknown keys: 'key0', 'key1'")
    assert f"and {n - 10} more" in doc_level.message
    assert len(doc_level.message) < 400
    assert "'colour'" in next(i for i in unknown if i.index == 1).message


@pytest.mark.parametrize(
    ("fmt", "text"),
    [
        ("json", "[" * 100_000 + "]" * 100_000),
        ("yaml", "a:\n" + "".join(" " * (i + 1) + "a:\n" for i in range(3000))),
    ],
    ids=["json", "yaml-block"],
)
def test_deep_nesting_is_one_file_issue(fmt: str, text: str) -> None:
    issues = _issues(text, fmt)
    assert len(issues) == 1 and issues[0].index is None
    assert "nested too deeply" in issues[0].message or "nesting depth" in issues[0].message
