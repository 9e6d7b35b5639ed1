"""Write the ground station's bundled parameter metadata (PX4's parameters.json format) from
the simulator's parameter definitions, for vehicles that offer no component metadata.

    uv run python backend/tools/generate_param_metadata.py

The file is ``backend/voliro_gcs/params/px4_parameters.json``; tests/backend/
test_param_metadata.py fails when it is stale. The ground station itself never imports the
simulator: only this script does.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from voliro_core.model import VehicleModel
from voliro_sim.flight import ParameterStore
from voliro_sim.mavlink.component_metadata import parameter_metadata

OUTPUT = Path(__file__).resolve().parents[1] / "voliro_gcs" / "params" / "px4_parameters.json"


def bundled_text() -> str:
    """The bundled file's text for the default VoliroX vehicle."""
    doc = parameter_metadata(ParameterStore(VehicleModel.default()).specs())
    return json.dumps(doc, sort_keys=True, indent=1) + "\n"


def main() -> int:
    OUTPUT.write_text(bundled_text())
    print(f"wrote {OUTPUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
