"""Suite-wide checks: every suite must collect tests, so a broken import cannot pass silently."""

from __future__ import annotations

from pathlib import Path

import pytest

SUITES = ("core", "sim", "backend", "e2e", "deploy")
TESTS_DIR = Path(__file__).resolve().parent


def pytest_collection_finish(session: pytest.Session) -> None:
    # Only when the whole tests/ tree is run (make test), demand tests in every suite.
    args = [Path(a.split("::")[0]).resolve() for a in session.config.args]
    if args != [TESTS_DIR]:
        return
    if session.config.option.markexpr or session.config.option.keyword:
        return  # a selection (make test-fast: no browser tests) may leave a suite empty
    counts = {s: 0 for s in SUITES}
    for item in session.items:
        rel = Path(str(item.path)).resolve().relative_to(TESTS_DIR)
        if rel.parts and rel.parts[0] in counts:
            counts[rel.parts[0]] += 1
    empty = [s for s, n in counts.items() if n == 0]
    if empty:
        raise pytest.UsageError(
            f"no tests collected in suite(s): {', '.join('tests/' + s for s in empty)}"
        )
