"""The Pareto plot of a tuning's results directory, for docs/campaigns.md:
`uv run python docs/examples/plot_tuning.py campaigns/tuning docs/campaigns-tuning.svg`.

Every trial's two objective values (feasible trials filled, infeasible hollow), the Pareto
front joined, the knee (best.params) marked; read from the directory's tuning.json.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("svg")
import matplotlib.pyplot as plt


def _axis(name: str) -> tuple[float, str]:
    """Scale and unit of an objective's axis (metres shown in cm)."""
    return (100.0, "cm") if name.endswith("_m") else (1.0, name.rsplit("_", 1)[-1])


def plot(results: Path, out: Path) -> None:
    manifest = json.loads((results / "tuning.json").read_text())
    x_name, y_name = manifest["objectives"]
    trials = [t for t in manifest["trials"] if t["values"] is not None]
    front = sorted((t for t in trials if t["number"] in manifest["pareto"]),
                   key=lambda t: t["values"][0])
    (sx, ux), (sy, uy) = _axis(x_name), _axis(y_name)
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    ok = [t for t in trials if t["flights_not_ok"] == 0]
    bad = [t for t in trials if t["flights_not_ok"] > 0]
    ax.scatter([t["values"][0] * sx for t in ok], [t["values"][1] * sy for t in ok],
               color="tab:blue", label="trial (every flight ok)")
    if bad:
        ax.scatter([t["values"][0] * sx for t in bad], [t["values"][1] * sy for t in bad],
                   facecolors="none", edgecolors="tab:red", label="trial with a failed flight")
    ax.plot([t["values"][0] * sx for t in front], [t["values"][1] * sy for t in front],
            color="tab:orange", label="Pareto front")
    best = next((t for t in trials if t["number"] == manifest["best"]), None)
    if best is not None:
        ax.scatter([best["values"][0] * sx], [best["values"][1] * sy], marker="*", s=200,
                   color="tab:green", label=f"best.params (trial {best['number']})", zorder=3)
    ax.set_xlabel(f"{x_name}, mean over the flights ({ux})")
    ax.set_ylabel(f"{y_name}, mean over the flights ({uy})")
    ax.set_title(manifest["name"])
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(out, metadata={"Date": None})  # no date: the same results, the same file


if __name__ == "__main__":
    plot(Path(sys.argv[1]), Path(sys.argv[2]))
