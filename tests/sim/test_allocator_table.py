"""The allocator comparison table in docs/paper-reproduction.md is what the tool writes from
its committed flight records (docs/data/allocator-table.jsonl), and (slow tier) a record is
what flying its case again gives."""

from __future__ import annotations

import math

import pytest
from voliro_core.model import VehicleModel
from voliro_sim.commands import allocator_table as at
from voliro_sim.commands.paper_table import CASES

DOC = at.DEFAULT_OUTPUT.read_text(encoding="utf-8")
RECORDS = at.load_results(at.DEFAULT_RESULTS)


def _docs_block() -> str:
    return DOC.split(at.BEGIN, 1)[1].split(at.END, 1)[0].strip("\n")


def test_docs_table_is_the_tools_rendering_of_the_committed_records() -> None:
    allocs = list(dict.fromkeys(k[2] for k in RECORDS))
    seeds = sorted({k[3] for k in RECORDS})
    text = at.table(RECORDS, allocs, at.TRAJECTORIES, [c.name for c in CASES], seeds)
    assert _docs_block() == f"{text}\n\n{at.caption(seeds)}"


def test_records_cover_every_trajectory_case_and_allocator_for_seed_0() -> None:
    for traj in at.TRAJECTORIES:
        for case in CASES:
            for alloc in ("paper", "lookahead"):
                assert (traj, case.name, alloc, 0) in RECORDS, (traj, case.name, alloc)


@pytest.mark.slow
def test_one_record_is_what_flying_its_case_again_gives() -> None:
    key = ("stress-sweep-arm-axis", "nominal", "lookahead", 0)
    want = RECORDS[key]
    case = next(c for c in CASES if c.name == key[1])
    got = at.fly_one(VehicleModel.default(), key[0], case, key[2], key[3])
    for k in ("pos_err_max_m", "pos_err_rms_m", "att_err_max_deg", "att_err_rms_deg",
              "eta_P_mean", "eta_f_mean"):
        assert math.isclose(got[k], want[k], rel_tol=1e-9), (k, got[k], want[k])
    assert got["paper_bounds"] == want["paper_bounds"] and got["rms_bounds"] == want["rms_bounds"]
