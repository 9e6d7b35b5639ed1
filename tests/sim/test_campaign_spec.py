"""Campaign specs: validation errors name the key path, flights enumerate and sample
deterministically per (spec content, index), the Pareto front. No flights are flown here."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from voliro_core.analysis.pareto import pareto_front
from voliro_sim.campaign import SpecError, flight_count, flight_inputs, load_spec, parse_spec
from voliro_sim.cli import main

BASE: dict[str, Any] = {"name": "t", "trajectories": ["hover"]}


def _spec(tmp_path: Path, **extra: Any) -> Any:
    return parse_spec({**BASE, **extra}, tmp_path)


def _error(tmp_path: Path, **extra: Any) -> str:
    with pytest.raises(SpecError) as info:
        _spec(tmp_path, **extra)
    return str(info.value)


def test_campaign_spec_negative_std_names_the_key_path(tmp_path: Path) -> None:
    msg = _error(tmp_path, flights={"model_errors": {"mass": {"normal": {"mean": 0, "std": -1}}}})
    assert "flights.model_errors.mass.normal.std:" in msg


def test_campaign_spec_input_the_simulator_cannot_vary_is_refused_by_name(
        tmp_path: Path) -> None:
    msg = _error(tmp_path, flights={"model_errors": {"propeller_damage": 0.1}})
    assert "flights.model_errors.propeller_damage:" in msg
    msg = _error(tmp_path, flights={"disturbances": {"turbulence_intensity": 0.1}})
    assert "flights.disturbances.turbulence_intensity:" in msg


def test_campaign_spec_unknown_parameter_and_out_of_range_grid_are_refused(
        tmp_path: Path) -> None:
    msg = _error(tmp_path, flights={"params": {"VX_NOPE": 1.0}})
    assert "flights.params.VX_NOPE: the flight software has no parameter" in msg
    msg = _error(tmp_path, flights={"params": {"VX_PHIT": {"grid": [10, 120]}}})
    assert "flights.params.VX_PHIT: must stay within [0, 90]" in msg


def test_campaign_spec_unbounded_normal_scale_and_two_kinds_are_refused(tmp_path: Path) -> None:
    msg = _error(tmp_path, flights={"model_errors": {"inertia_scale": {
        "normal": {"mean": 1.0, "std": 0.1}}}})
    assert "flights.model_errors.inertia_scale:" in msg and "min/max" in msg
    msg = _error(tmp_path, flights={"model_errors": {"mass": {"grid": [0.0], "uniform": [0, 1]}}})
    assert "flights.model_errors.mass:" in msg and "exactly one" in msg


def test_campaign_spec_unknown_trajectory_and_objective_name_their_keys(tmp_path: Path) -> None:
    assert "trajectories.0:" in _error(tmp_path, trajectories=["no-such-trajectory"])
    assert "objectives:" in _error(tmp_path, objectives=["speed"])


def test_campaign_cli_bad_spec_exits_2_naming_the_key(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("name: x\ntrajectories: [hover]\nsamples: 0\n")
    assert main(["campaign", str(path)]) == 2
    assert "samples:" in capsys.readouterr().err


def test_campaign_flights_are_the_grid_times_the_samples(tmp_path: Path) -> None:
    loaded = _spec(tmp_path, trajectories=["hover", "paper-flip"], samples=3, seeds=[1, 2],
                   flights={"params": {"VX_KR": {"grid": [150, 200, 250]}},
                            "model_errors": {"mass": {"uniform": [-0.05, 0.05]}}})
    assert flight_count(loaded) == 2 * 2 * 3 * 3
    points = {(f.trajectory, f.seed, f.values["VX_KR"])
              for f in (flight_inputs(loaded, i) for i in range(flight_count(loaded)))}
    assert len(points) == 2 * 2 * 3  # every grid point, each with 3 samples
    with pytest.raises(IndexError):
        flight_inputs(loaded, flight_count(loaded))


def test_campaign_flight_inputs_depend_on_spec_content_and_index_only(tmp_path: Path) -> None:
    flights = {"model_errors": {"mass": {"normal": {"mean": 0, "std": 0.03},
                                         "min": -0.1, "max": 0.1},
                                "com_x_m": {"uniform": [-0.01, 0.01]}}}
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    for d in ("a", "b"):
        (tmp_path / d / "spec.yaml").write_text(
            "name: d\ntrajectories: [hover]\nsamples: 5\nflights:\n  model_errors:\n"
            "    mass: {normal: {mean: 0, std: 0.03}, min: -0.1, max: 0.1}\n"
            "    com_x_m: {uniform: [-0.01, 0.01]}\n")
    a, b = load_spec(tmp_path / "a" / "spec.yaml"), load_spec(tmp_path / "b" / "spec.yaml")
    assert a.hash == b.hash
    assert [flight_inputs(a, i) for i in range(5)] == [flight_inputs(b, i) for i in range(5)]
    draws = [flight_inputs(a, i).values["mass"] for i in range(5)]
    assert len(set(draws)) == 5 and all(-0.1 <= d <= 0.1 for d in draws)
    other = _spec(tmp_path, name="d", samples=5, seed=1, flights=flights)
    assert other.hash != a.hash
    assert flight_inputs(other, 0).values["mass"] != flight_inputs(a, 0).values["mass"]


def test_campaign_hash_follows_a_trajectory_files_content(tmp_path: Path) -> None:
    traj = tmp_path / "t.csv"
    traj.write_text("t,x,y,z,qw,qx,qy,qz\n0,0,0,1.5,1,0,0,0\n1,0,0,1.5,1,0,0,0\n")
    first = _spec(tmp_path, trajectories=["t.csv"]).hash
    traj.write_text("t,x,y,z,qw,qx,qy,qz\n0,0,0,1.5,1,0,0,0\n2,0,0,1.5,1,0,0,0\n")
    assert _spec(tmp_path, trajectories=["t.csv"]).hash != first


def test_pareto_front_keeps_the_non_dominated_points() -> None:
    pts = [(0, 1.0, 5.0), (1, 2.0, 3.0), (2, 2.5, 4.0), (3, 3.0, 1.0), (4, float("nan"), 0.0)]
    assert [i for i, _, _ in pareto_front(pts, ("min", "min"))] == [0, 1, 3]
    assert [i for i, _, _ in pareto_front(pts, ("min", "max"))] == [0]
