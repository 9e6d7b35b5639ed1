"""The import contracts of pyproject.toml ([tool.importlinter]) hold, and each one bites.

`lint-imports` checks them over the three workspace packages: the ground station and the
simulator never import each other, the core imports neither, and each package keeps its
layers. A contract that breaks fails here, so CI fails, not only `make lint`.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from deploy_checks import REPO

LINT_IMPORTS = Path(sys.executable).parent / "lint-imports"
PACKAGES = {"voliro_core": "core", "voliro_sim": "sim", "voliro_gcs": "backend"}
CONTRACT_NAMES = {
    c["id"]: c["name"]
    for c in tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["importlinter"][
        "contracts"
    ]
}


def lint_imports(cwd: Path, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(LINT_IMPORTS), "--no-cache", "--no-logo", str(REPO / "pyproject.toml")],
        cwd=cwd,
        env=env or dict(os.environ),
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_import_contracts_all_kept() -> None:
    result = lint_imports(REPO)
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"{len(CONTRACT_NAMES)} kept, 0 broken" in result.stdout, result.stdout


def test_import_contracts_each_have_a_breaking_case() -> None:
    assert set(CONTRACT_NAMES) == set(FORBIDDEN_IMPORTS)


def copy_packages(root: Path) -> None:
    """The three packages' sources side by side in `root`, to be imported from there."""
    for module, member in PACKAGES.items():
        shutil.copytree(
            REPO / member / module,
            root / module,
            ignore=shutil.ignore_patterns("__pycache__"),
        )


# contract id -> (a subpackage, an import it must not make). The import goes into a new
# module there that nothing imports, so only that contract sees it.
FORBIDDEN_IMPORTS = {
    "gcs-without-sim": ("voliro_gcs/state", "voliro_sim.physics"),
    "sim-without-gcs": ("voliro_sim/physics", "voliro_gcs.state"),
    "core-alone": ("voliro_core/mavlink", "voliro_gcs.cli"),
    "core-layers": ("voliro_core/model", "voliro_core.allocation"),
    "sim-layers": ("voliro_sim/physics", "voliro_sim.control"),
    "gcs-layers": ("voliro_gcs/link", "voliro_gcs.recorder"),
}


@pytest.mark.parametrize("broken_contract", sorted(FORBIDDEN_IMPORTS))
def test_import_contract_broken_by_forbidden_import(tmp_path: Path, broken_contract: str) -> None:
    """A copy of the packages with one forbidden import added breaks exactly that contract
    (PYTHONPATH puts the copy ahead of the workspace's editable installs)."""
    subpackage, forbidden = FORBIDDEN_IMPORTS[broken_contract]
    copy_packages(tmp_path)
    (tmp_path / subpackage / "_probe.py").write_text(f"import {forbidden}\n")
    env = dict(os.environ) | {"PYTHONPATH": str(tmp_path)}
    result = lint_imports(tmp_path, env)
    assert result.returncode != 0, result.stdout
    report = " ".join(result.stdout.split())  # long contract names wrap across lines
    assert "1 broken" in report, result.stdout
    assert f"{CONTRACT_NAMES[broken_contract]} BROKEN" in report, result.stdout
    assert f"_probe -> {forbidden}" in report, result.stdout
