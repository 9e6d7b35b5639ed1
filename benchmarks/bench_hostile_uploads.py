"""How fast hostile trajectory files are refused (voliro_core.trajectory.parse_trajectory).

Prints one JSON object per line: the time to refuse each attack and the size of the 422 body
the API would send for it (`issues_body`), against a baseline measured in the same run: the
parse of a valid file of the same format (the refusal should cost no more than reading an
honest file). The attacks (tests/_support/hostile_files.py) once cost: the 1.4 KB YAML alias
bomb 5 min 40 s with the GIL held, 20,000 duplicated CSV columns 83 s, 150,000 unknown keys a
23.7 MB 422 body.

Run: `uv run python benchmarks/bench_hostile_uploads.py`.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

from voliro_core.trajectory import TrajectoryError, parse_trajectory
from voliro_gcs.api.routes.trajectories import issues_body
from voliro_gcs.trajectories import TrajectoryInvalidError

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _support.hostile_files import (
    CSV_HEADER,
    HUGE_INT,
    alias_bomb,
    keyframes_yaml,
    many_keys_json,
    wide_csv,
)

REPEATS = 5


def best_ms(fn: Callable[[], object]) -> float:
    best = float("inf")
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        fn()
        best = min(best, (time.perf_counter() - t0) * 1e3)
    return best


def refusal(text: str, fmt: str) -> Callable[[], TrajectoryError]:
    def run() -> TrajectoryError:
        try:
            parse_trajectory(text, fmt)  # type: ignore[arg-type]
        except TrajectoryError as e:
            return e
        raise AssertionError(f"the hostile {fmt} file was accepted")

    return run


def honest_text(fmt: str, size_bytes: int) -> str:
    """A valid hover trajectory in ``fmt`` of about ``size_bytes`` (at least 20 keyframes)."""
    n = max(20, size_bytes // 60)
    if fmt == "yaml":
        return keyframes_yaml(n)
    if fmt == "json":
        kfs = [{"t": k * 0.5, "position": [0, 0, 1.5], "quat_wxyz": [1, 0, 0, 0]} for k in range(n)]
        return json.dumps({"keyframes": kfs})
    return CSV_HEADER + "\n" + "".join(f"{k * 0.5},0,0,1.5,1,0,0,0\n" for k in range(n))


def main() -> None:
    attacks = [
        ("yaml_alias_bomb", "yaml", alias_bomb()),
        ("csv_20000_duplicated_columns", "csv", wide_csv(20_000)),
        ("json_150000_unknown_keys", "json", many_keys_json(150_000)),
        (
            "csv_4000_digit_number",
            "csv",
            f"{CSV_HEADER}\n0,0,0,1.5,1,0,0,0\n1,{HUGE_INT},0,1,1,0,0,0\n",
        ),
    ]
    for name, fmt, text in attacks:
        run = refusal(text, fmt)
        refused_ms = best_ms(run)
        err = run()
        body = json.dumps(issues_body(TrajectoryInvalidError(f"x: {err}", err.issues)))
        valid = honest_text(fmt, len(text))
        baseline_ms = best_ms(lambda v=valid, f=fmt: parse_trajectory(v, f))  # type: ignore[misc]
        print(
            json.dumps(
                {
                    "bench": "hostile_upload",
                    "case": name,
                    "file_bytes": len(text.encode()),
                    "refused_ms": round(refused_ms, 3),
                    "body_bytes": len(body),
                    "issues": len(err.issues),
                    "baseline": f"parse of a valid hover {fmt} file of {len(valid)} bytes",
                    "baseline_ms": round(baseline_ms, 3),
                }
            )
        )


if __name__ == "__main__":
    main()
