"""`make mutation`: mutmut 3 over the math core, then the surviving mutants.

mutmut names a mutant by the module path of its file relative to its working directory and puts
only ``mutants/`` (and ``mutants/src``) first on ``sys.path``; this workspace keeps its packages
one level down (core/voliro_core, sim/voliro_sim). So the run happens in ``.mutation/`` (git
ignored), which holds fresh copies of both packages at its top level, of ``tests/`` and of the
root pyproject.toml whose ``[tool.mutmut]`` names the modules and the test selection. mutants/
is kept between runs: mutmut re-runs only the mutants of functions that changed.

numba: mutmut 3 never mutates a decorated function (its file_mutation skips every decorator but
staticmethod/classmethod), so the ``@njit`` kernels are not mutated and stay compiled; the run
keeps the JIT on. Their plain twins are mutated instead (physics.reference for physics.step,
the GeometricController and ControlLaw's plain path for flight.fastctrl, allocation.singularity
for the kernel's k_t and k_alpha), and the tests that compare twin and kernel kill a twin's
mutant. docs/mutation.md lists the survivors.

Usage: python scripts/mutation.py [MUTANT_GLOB ...]   (default: every mutant)
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
STAGE = ROOT / ".mutation"
COPIES = {"voliro_core": ROOT / "core" / "voliro_core", "voliro_sim": ROOT / "sim" / "voliro_sim",
          "tests": ROOT / "tests"}
IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc")


def stage() -> None:
    """Fresh copies of the packages, tests and pyproject.toml in STAGE (mutants/ kept)."""
    STAGE.mkdir(exist_ok=True)
    for name, src in COPIES.items():
        shutil.rmtree(STAGE / name, ignore_errors=True)
        shutil.copytree(src, STAGE / name, ignore=IGNORE)
    shutil.copy2(ROOT / "pyproject.toml", STAGE / "pyproject.toml")


def mutmut(*args: str) -> int:
    return subprocess.call([sys.executable, "-m", "mutmut", *args], cwd=STAGE)


def main(argv: list[str]) -> int:
    stage()
    jobs = str(max(1, (os.cpu_count() or 1)))
    rc = mutmut("run", "--max-children", jobs, *argv)
    if rc != 0:
        print(f"mutmut run exited with {rc}", file=sys.stderr)
    print("# surviving mutants (mutmut show NAME in .mutation/ for the diff; docs/mutation.md)")
    return mutmut("results") or rc


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
