"""`make mutation` is configured to mutate the math core (not run here: it takes minutes).

Checks the root pyproject's [tool.mutmut] against the tree and mutmut's own mutation generator:
every configured module exists and gets mutants, every test path exists, and numba kernels get
none (mutmut 3 skips decorated functions, which scripts/mutation.py relies on to keep the JIT
on, docs/mutation.md)."""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CONFIG = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["mutmut"]
# scripts/mutation.py stages the packages at the top level of .mutation/.
PACKAGE_DIRS = {"voliro_core": ROOT / "core", "voliro_sim": ROOT / "sim"}
CORE_AREAS = ("voliro_core/model/", "voliro_core/allocation/", "voliro_sim/control/",
              "voliro_sim/flight/", "voliro_sim/physics/")


def _source(staged: str) -> Path:
    package = staged.split("/", 1)[0]
    return PACKAGE_DIRS[package] / staged


def _mutations(path: Path):  # type: ignore[no-untyped-def]
    mutation = pytest.importorskip("mutmut.mutation.file_mutation")
    _module, mutations, _classes, _functions = mutation.create_mutations(
        str(path), path.read_text(encoding="utf-8"))
    return mutations


def test_mutation_config_names_the_math_core_and_existing_tests() -> None:
    assert sorted(CONFIG["source_paths"]) == sorted(PACKAGE_DIRS)
    for area in CORE_AREAS:
        assert any(p.startswith(area) for p in CONFIG["only_mutate"]), area
    for staged in CONFIG["only_mutate"]:
        assert _source(staged).is_file(), staged
    for test_path in CONFIG["pytest_add_cli_args_test_selection"]:
        assert (ROOT / test_path).is_file(), test_path
        assert not test_path.startswith("tests/e2e"), "no browser tests per mutant"


@pytest.mark.parametrize("staged", CONFIG["only_mutate"])
def test_mutmut_generates_mutants_for_each_configured_module(staged: str) -> None:
    assert len(_mutations(_source(staged))) > 0


def test_mutmut_leaves_numba_kernels_unmutated() -> None:
    """A file of @nb.njit kernels: no mutation lies inside a jitted function."""
    path = ROOT / "sim/voliro_sim/physics/step.py"
    tree = ast.parse(path.read_text(encoding="utf-8"))
    jitted = [(f.lineno, f.end_lineno or f.lineno) for f in ast.walk(tree)
              if isinstance(f, ast.FunctionDef) and f.decorator_list]
    assert jitted
    for m in _mutations(path):
        fn = m.contained_by_top_level_function
        assert fn is None or not fn.decorators, fn.name.value
