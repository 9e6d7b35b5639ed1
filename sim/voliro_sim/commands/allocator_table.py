"""Compare allocators on every built-in and stress trajectory (docs/paper-reproduction.md).

Flies the paper's five experiments and the stress set (``voliro_core.trajectory.stress``)
headless in lockstep, nominal and in the robustness case (``paper_table.CASES``), for each seed
and each allocator given, and writes one row per trajectory and case with the allocators side
by side: worst over the seeds of max/RMS position (cm) and attitude (deg) error, mean eta_P and
eta_f, and whether every seed met the paper's bounds (max < 5 cm, < 4 deg) and the RMS bounds
(< 1 cm, < 1 deg).

Every flight's result is appended to a JSON-lines file (``--results``, committed next to the
docs) as it finishes; flights already there are not flown again, so runs can be split over
processes or resumed, and ``--render-only`` rewrites the table from that file alone.

    uv run python -m voliro_sim.commands.allocator_table --allocators paper,lookahead \
        --seeds 0,1,2 [--trajectories ...] [--cases nominal,robustness] [--render-only]

Allocators by VX_ALLOC name (``flight.allocator_choice``): ``paper`` is the flight software's
default (the paper's ``SingularityHandlingAllocator`` on the compiled path, as ``paper_table``),
``lookahead`` the ``LookAheadAllocator`` on the plain path with the trajectory's preview,
``qp`` the constrained QP allocation.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from voliro_core.model import VehicleModel
from voliro_core.trajectory import STRESS_TRAJECTORIES, builtin_trajectory

from voliro_sim.commands.paper_table import (
    ATT_MAX_DEG,
    ATT_RMS_DEG,
    CASES,
    EXPERIMENTS,
    POS_MAX_M,
    POS_RMS_M,
    Case,
    within_bounds,
    write_table,
)
from voliro_sim.flight.allocator_choice import ALLOCATOR_CHOICES, allocator_kind
from voliro_sim.flight.headless import fly_trajectory

ALLOCATORS: tuple[str, ...] = tuple(c.name for c in ALLOCATOR_CHOICES.values())
TRAJECTORIES: tuple[str, ...] = EXPERIMENTS + STRESS_TRAJECTORIES
SEEDS: tuple[int, ...] = (0, 1, 2)
BEGIN = "<!-- allocator-table:begin -->"
END = "<!-- allocator-table:end -->"
DOCS = Path(__file__).resolve().parents[3] / "docs"
DEFAULT_OUTPUT = DOCS / "paper-reproduction.md"
DEFAULT_RESULTS = DOCS / "data" / "allocator-table.jsonl"
_METRICS = ("pos_err_max_m", "pos_err_rms_m", "att_err_max_deg", "att_err_rms_deg",
            "eta_P_mean", "eta_f_mean")


def fly_one(model: VehicleModel, trajectory: str, case: Case, allocator: str,
            seed: int) -> dict[str, Any]:
    """One flight as a result record (the key fields, the metrics, ok, the bounds met)."""
    r = fly_trajectory(model, builtin_trajectory(trajectory), case.config, seed=seed,
                       allocator=allocator_kind(allocator))
    ok = within_bounds(r)
    return {
        "trajectory": trajectory, "case": case.name, "allocator": allocator, "seed": seed,
        "ok": r.ok, "why": None if r.ok else ("crashed" if r.crashed else
                                              (r.failure or "left the geofence")),
        **{k: r.metrics[k] for k in _METRICS},
        "paper_bounds": ok["max"], "rms_bounds": ok["rms"],
    }


def _key(rec: dict[str, Any]) -> tuple[str, str, str, int]:
    return rec["trajectory"], rec["case"], rec["allocator"], int(rec["seed"])


def load_results(path: Path) -> dict[tuple[str, str, str, int], dict[str, Any]]:
    """The records of ``path`` by (trajectory, case, allocator, seed); the last one wins."""
    if not path.exists():
        return {}
    out = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.strip():
            rec = json.loads(line)
            out[_key(rec)] = rec
    return out


def _cell(recs: list[dict[str, Any]]) -> list[str]:
    """pos max, pos rms, att max, att rms, eta_P, eta_f, bounds for one allocator's seeds."""
    if not recs:
        return ["", "", "", "", "", "", "not flown"]
    failed = [r for r in recs if not r["ok"]]
    if failed:
        return [failed[0]["why"], "", "", "", "", "", f"no ({len(recs)})"]

    def worst(k: str) -> float:
        return max(float(r[k]) for r in recs)

    def mean(k: str) -> float:
        vals = [float(r[k]) for r in recs if r[k] is not None and math.isfinite(float(r[k]))]
        return sum(vals) / len(vals) if vals else math.nan

    passed = all(r["paper_bounds"] and r["rms_bounds"] for r in recs)
    only_max = all(r["paper_bounds"] for r in recs)
    verdict = "yes" if passed else ("max only" if only_max else "no")
    verdict += f" ({len(recs)})"
    return [f"{100 * worst('pos_err_max_m'):.2f}", f"{100 * worst('pos_err_rms_m'):.2f}",
            f"{worst('att_err_max_deg'):.2f}", f"{worst('att_err_rms_deg'):.2f}",
            f"{mean('eta_P_mean'):.3f}", f"{mean('eta_f_mean'):.3f}", verdict]


def table(results: dict[tuple[str, str, str, int], dict[str, Any]], allocators: Iterable[str],
          trajectories: Iterable[str], cases: Iterable[str], seeds: Iterable[int]) -> str:
    """The markdown table: one row per trajectory and case, the allocators side by side."""
    allocs, seed_list = list(allocators), list(seeds)
    cols = ("pos max (cm)", "pos rms (cm)", "att max (deg)", "att rms (deg)", "eta_P", "eta_f",
            "bounds")
    head = ["trajectory", "case"] + [f"{a}: {c}" for a in allocs for c in cols]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for case in cases:
        for traj in trajectories:
            row = [traj, case]
            for a in allocs:
                recs = [results[k] for s in seed_list if (k := (traj, case, a, s)) in results]
                row += _cell(recs)
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def caption(seeds: Iterable[int]) -> str:
    return (f"Seeds {', '.join(str(s) for s in seeds)}, lockstep; errors the worst over the "
            f"seeds, eta the mean; bounds: yes = every seed max < {100 * POS_MAX_M:g} cm, "
            f"< {ATT_MAX_DEG:g} deg and RMS < {100 * POS_RMS_M:g} cm, < {ATT_RMS_DEG:g} deg; "
            "max only = the paper's max bounds but not the RMS ones; (n) = the seeds flown.")


def write(path: Path, text: str) -> None:
    """``text`` between this tool's markers of ``path`` (``paper_table.write_table``)."""
    write_table(path, text, BEGIN, END)


def _csv(text: str) -> list[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--allocators", default="paper,lookahead",
                        help=f"comma-separated, of {', '.join(ALLOCATORS)}")
    parser.add_argument("--seeds", default=",".join(str(s) for s in SEEDS))
    parser.add_argument("--trajectories", default=",".join(TRAJECTORIES))
    parser.add_argument("--cases", default=",".join(c.name for c in CASES))
    parser.add_argument("--results", type=Path, default=DEFAULT_RESULTS)
    parser.add_argument("--output", type=Path, default=DEFAULT_OUTPUT)
    parser.add_argument("--render-only", action="store_true",
                        help="write the table from --results without flying")
    args = parser.parse_args(argv)
    allocs, trajs = _csv(args.allocators), _csv(args.trajectories)
    seeds = [int(s) for s in _csv(args.seeds)]
    by_name = {c.name: c for c in CASES}
    unknown = ([a for a in allocs if a not in ALLOCATORS]
               + [c for c in _csv(args.cases) if c not in by_name])
    if unknown:
        parser.error(f"unknown allocator or case: {', '.join(unknown)}")
    cases = [by_name[c] for c in _csv(args.cases)]
    results = load_results(args.results)
    if not args.render_only:
        model = VehicleModel.default()
        args.results.parent.mkdir(parents=True, exist_ok=True)
        for case in cases:
            for traj in trajs:
                for a in allocs:
                    for seed in seeds:
                        if (traj, case.name, a, seed) in results:
                            continue
                        rec = fly_one(model, traj, case, a, seed)
                        results[_key(rec)] = rec
                        with args.results.open("a", encoding="utf-8") as f:
                            f.write(json.dumps(rec) + "\n")
                        print(json.dumps(rec), flush=True)
    text = table(results, allocs, trajs, [c.name for c in cases], seeds)
    write(args.output, f"{text}\n\n{caption(seeds)}")
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
