"""docs/operations.md and docs/configuration.md: their commands work, their names exist.

The backup, restore and recovery commands are taken from the document text and run against
real files (a catalog made by voliro_gcs.catalog, an MCAP left by a killed writer), so a
documented command that stops working fails here.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shlex
import subprocess
import sys
import textwrap
import urllib.request
from pathlib import Path

import pytest
from _support.ports import free_tcp_port, free_udp_port
from deploy_checks import REPO, environment_of, interpolation_variables, load_compose
from deploy_procs import GCS_CHECK, GCS_MAIN, process, wait_healthy

OPERATIONS = REPO / "docs" / "operations.md"
CONFIGURATION = REPO / "docs" / "configuration.md"
OUR_DOCS = (OPERATIONS, CONFIGURATION)
_LINK = re.compile(r"\]\((?P<target>[^)#\s]*)(?:#(?P<anchor>[^)\s]+))?\)")


def doc_command(doc: Path, prefix: str) -> list[str]:
    """The one command line of `doc` starting with `prefix`, as argv for this interpreter."""
    lines = [ln.strip() for ln in doc.read_text(encoding="utf-8").splitlines()]
    found = [ln for ln in lines if ln.startswith(prefix)]
    assert len(found) == 1, f"{doc.name}: expected one line starting with {prefix!r}: {found}"
    argv = shlex.split(found[0].split(" # ")[0])
    if argv[:3] == ["uv", "run", "python"]:
        argv = argv[2:]
    assert argv[0] in ("python", "python3"), argv
    return [sys.executable, *argv[1:]]


def anchors(doc: Path) -> set[str]:
    """GitHub-style heading anchors of a markdown file."""
    result = set()
    for line in doc.read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            title = line.lstrip("#").strip().lower()
            title = re.sub(r"[^\w\- ]", "", title)
            result.add(title.replace(" ", "-"))
    return result


# ----------------------------------------------------------------------------- recovery
FLIGHT_ID = "20261213T081700Z-a1b2c3"


def write_killed_recording(path: Path, messages: int = 2000) -> None:
    """An MCAP as a recorder process leaves it when killed mid-flight (os._exit, no close)."""
    writer_script = textwrap.dedent(f"""
        import os
        from pathlib import Path
        from voliro_gcs.recorder.writer import FlightWriter
        w = FlightWriter(Path({str(path)!r}), flush_interval_s=0.0)
        w.add_metadata("flight", {{"flight_id": "test"}})
        for i in range({messages}):
            w.write_raw(bytes([0xFD]) + i.to_bytes(4, "little"), i * 1000, i * 1000)
        os._exit(9)
    """)
    result = subprocess.run(
        [sys.executable, "-c", writer_script], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 9, result.stderr


def test_operations_recover_by_hand_command_repairs_killed_recording(tmp_path: Path) -> None:
    pytest.importorskip("voliro_gcs.recorder.recovery")
    from mcap.reader import make_reader

    damaged = tmp_path / "20261213T081700Z-a1b2c3.mcap"
    write_killed_recording(damaged)
    with damaged.open("rb") as f:
        try:
            summary = make_reader(f).get_summary()
        except Exception:  # a reader may also refuse the torn file outright
            summary = None
    assert summary is None, "a killed recording has no summary section"

    copy = tmp_path / "damaged-copy.mcap"  # the name the documented command uses
    copy.write_bytes(damaged.read_bytes())
    argv = doc_command(OPERATIONS, 'uv run python -c "from voliro_gcs.recorder.recovery')
    result = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "RecoveryStats(" in result.stdout
    with copy.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert 0 < summary.statistics.message_count <= 2000
        assert [m.name for m in reader.iter_metadata()] == ["flight"]


@pytest.mark.slow
def test_operations_ground_station_start_recovers_killed_recording(tmp_path: Path) -> None:
    """docs/operations.md: on start, an uncatalogued flight file is recovered and catalogued."""
    pytest.importorskip("voliro_gcs.app")
    data = tmp_path / "data"
    (data / "flights").mkdir(parents=True)
    write_killed_recording(data / "flights" / f"{FLIGHT_ID}.mcap")
    api_port = free_tcp_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("VOLIRO_GCS_")}
    env |= {
        "VOLIRO_GCS_PORT": str(api_port),
        "VOLIRO_GCS_VISER_PORT": str(free_tcp_port()),
        "VOLIRO_GCS_DATA_DIR": str(data),
        "VOLIRO_GCS_LINK": f"udpin://127.0.0.1:{free_udp_port()}",
    }
    with process([*GCS_MAIN, "serve"], env) as server:
        wait_healthy(server, [str(GCS_CHECK)], env)
        url = f"http://127.0.0.1:{api_port}/api/flights"
        with urllib.request.urlopen(url, timeout=10) as response:
            flights = json.loads(response.read())
        assert [(f["id"], f["status"]) for f in flights] == [(FLIGHT_ID, "recovered")]
        assert "recovered" in server.log_tail()


# ----------------------------------------------------------------------------- backups
def make_catalog(data_dir: Path, flight_id: str) -> None:
    import datetime as dt

    from voliro_gcs.catalog import FlightCatalog

    catalog = FlightCatalog(f"sqlite:///{data_dir / 'catalog.sqlite'}")
    (data_dir / "flights").mkdir(parents=True, exist_ok=True)
    path = data_dir / "flights" / f"{flight_id}.mcap"
    path.write_bytes(b"")
    catalog.add(flight_id, path, dt.datetime(2026, 12, 13, tzinfo=dt.UTC))
    catalog.update(flight_id, status="complete")
    catalog.close()


def test_operations_sqlite_online_backup_command_copies_catalog(tmp_path: Path) -> None:
    pytest.importorskip("voliro_gcs.catalog")
    from voliro_gcs.catalog import FlightCatalog

    make_catalog(tmp_path / "data", "20261213T081700Z-a1b2c3")
    (tmp_path / "backup").mkdir()
    argv = doc_command(OPERATIONS, "python3 -c \"import sqlite3; sqlite3.connect('data/catalog")
    subprocess.run(argv, cwd=tmp_path, check=True, timeout=60)
    backup = FlightCatalog(f"sqlite:///{tmp_path / 'backup' / 'catalog.sqlite'}")
    assert [f.id for f in backup.list()] == ["20261213T081700Z-a1b2c3"]
    backup.close()


def test_operations_path_rewrite_command_relocates_catalog(tmp_path: Path) -> None:
    pytest.importorskip("voliro_gcs.catalog")
    from voliro_gcs.catalog import FlightCatalog

    old = tmp_path / "old" / "data"
    make_catalog(old, "20261213T081700Z-a1b2c3")
    new = tmp_path / "new" / "data"
    new.parent.mkdir()
    old.rename(new)
    argv = doc_command(OPERATIONS, 'python3 -c "import sqlite3; c = sqlite3.connect(')
    argv = [a.replace("/old/data/", f"{old}/").replace("/new/data/", f"{new}/") for a in argv]
    subprocess.run(argv, cwd=new.parent, check=True, timeout=60)
    catalog = FlightCatalog(f"sqlite:///{new / 'catalog.sqlite'}")
    path = catalog.path_of("20261213T081700Z-a1b2c3")
    catalog.close()
    assert path == new / "flights" / "20261213T081700Z-a1b2c3.mcap" and path.is_file()


def test_doc_command_missing_line_reported() -> None:
    with pytest.raises(AssertionError, match="expected one line"):
        doc_command(OPERATIONS, "no such command line")


# ----------------------------------------------------------------------------- names
@pytest.mark.parametrize("doc", OUR_DOCS, ids=lambda p: p.name)
def test_docs_relative_links_resolve(doc: Path) -> None:
    broken = []
    for match in _LINK.finditer(doc.read_text(encoding="utf-8")):
        target, anchor = match["target"], match["anchor"]
        if target.startswith(("http://", "https://", "mailto:")):
            continue
        path = (doc.parent / target).resolve() if target else doc
        if not path.exists():
            broken.append(target)
        elif anchor and path.suffix == ".md" and anchor not in anchors(path):
            broken.append(f"{target}#{anchor}")
    assert broken == []


def test_operations_services_table_matches_compose() -> None:
    compose = load_compose()
    text = OPERATIONS.read_text(encoding="utf-8")
    table = set(re.findall(r"^\| `([a-z0-9-]+)` \|", text, flags=re.MULTILINE))
    assert table == set(compose["services"])


def test_docs_voliro_variables_exist() -> None:
    settings = pytest.importorskip("voliro_gcs.settings")
    known = {settings.ENV_PREFIX + n.upper() for n in settings.Settings.model_fields}
    known |= {settings.CONFIG_ENV} | interpolation_variables(load_compose())
    with contextlib.suppress(ImportError):  # the simulator's own, where it is installed
        from voliro_sim.commands.run import SIGNING_KEY_ENV

        known.add(SIGNING_KEY_ENV)
    for doc in (*OUR_DOCS, REPO / "config" / "voliro.example.toml"):
        text = doc.read_text(encoding="utf-8")
        used = {n for n in re.findall(r"\bVOLIRO_[A-Z0-9_]+\b", text) if not n.endswith("_")}
        assert sorted(used - known) == [], doc.name


def test_operations_override_example_matches_compose() -> None:
    """The docker-compose.override.yml example: valid Compose, the sim service's own command
    plus --config, and only settings the ground station knows."""
    import yaml
    from deploy_checks import environment_of, interpolate_tree, schema_errors

    text = OPERATIONS.read_text(encoding="utf-8")
    block = text.split("# docker-compose.override.yml\n", 1)[1].split("```", 1)[0]
    override = yaml.safe_load(block)
    assert schema_errors(override) == []
    compose = load_compose()
    sim_command = [str(w) for w in interpolate_tree(compose["services"]["sim"]["command"], {})]
    example = [str(w) for w in override["services"]["sim"]["command"]]
    assert example == [*sim_command, "--config", "/config/vehicle.toml"]
    settings = pytest.importorskip("voliro_gcs.settings")
    known = {settings.ENV_PREFIX + n.upper() for n in settings.Settings.model_fields}
    assert set(environment_of(override["services"]["gcs"])) <= known


def test_configuration_compose_variables_table_matches_compose() -> None:
    text = CONFIGURATION.read_text(encoding="utf-8")
    section = text.split("## Docker Compose variables", 1)[1]
    table = set(re.findall(r"^\| `(VOLIRO_[A-Z0-9_]+)` \|", section, flags=re.MULTILINE))
    compose = load_compose()
    passed_through = {  # `NAME:` without a value: taken from the shell / .env as it is
        name
        for svc in compose["services"].values()
        for name, value in environment_of(svc).items()
        if value is None
    }
    assert table == interpolation_variables(compose) | passed_through
