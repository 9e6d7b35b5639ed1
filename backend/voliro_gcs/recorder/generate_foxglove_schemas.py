"""Regenerate ``foxglove_schemas.json`` from the official ``@foxglove/schemas`` npm package.

Foxglove and Lichtblick recognise well-known schemas by name and read messages by their own
definitions, so the JSON Schemas we register for ``foxglove.*`` channels are taken verbatim
from the package the frontend installs (``frontend/node_modules``, read with node), never
written by hand. Run ``python -m voliro_gcs.recorder.generate_foxglove_schemas`` after
upgrading @foxglove/schemas; tests/backend/test_recorder_foxglove.py checks the committed file
is what this produces.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUTPUT_NAME = "foxglove_schemas.json"
PACKAGE = HERE.parents[2] / "frontend" / "node_modules" / "@foxglove" / "schemas"
# The well-known schemas the recorder uses (recorder.schemas.TOPIC_SCHEMAS).
NAMES = ("foxglove.FrameTransforms", "foxglove.PoseInFrame", "foxglove.Log")


def official_schemas(package: Path = PACKAGE) -> tuple[str, dict[str, object]]:
    """The package's version and its JSON Schemas by title (needs node)."""
    node = shutil.which("node")
    if node is None or not (package / "package.json").is_file():
        raise FileNotFoundError(
            f"node and {package} are needed: run `make setup` (npm ci in frontend/)"
        )
    script = (
        f"const s = require({json.dumps(str(package / 'jsonschema'))});"
        "const out = {}; for (const v of Object.values(s)) out[v.title] = v;"
        "process.stdout.write(JSON.stringify(out));"
    )
    out = subprocess.run([node, "-e", script], capture_output=True, text=True, check=True)
    version = str(json.loads((package / "package.json").read_text())["version"])
    result: dict[str, object] = json.loads(out.stdout)
    return version, result


def generate(out_dir: Path = HERE, package: Path = PACKAGE) -> Path:
    version, official = official_schemas(package)
    document = {
        "generated_by": "voliro_gcs.recorder.generate_foxglove_schemas; do not edit",
        "source": f"@foxglove/schemas {version}",
        "schemas": {name: official[name] for name in NAMES},
    }
    path = out_dir / OUTPUT_NAME
    path.write_text(json.dumps(document, indent=2, ensure_ascii=False) + "\n")
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out-dir", type=Path, default=HERE)
    args = parser.parse_args()
    print(generate(args.out_dir))


if __name__ == "__main__":
    main()
