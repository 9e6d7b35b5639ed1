"""The committed MAVLink dialect module against a fresh generation from its XML.

voliro.py is mavgen's output for voliro.xml (2 MB, committed so nothing is generated at
install time): regenerated into a temporary directory with the pinned pymavlink and ruff, it
must be byte for byte the committed module, so an edited XML or a pymavlink upgrade cannot
leave a stale dialect behind.
"""

from __future__ import annotations

from pathlib import Path

from voliro_core.mavlink.dialect import generate

REGENERATE = "uv run python -m voliro_core.mavlink.dialect.generate"
CONTEXT_LINES = 3


def test_dialect_regenerated_from_xml_equals_committed_module(tmp_path: Path) -> None:
    generate.main(["--output-dir", str(tmp_path)])
    committed = (generate.HERE / generate.MODULE_NAME).read_text().splitlines()
    fresh = (tmp_path / generate.MODULE_NAME).read_text().splitlines()
    if fresh == committed:
        return
    # The first difference only: the whole diff of a 2 MB module says nothing more.
    first = next(
        (i for i, (a, b) in enumerate(zip(committed, fresh, strict=False)) if a != b),
        min(len(committed), len(fresh)),
    )
    lo, hi = max(first - CONTEXT_LINES, 0), first + CONTEXT_LINES + 1
    was, now = "\n".join(committed[lo:hi]), "\n".join(fresh[lo:hi])
    raise AssertionError(
        f"core/voliro_core/mavlink/dialect/voliro.py is stale: run `{REGENERATE}` and commit "
        f"the result\nfirst difference at line {first + 1} ({len(committed)} lines committed, "
        f"{len(fresh)} regenerated)\ncommitted:\n{was}\nregenerated:\n{now}"
    )
