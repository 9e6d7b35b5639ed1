"""Fly a campaign flight's configuration: put the connected VoliroX simulator into the
simulated world of flight ``index`` over MAVLink and store its trajectory ready to fly.

The world's inputs are the simulator's ``SIM_`` parameters (voliro_core.sim_inputs: model
errors, disturbances, sensors, the campaign's effects, the seed); the flight's ``params``
columns are flight-software parameters (PX4/VX names) set as they are. Each value goes through
the link's parameter service (PARAM_SET, confirmed by the vehicle's PARAM_VALUE echo). ``SIM_``
world inputs the campaign does not vary are reset to the vehicle's defaults (from its parameter
metadata), so an earlier configuration does not linger; flight-software parameters the
campaign does not set keep the vehicle's values.

Checks come before anything is changed: the campaign and the flight exist (404), a file
trajectory is readable (422), a vehicle is connected, disarmed and is a VoliroX simulator
(409: a real PX4 has no ``SIM_MASS_ERR``). The trajectory is stored (validated) before the
first parameter is set.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from fastapi import HTTPException
from pydantic import BaseModel, Field
from voliro_core.sim_inputs import SIM_EFFECT_PARAMS, SIM_INPUT_PARAMS, SIM_SEED_PARAM
from voliro_core.trajectory import BUILTIN_TRAJECTORIES

from voliro_gcs.api.deps import connected_link
from voliro_gcs.api.services import Services
from voliro_gcs.catalog import CampaignNotFoundError
from voliro_gcs.catalog.campaign_files import MANIFEST
from voliro_gcs.catalog.campaigns import CampaignDetail, CampaignFlight
from voliro_gcs.link import MavlinkLink, MetadataError
from voliro_gcs.link.errors import LinkTimeoutError, ParamError, ParamUnknownError
from voliro_gcs.params.metadata import MetadataSchemaError, parse_parameter_document
from voliro_gcs.trajectories.store import (
    TrajectoryInvalidError,
    TrajectoryStorageError,
    TrajectorySummary,
    UploadRejectedError,
)

MARKER_PARAM = SIM_INPUT_PARAMS["mass"]  # every VoliroX simulator has it, no real vehicle does
MAX_TRAJECTORY_BYTES = 5_000_000  # as an upload (docs/api.md)


class SetParam(BaseModel):
    name: str
    value: float | int = Field(description="the value the vehicle echoed (PARAM_VALUE)")
    source: str = Field(description="the campaign column, effects.<name>, seed, or default")


class CampaignFlyResult(BaseModel):
    """docs/api.md CampaignFlyResult."""

    campaign_id: str
    index: int
    trajectory_id: str
    trajectory_name: str
    params: list[SetParam]
    not_reset: list[str] = Field(description="SIM_ parameters left as they were: the vehicle's "
                                 "metadata gives no default")


def _flight(detail: CampaignDetail, index: int) -> CampaignFlight:
    for f in detail.flights:
        if f.index == index:
            return f
    if 0 <= index < detail.flights_planned:
        raise HTTPException(404, f"flight {index} of campaign {detail.name!r} has no results "
                                 "yet (it has not finished)")
    raise HTTPException(404, f"campaign {detail.name!r} has no flight {index} (it has "
                             f"{detail.flights_planned}: 0..{detail.flights_planned - 1})")


def _trajectory_file(detail: CampaignDetail, name: str) -> Path:
    """The file trajectory ``name`` of the spec: next to the spec it was written from, or in
    the results directory; 422 when neither has it."""
    results = Path(detail.path)
    bases = [results]
    try:
        source = json.loads((results / MANIFEST).read_text(encoding="utf-8")).get("source")
        if isinstance(source, str):
            bases.insert(0, Path(source).expanduser().parent)
    except (OSError, ValueError):
        pass  # the results directory alone
    candidates = [Path(name)] if Path(name).is_absolute() else [b / name for b in bases]
    for path in candidates:
        if path.is_file():
            return path
    raise HTTPException(422, f"trajectory file {name!r} of campaign {detail.name!r} is not "
                             f"there: looked in {', '.join(str(p) for p in candidates)}; "
                             "copy it next to the spec or into the results directory")


def _read_trajectory(detail: CampaignDetail, name: str) -> tuple[Path, bytes] | None:
    """None for a built-in; else the file and its bytes."""
    if name in BUILTIN_TRAJECTORIES:
        return None
    path = _trajectory_file(detail, name)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise HTTPException(422, f"trajectory file {path} cannot be read: {exc}") from None
    if len(data) > MAX_TRAJECTORY_BYTES:
        raise HTTPException(422, f"trajectory file {path} is larger than "
                                 f"{MAX_TRAJECTORY_BYTES} bytes")
    return path, data


def plan(detail: CampaignDetail, flight: CampaignFlight) -> list[tuple[str, float | int, str]]:
    """(parameter, value, source) for the flight: its inputs, the effects, the seed."""
    out: list[tuple[str, float | int, str]] = []
    for column, value in flight.inputs.items():
        if value is None or not math.isfinite(value):
            continue  # a NaN input cannot be flown; the vehicle keeps its value
        out.append((SIM_INPUT_PARAMS.get(column, column), value, column))
    effects: dict[str, Any] = detail.spec.get("flights", {}).get("effects", {}) or {}
    for key, param in SIM_EFFECT_PARAMS.items():
        out.append((param, 1 if effects.get(key) else 0, f"effects.{key}"))
    out.append((SIM_SEED_PARAM, flight.seed, "seed"))
    return out


async def _defaults(link: MavlinkLink, names: list[str]
                    ) -> tuple[dict[str, float | int], list[str]]:
    """The vehicle's default of each of ``names`` (its parameter metadata); those without."""
    try:
        got = await link.metadata.parameter_metadata()
        meta = {p.name: p for p in parse_parameter_document(got.document, got.uri)}
    except (MetadataError, MetadataSchemaError):
        return {}, names
    found = {n: d for n in names if n in meta and (d := meta[n].default) is not None}
    return found, [n for n in names if n not in found]


def _done_text(done: list[SetParam]) -> str:
    return ", ".join(p.name for p in done) or "none"


async def _set(link: MavlinkLink, name: str, value: float | int, done: list[SetParam]) -> Any:
    """Set one value as the vehicle types it; ParamError (refused) passes through."""
    try:
        current = await link.params.get(name)
        typed: float | int = round(value) if current.type == "int32" else float(value)
        return await link.params.set(name, typed)
    except ParamUnknownError:
        raise HTTPException(409, f"the vehicle has no parameter {name}, which this campaign "
                                 f"flight sets (set before: {_done_text(done)})") from None
    except LinkTimeoutError as exc:
        raise HTTPException(504, f"{exc} (set before: {_done_text(done)})") from None


async def _set_all(link: MavlinkLink, steps: list[tuple[str, float | int, str]]
                   ) -> list[SetParam]:
    """Set every value, a refused one again after the others: the vehicle checks some pairs
    against each other (VX_PHI0 above VX_PHID), so one order can fail where another works."""
    done: list[SetParam] = []
    pending = list(steps)
    while pending:
        refused: list[tuple[tuple[str, float | int, str], ParamError]] = []
        for step in pending:
            name, value, source = step
            try:
                got = await _set(link, name, value, done)
            except ParamError as exc:  # unknown ones are a 409 from _set
                refused.append((step, exc))
                continue
            done.append(SetParam(name=got.name, value=got.value, source=source))
        if len(refused) == len(pending):  # no progress: the vehicle refuses these for good
            (name, value, _), reason = refused[0]
            raise HTTPException(422, f"the vehicle refused {name} = {value!r}: {reason} "
                                     f"(set before: {_done_text(done)})")
        pending = [step for step, _ in refused]
    return done


async def fly_flight(services: Services, campaign_id: str, index: int) -> CampaignFlyResult:
    try:
        detail = services.catalog.campaigns.get(campaign_id)
    except CampaignNotFoundError as exc:
        raise HTTPException(404, str(exc)) from exc
    flight = _flight(detail, index)
    trajectory_file = _read_trajectory(detail, flight.trajectory)
    link = connected_link(services)
    if services.vehicle_state().armed:
        raise HTTPException(409, "the vehicle is armed: land and disarm before changing the "
                                 "simulated world")
    try:
        await link.params.get(MARKER_PARAM, retries=1)
    except ParamUnknownError:
        raise HTTPException(409, f"not a VoliroX simulator: it has no {MARKER_PARAM}") from None
    trajectory = _store(services, flight.trajectory, trajectory_file)
    steps = plan(detail, flight)
    varied = {name for name, _, _ in steps}
    unset = [p for p in SIM_INPUT_PARAMS.values() if p not in varied]
    defaults, not_reset = await _defaults(link, unset)
    steps += [(name, value, "default") for name, value in defaults.items()]
    done = await _set_all(link, steps)
    return CampaignFlyResult(campaign_id=detail.id, index=index, trajectory_id=trajectory.id,
                             trajectory_name=trajectory.name, params=done, not_reset=not_reset)


def _store(services: Services, name: str, file: tuple[Path, bytes] | None) -> TrajectorySummary:
    if file is None:
        summary: TrajectorySummary = services.store.get(name)
        return summary
    path, data = file
    try:
        return services.store.add(path.name, data)
    except (UploadRejectedError, TrajectoryInvalidError) as exc:
        raise HTTPException(422, f"trajectory file {path}: {exc}") from None
    except TrajectoryStorageError as exc:
        raise HTTPException(507, str(exc.strerror)) from None
