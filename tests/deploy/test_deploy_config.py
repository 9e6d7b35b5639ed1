"""config/voliro.example.toml and docs/configuration.md: every ground-station setting, one name.

The example file must load as it is, document every field of voliro_gcs.settings.Settings with
its environment variable, command-line flag and default, and agree with `voliro-gcs serve
--help` and with the table in docs/configuration.md.
"""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest
from deploy_checks import REPO

settings_module = pytest.importorskip("voliro_gcs.settings")
Settings = settings_module.Settings

EXAMPLE = REPO / "config" / "voliro.example.toml"
CONFIG_DOC = REPO / "docs" / "configuration.md"
_SPEC = re.compile(r"^# env: (?P<env>\S+) \| flag: (?P<flag>\S+) \| default: (?P<default>.+)$")
_KEY = re.compile(r"^#? ?(?P<key>[a-z_]+) = ")


@dataclass(frozen=True)
class Documented:
    key: str
    env: str
    flag: str  # "--name" or "none"
    default: str
    commented_out: bool


def documented_settings(text: str) -> dict[str, Documented]:
    """The `# env: ... | flag: ... | default: ...` blocks and the key line following each."""
    lines = text.splitlines()
    found: dict[str, Documented] = {}
    for i, line in enumerate(lines):
        spec = _SPEC.match(line)
        if spec is None:
            continue
        key_line = lines[i + 1] if i + 1 < len(lines) else ""
        key = _KEY.match(key_line)
        assert key is not None, f"line {i + 2}: no setting after {line!r}"
        found[key["key"]] = Documented(
            key["key"], spec["env"], spec["flag"], spec["default"], key_line.startswith("#")
        )
    return found


def serve_help() -> str:
    result = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, voliro_gcs.cli as m; sys.exit(m.main())",
            "serve",
            "--help",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
    )
    assert result.returncode == 0, result.stderr
    return result.stdout


def default_text(name: str) -> str | None:
    """The field's default as the example writes it; None where it has no portable literal."""
    default = Settings.model_fields[name].default
    if default is None or name == "vehicle_config":
        return None
    if isinstance(default, bool):
        return "true" if default else "false"
    if isinstance(default, int | float):
        return str(default)
    return f'"{default}"'


@pytest.fixture(scope="module")
def example() -> dict[str, Documented]:
    return documented_settings(EXAMPLE.read_text(encoding="utf-8"))


def test_example_config_loads_with_every_value_at_its_default(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import os

    for key in list(os.environ):
        if key.startswith(settings_module.ENV_PREFIX):
            monkeypatch.delenv(key)
    loaded = settings_module.load_settings(EXAMPLE)
    assert loaded == settings_module.load_settings()
    keys = tomllib.loads(EXAMPLE.read_text(encoding="utf-8")).keys()
    assert keys <= Settings.model_fields.keys()


def test_example_config_documents_every_setting(example: dict[str, Documented]) -> None:
    assert sorted(example) == sorted(Settings.model_fields)


def test_example_config_env_names_match_fields(example: dict[str, Documented]) -> None:
    for name, doc in example.items():
        assert doc.env == settings_module.ENV_PREFIX + name.upper(), name


def test_example_config_flags_match_serve_cli(example: dict[str, Documented]) -> None:
    help_text = serve_help()
    for name, doc in example.items():
        flag = "--" + name.replace("_", "-")
        has_flag = re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", help_text) is not None
        if doc.flag == "none":
            assert not has_flag, f"{name}: the CLI has {flag} now; document it"
        else:
            assert doc.flag == flag and has_flag, f"{name}: {doc.flag} vs the CLI"


def test_example_config_defaults_match_fields(example: dict[str, Documented]) -> None:
    for name, doc in example.items():
        expected = default_text(name)
        if expected is None:
            assert doc.default.startswith(("unset", "the bundled")), name
            assert doc.commented_out, f"{name} has no portable default: leave it commented out"
        else:
            assert doc.default == expected, name


def test_example_config_unknown_key_rejected(tmp_path: Path) -> None:
    typo = tmp_path / "typo.toml"
    typo.write_text('viser_prot = 9000\nlink = "udpin://127.0.0.1:14550"\n')
    with pytest.raises(ValueError, match="viser_prot"):
        settings_module.load_settings(typo)


def test_documented_settings_missing_key_line_reported() -> None:
    with pytest.raises(AssertionError, match="no setting after"):
        documented_settings("# env: VOLIRO_GCS_PORT | flag: --port | default: 8000\n\n")


def test_configuration_doc_table_matches_example(example: dict[str, Documented]) -> None:
    doc = CONFIG_DOC.read_text(encoding="utf-8")
    rows = {}
    for line in doc.splitlines():
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
        if len(cells) >= 4 and cells[0] in Settings.model_fields:
            rows[cells[0]] = cells
    assert sorted(rows) == sorted(Settings.model_fields)
    for name, cells in rows.items():
        flag = "none" if cells[2] in ("-", "—", "none") else cells[2]
        assert (cells[1], flag) == (example[name].env, example[name].flag), name
        assert cells[3].strip('`"') == example[name].default.strip('"'), name


def test_configuration_doc_simulator_flags_match_run_cli() -> None:
    result = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, voliro_sim.cli as m; sys.exit(m.main())",
            "run",
            "--help",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
    )
    if "invalid choice" in result.stderr:
        pytest.skip("`voliro-sim run` is not implemented yet")
    assert result.returncode == 0, result.stderr
    cli = set(re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", result.stdout)) - {"--help"}
    text = CONFIG_DOC.read_text(encoding="utf-8")
    section = text.split("## Simulator flags", 1)[1].split("\n## ", 1)[0]
    documented = set(re.findall(r"^\| `(--[a-z][a-z0-9-]*)` \|", section, flags=re.MULTILINE))
    assert sorted(cli - documented) == [], "flags missing from docs/configuration.md"
    assert sorted(documented - cli) == [], "documented flags the CLI does not have"


def test_configuration_doc_vehicle_recipe_error_message_as_documented(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Making your own vehicle file: the documented refusal is what the loader says."""
    from voliro_core.model import VehicleModel
    from voliro_core.model.params import DEFAULT_CONFIG_PATH

    monkeypatch.chdir(tmp_path)
    default = DEFAULT_CONFIG_PATH.read_text(encoding="utf-8")
    Path("my_vehicle.toml").write_text(default, encoding="utf-8")
    VehicleModel.from_file("my_vehicle.toml")  # the copy loads as it is
    broken = re.sub(r"(?m)^mass_kg = .*$", "mass_kg = 0.0", default)
    Path("my_vehicle.toml").write_text(broken, encoding="utf-8")
    documented = "my_vehicle.toml: mass.mass_kg = 0.0 is out of range [0.1, 100.0]"
    assert documented in CONFIG_DOC.read_text(encoding="utf-8")
    with pytest.raises(ValueError) as error:
        VehicleModel.from_file("my_vehicle.toml")
    assert str(error.value) == documented


@pytest.mark.parametrize("command", ["run", "fly", "envelope"])
def test_configuration_doc_sim_commands_take_vehicle_config(command: str) -> None:
    assert f"voliro-sim {command}" in CONFIG_DOC.read_text(encoding="utf-8")
    result = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, voliro_sim.cli as m; sys.exit(m.main())",
            command,
            "--help",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
    )
    assert result.returncode == 0, result.stderr
    assert re.search(r"(?<![\w-])--config(?![\w-])", result.stdout)


def test_configuration_doc_lists_every_vehicle_table() -> None:
    from voliro_core.model.params import VehicleParams

    text = CONFIG_DOC.read_text(encoding="utf-8")
    for field in dataclasses.fields(VehicleParams):
        assert f"| `[{field.name}]` |" in text, field.name
