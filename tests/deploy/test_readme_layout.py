"""The README's Layout tree names exactly the repository's top-level folders and files."""

from __future__ import annotations

import shutil
import subprocess

import pytest
from deploy_checks import REPO

README = REPO / "README.md"


def layout_entries(text: str) -> set[str]:
    """First word of each unindented line of the code block under `## Layout`."""
    section = text.split("\n## Layout\n", 1)[1]
    block = section.split("```", 2)[1]
    return {line.split()[0].rstrip("/") for line in block.splitlines() if line[:1].strip()}


@pytest.mark.skipif(shutil.which("git") is None, reason="git is not on PATH")
def test_readme_layout_matches_tracked_top_level() -> None:
    result = subprocess.run(
        ["git", "ls-files"], cwd=REPO, capture_output=True, text=True, timeout=60
    )
    if result.returncode != 0:
        pytest.skip(f"not a git work tree: {result.stderr.strip()}")
    tracked = {path.split("/", 1)[0] for path in result.stdout.splitlines()}
    # Dotfiles (CI, ignore files) and the README itself are not part of the tree it draws.
    expected = {name for name in tracked if not name.startswith(".")} - {"README.md"}
    assert layout_entries(README.read_text(encoding="utf-8")) == expected
