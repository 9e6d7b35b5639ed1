"""Parameter files for the flight software: QGroundControl's ``.params`` format
(``voliro_core.mavlink.qgc_params``), the file QGC's and our ground station's parameter editors
save and load, read into and written from a ``ParameterStore``.

``voliro-sim run --params`` and ``fly --params`` load one before the vehicle starts; a
campaign's tuning writes its best parameters as one.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from voliro_core.mavlink import qgc_params
from voliro_core.model import VehicleModel

from voliro_sim.flight.params import ParameterStore

SYSTEM_ID = 1  # the simulator's MAVLink system and autopilot component (MAV_SYS_ID)
COMPONENT_ID = 1


class ParamsFileError(ValueError):
    """The file is unreadable, not in QGC's format, or names/values the store refuses."""


def read_params_file(path: Path, model: VehicleModel) -> dict[str, float | int]:
    """The file's values by name, checked against the flight software's definitions for
    ``model`` (names, types, ranges, cross-checks) on a store of its own; ParamsFileError
    naming the file, the lines and the reasons. The values come in an order in which they can
    be set one by one (a refused cross-check is retried after the others)."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ParamsFileError(f"cannot read parameter file {path}: {exc}") from exc
    try:
        rows = qgc_params.parse(text)
    except qgc_params.ParamsFileError as exc:
        raise ParamsFileError(f"{path}: {exc}") from exc
    probe = ParameterStore(model)
    known = set(probe.names())
    problems = [f"line {r.line}: the flight software has no parameter {r.name}"
                for r in rows if r.name not in known]
    values: dict[str, float | int] = {}
    todo = [r for r in rows if r.name in known]
    while todo:
        refused = [(r, why) for r in todo if (why := probe.set(r.name, r.value)) is not None]
        for r in todo:
            if all(r is not x for x, _ in refused):
                values[r.name] = probe.get(r.name)
        if len(refused) == len(todo):  # no progress: these are refused whatever the order
            problems += [f"line {r.line}: {why}" for r, why in refused]
            break
        todo = [r for r, _ in refused]
    if problems:
        raise ParamsFileError(f"{path}: " + "; ".join(problems))
    return values


def apply_params_file(
    path: Path, model: VehicleModel, store: ParameterStore
) -> dict[str, float | int]:
    """Read ``path`` (all or nothing) and set its values in ``store``; the values set."""
    values = read_params_file(path, model)
    for name, value in values.items():
        refused = store.set(name, value)
        if refused:  # checked on a fresh store: a cross-check with this store's other values
            raise ParamsFileError(f"{path}: {refused}")
    return values


def params_file_text(values: Mapping[str, float | int], store: ParameterStore) -> str:
    """``values`` as a QGC ``.params`` file, typed by the store's definitions."""
    rows = []
    for name, value in values.items():
        int32 = store.type_of(name) == "int32"
        ptype = qgc_params.MAV_PARAM_TYPE_INT32 if int32 else qgc_params.MAV_PARAM_TYPE_REAL32
        rows.append((name, int(value) if int32 else float(value), ptype))
    return qgc_params.serialise(rows, system_id=SYSTEM_ID, component_id=COMPONENT_ID)
