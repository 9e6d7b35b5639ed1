"""A small real campaign for the tests: `voliro-sim campaign` in a subprocess over a 1 s hover."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

CAMPAIGN_TIMEOUT_S = 300.0
# A 1 s hover at 1.5 m: the trajectory the small specs name as `short.csv`.
SHORT_CSV = "t,x,y,z,qw,qx,qy,qz\n0,0,0,1.5,1,0,0,0\n1,0,0,1.5,1,0,0,0\n"


def run_campaign(folder: Path, spec_yaml: str) -> Path:
    """Write short.csv and spec.yaml into ``folder``, run the campaign on one worker into
    ``folder/results`` and return that directory."""
    (folder / "short.csv").write_text(SHORT_CSV)
    (folder / "spec.yaml").write_text(spec_yaml)
    out = folder / "results"
    proc = subprocess.run(
        [sys.executable, "-m", "voliro_sim.cli", "campaign", str(folder / "spec.yaml"),
         "--workers", "1", "--out", str(out)],
        capture_output=True, text=True, timeout=CAMPAIGN_TIMEOUT_S, check=False)
    assert proc.returncode == 0, proc.stderr
    return out
