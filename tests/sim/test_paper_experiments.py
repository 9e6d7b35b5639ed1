"""Acceptance by experiment (slow tier): the paper's five flights on the simulated VoliroX.

Default noise, rotor and servo dynamics; nominal and the robustness case (coaxial interference,
+5 % mass, 1 cm CoM error). Bounds: the paper's hardware result (max position error < 5 cm,
max attitude error < 4 deg) and the issue's RMS bounds (< 1 cm, < 1 deg). Results are tabled in
docs/paper-reproduction.md by `python -m voliro_sim.commands.paper_table`.
"""

from __future__ import annotations

import pytest
from voliro_core.model import VehicleModel
from voliro_sim.commands.paper_table import (
    ATT_MAX_DEG,
    ATT_RMS_DEG,
    CASES,
    EXPERIMENTS,
    POS_MAX_M,
    POS_RMS_M,
    run_experiment,
)

MODEL = VehicleModel.default()

# Combinations that do not meet a bound, with what the table shows (reported, not hidden).
KNOWN_SHORTFALLS: dict[tuple[str, str], str] = {}


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_paper_experiment_tracks_within_the_paper_and_rms_bounds(
    experiment: str, case: object, request: pytest.FixtureRequest
) -> None:
    name = case.name  # type: ignore[attr-defined]
    reason = KNOWN_SHORTFALLS.get((experiment, name))
    if reason is not None:
        request.applymarker(pytest.mark.xfail(reason=reason, strict=False))
    result = run_experiment(MODEL, experiment, case)  # type: ignore[arg-type]
    assert result.ok, (result.crashed, result.failure, result.geofence_violation)
    m = result.metrics
    assert m["pos_err_max_m"] < POS_MAX_M, m
    assert m["att_err_max_deg"] < ATT_MAX_DEG, m
    assert m["pos_err_rms_m"] < POS_RMS_M, m
    assert m["att_err_rms_deg"] < ATT_RMS_DEG, m
