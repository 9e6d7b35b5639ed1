"""Regenerate the paper-reproduction table (docs/paper-reproduction.md).

Flies the paper's five experiments headless in lockstep, nominal and in the robustness case
(coaxial interference, +5 % mass, 1 cm CoM error), and writes the tracking results against the
paper's hardware bounds (max position error < 5 cm, max attitude error < 4 deg) and the issue's
RMS bounds (< 1 cm, < 1 deg) between the markers of the document.

    uv run python -m voliro_sim.commands.paper_table [--output docs/paper-reproduction.md]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

from voliro_core.model import VehicleModel
from voliro_core.trajectory import builtin_trajectory

from voliro_sim.flight.headless import FlightResult, fly_trajectory
from voliro_sim.physics import SimConfig

EXPERIMENTS = ("paper-translation", "paper-rotation", "paper-flip",
               "paper-singular-translation", "paper-cartwheel")
POS_MAX_M, ATT_MAX_DEG = 0.05, 4.0  # the paper's hardware result
POS_RMS_M, ATT_RMS_DEG = 0.01, 1.0  # the tighter bounds
BEGIN = "<!-- paper-table:begin -->"
END = "<!-- paper-table:end -->"
DEFAULT_OUTPUT = Path(__file__).resolve().parents[3] / "docs" / "paper-reproduction.md"


@dataclass(frozen=True)
class Case:
    name: str
    config: SimConfig


CASES = (Case("nominal", SimConfig()),
         Case("robustness", SimConfig().with_robustness_case()))


def within_bounds(result: FlightResult) -> dict[str, bool]:
    m = result.metrics
    flown = result.ok
    return {
        "max": flown and m["pos_err_max_m"] < POS_MAX_M and m["att_err_max_deg"] < ATT_MAX_DEG,
        "rms": flown and m["pos_err_rms_m"] < POS_RMS_M and m["att_err_rms_deg"] < ATT_RMS_DEG,
    }


def run_experiment(model: VehicleModel, name: str, case: Case, seed: int = 0) -> FlightResult:
    return fly_trajectory(model, builtin_trajectory(name), case.config, seed=seed)


def table(results: list[tuple[str, str, FlightResult]]) -> str:
    lines = [
        "| experiment | case | pos max (cm) | pos rms (cm) | att max (deg) | att rms (deg) "
        "| eta_P | eta_f | energy (kJ) | paper bounds | RMS bounds |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, case, r in results:
        m = r.metrics
        ok = within_bounds(r)
        if not r.ok:
            why = "crashed" if r.crashed else (r.failure or "left the geofence")
            lines.append(f"| {name} | {case} | {why} | | | | | | | no | no |")
            continue
        lines.append(
            f"| {name} | {case} | {100 * m['pos_err_max_m']:.2f} | {100 * m['pos_err_rms_m']:.2f}"
            f" | {m['att_err_max_deg']:.2f} | {m['att_err_rms_deg']:.2f} | {m['eta_P_mean']:.3f}"
            f" | {m['eta_f_mean']:.3f} | {m['energy_J'] / 1e3:.1f}"
            f" | {'yes' if ok['max'] else 'no'} | {'yes' if ok['rms'] else 'no'} |"
        )
    return "\n".join(lines)


def write_table(path: Path, text: str, begin: str = BEGIN, end: str = END) -> None:
    """``text`` between the markers ``begin`` and ``end`` of ``path`` (appended if absent)."""
    doc = path.read_text(encoding="utf-8") if path.exists() else f"{begin}\n{end}\n"
    if begin not in doc or end not in doc:
        doc = doc.rstrip("\n") + f"\n\n{begin}\n{end}\n"
    head, rest = doc.split(begin, 1)
    _, tail = rest.split(end, 1)
    path.write_text(f"{head}{begin}\n{text}\n{end}{tail}", encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=DEFAULT_OUTPUT)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    model = VehicleModel.default()
    results = []
    for case in CASES:
        for name in EXPERIMENTS:
            r = run_experiment(model, name, case, seed=args.seed)
            results.append((name, case.name, r))
            print(f"{name:28s} {case.name:11s} ok={r.ok} "
                  + " ".join(f"{k}={v:.4g}" for k, v in r.metrics.items()), flush=True)
    write_table(args.output, table(results))
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
