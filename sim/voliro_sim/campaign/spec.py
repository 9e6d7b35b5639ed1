"""The campaign spec: a YAML file validated with pydantic (reference: docs/campaigns.md).

Every varied input is a `Dist`: a number (constant), ``{normal: {mean, std}, min, max}``
(clipped to the optional bounds), ``{uniform: [low, high]}`` or ``{grid: [v, ...]}``. Grids
multiply (full factorial, with the trajectories and the seeds); distributions are drawn per
flight. Errors name the key path (``flights.model_errors.mass.normal.std: ...``).

The inputs map onto what the simulator has and nothing else: model errors onto SimConfig
(mass, CoM) or onto the simulated vehicle's config (inertia, rotor constants, servo
bandwidth, rotor time constants) while the controller keeps the nominal model; disturbances
onto SimConfig's wind and gusts; sensors onto its motion-capture noise; ``params`` onto the
flight software's ParameterStore (gains VX_KP.., singularity handling VX_PHIT.., the allocator
VX_ALLOC, any PX4 parameter it defines). An input the simulator cannot vary is an unknown key,
refused.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Annotated, Any

import yaml
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from voliro_core.analysis.pareto import OBJECTIVES
from voliro_core.model import ConfigError, VehicleModel
from voliro_core.trajectory import (
    BUILTIN_TRAJECTORIES,
    Trajectory,
    TrajectoryError,
    builtin_trajectory,
    load_trajectory,
    validate_trajectory,
)

from voliro_sim.flight.params import ParameterStore
from voliro_sim.flight.world_params import WORLD_PARAM_NAMES
from voliro_sim.physics.world import INPUT_RANGES, SEED_RANGE

MAX_FLIGHTS = 1_000_000


class SpecError(ValueError):
    """The spec is invalid; the message names every failing key path."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Normal(_Strict):
    mean: float = Field(allow_inf_nan=False)
    std: float = Field(gt=0.0, allow_inf_nan=False)


class Dist(_Strict):
    """One input: exactly one of value / normal / uniform / grid; min/max clip a normal."""

    value: float | None = Field(default=None, allow_inf_nan=False)
    normal: Normal | None = None
    uniform: tuple[Annotated[float, Field(allow_inf_nan=False)],
                   Annotated[float, Field(allow_inf_nan=False)]] | None = None
    grid: list[Annotated[float, Field(allow_inf_nan=False)]] | None = Field(
        default=None, min_length=1)
    min: float | None = Field(default=None, allow_inf_nan=False)
    max: float | None = Field(default=None, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _number_is_constant(cls, data: Any) -> Any:
        if isinstance(data, int | float) and not isinstance(data, bool):
            return {"value": data}
        return data

    @model_validator(mode="after")
    def _one_kind(self) -> Dist:
        kinds = [k for k in ("value", "normal", "uniform", "grid") if getattr(self, k) is not None]
        if len(kinds) != 1:
            raise ValueError("give exactly one of a number, normal, uniform or grid")
        if self.uniform is not None and not self.uniform[0] < self.uniform[1]:
            raise ValueError("uniform needs [low, high] with low < high")
        if (self.min is not None or self.max is not None) and self.normal is None:
            raise ValueError("min/max bound a normal distribution only")
        if self.min is not None and self.max is not None and not self.min < self.max:
            raise ValueError("min must be below max")
        return self

    def support(self) -> tuple[float, float]:
        """The smallest and largest value this input can take (inf for an unbounded normal)."""
        if self.value is not None:
            return self.value, self.value
        if self.grid is not None:
            return min(self.grid), max(self.grid)
        if self.uniform is not None:
            return self.uniform
        lo = self.min if self.min is not None else -math.inf
        hi = self.max if self.max is not None else math.inf
        return lo, hi


def _world_range(d: Dist | None, info: ValidationInfo) -> Dist | None:
    """The input's admissible range (physics.world.INPUT_RANGES, also its SIM_ parameter's)."""
    if d is None:
        return None
    assert info.field_name is not None
    lo, hi = INPUT_RANGES[info.field_name]
    s_lo, s_hi = d.support()
    if s_lo < lo or s_hi > hi:
        raise ValueError(f"{info.field_name} must stay within [{lo:g}, {hi:g}] (bound a normal "
                         f"with min/max); this input reaches [{s_lo:g}, {s_hi:g}]")
    return d


class ModelErrors(_Strict):
    """The simulated vehicle against the controller's model. Fractions: true = (1 + f) x
    nominal; scales: true = s x nominal; CoM offsets in the body frame, m."""

    mass: Dist | None = None  # SimConfig.mass_error_fraction
    com_x_m: Dist | None = None  # SimConfig.com_error_m
    com_y_m: Dist | None = None
    com_z_m: Dist | None = None
    inertia_scale: Dist | None = None  # mass.inertia_diag_kg_m2 of the simulated vehicle
    thrust_coef_scale: Dist | None = None  # rotor.thrust_coef_n_s2
    drag_ratio_scale: Dist | None = None  # rotor.drag_ratio_m
    rotor_time_constant_scale: Dist | None = None  # rotor.time_constant_up_s / _down_s
    servo_bandwidth_scale: Dist | None = None  # tilt.servo_bandwidth_rad_s

    @field_validator("*")
    @classmethod
    def _in_range(cls, d: Dist | None, info: ValidationInfo) -> Dist | None:
        return _world_range(d, info)


class Disturbances(_Strict):
    """SimConfig's wind: mean (world ENU, m/s) and Gauss-Markov gusts."""

    wind_e_m_s: Dist | None = None
    wind_n_m_s: Dist | None = None
    wind_u_m_s: Dist | None = None
    gust_std_m_s: Dist | None = None
    gust_tau_s: Dist | None = None

    @field_validator("*")
    @classmethod
    def _in_range(cls, d: Dist | None, info: ValidationInfo) -> Dist | None:
        return _world_range(d, info)


class Sensors(_Strict):
    """SimConfig's motion-capture and gyro noise."""

    mocap_position_noise_m: Dist | None = None
    mocap_attitude_noise_deg: Dist | None = None
    mocap_latency_s: Dist | None = None
    gyro_noise_rad_s: Dist | None = None

    @field_validator("*")
    @classmethod
    def _in_range(cls, d: Dist | None, info: ValidationInfo) -> Dist | None:
        return _world_range(d, info)


class Effects(_Strict):
    """SimConfig's unmodelled effects, on or off for the whole campaign."""

    coaxial_interference: bool = False
    airflow_interference: bool = False


class Flights(_Strict):
    model_errors: ModelErrors = ModelErrors()
    disturbances: Disturbances = Disturbances()
    sensors: Sensors = Sensors()
    effects: Effects = Effects()
    params: dict[str, Dist] = {}


def _searchable(d: Dist) -> Dist:
    if d.uniform is None and d.grid is None:
        raise ValueError("a tuned parameter needs a uniform range or a grid")
    return d


class Tune(_Strict):
    """Tuning mode: an Optuna study over ``params`` (each a ``uniform`` range or a ``grid`` of
    choices); every trial is the campaign's flights with those values (docs/campaigns.md)."""

    trials: int = Field(ge=1, le=10_000)
    params: dict[str, Annotated[Dist, AfterValidator(_searchable)]] = Field(min_length=1)


class CampaignSpec(_Strict):
    name: str = Field(min_length=1, max_length=100)
    vehicle: str | None = None  # vehicle TOML, relative to the spec file; None: VoliroX
    trajectories: list[str] = Field(min_length=1)
    samples: int = Field(default=1, ge=1)  # Monte-Carlo draws per grid point
    seed: int = Field(default=0, ge=0)  # the campaign's base seed
    # a grid of sim seeds, int32 as the live simulator's SIM_SEED
    seeds: list[Annotated[int, Field(ge=SEED_RANGE[0], le=SEED_RANGE[1])]] | None = None
    geofence_m: float = Field(default=20.0, gt=0.0, allow_inf_nan=False)
    flights: Flights = Flights()
    objectives: list[str] = ["pos_err_rms_m", "energy_J"]
    tune: Tune | None = None

    @field_validator("objectives")
    @classmethod
    def _objectives(cls, v: list[str]) -> list[str]:
        for name in v:
            if name not in OBJECTIVES:
                raise ValueError(f"unknown objective {name!r}; one of {', '.join(OBJECTIVES)}")
        if not v or len(v) > 2 or len(set(v)) != len(v):
            raise ValueError("give one or two distinct objectives")
        return v


def _format_errors(exc: ValidationError, source: str) -> str:
    lines = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"]) or "(top level)"
        msg = err["msg"].removeprefix("Value error, ")
        lines.append(f"{loc}: {msg}")
    return f"{source}: invalid campaign spec:\n  " + "\n  ".join(lines)


def _check_params(spec: CampaignSpec, model: VehicleModel, source: str) -> None:
    store = ParameterStore(model)
    problems = []
    tuned = spec.tune.params if spec.tune is not None else {}
    checked = [(f"flights.params.{n}", n, d) for n, d in spec.flights.params.items()]
    checked += [(f"tune.params.{n}", n, d) for n, d in tuned.items()]
    for name in sorted(set(tuned) & set(spec.flights.params)):
        problems.append(f"tune.params.{name}: also set in flights.params (tune it or vary it)")
    for where, name, dist in checked:
        try:
            p = store.spec(name)
        except KeyError:
            problems.append(f"{where}: the flight software has no parameter {name!r}")
            continue
        if name in WORLD_PARAM_NAMES:
            problems.append(f"{where}: {name} is the simulated world's; set it in "
                            "flights.model_errors, disturbances, sensors, effects or seeds")
            continue
        lo, hi = dist.support()
        if lo < p.min or hi > p.max:
            problems.append(f"{where}: must stay within [{p.min:g}, {p.max:g}] {p.unit}; "
                            f"this input reaches [{lo:g}, {hi:g}]")
            continue
        if p.type == "int32":
            # An integer parameter (VX_ALLOC, the allocator) takes a number or a grid only.
            values = ([dist.value] if dist.value is not None else dist.grid) or []
            if not values or any(v != int(v) for v in values):
                problems.append(f"{where}: an integer parameter takes an integer or a grid "
                                "of integers")
                continue
            for v in values:
                refused = store.set(name, int(v))
                if refused is not None:
                    problems.append(f"{where}: {refused}")
                    break
    if problems:
        raise SpecError(f"{source}: invalid campaign spec:\n  " + "\n  ".join(problems))


def _load_file_trajectory(path: Path, model: VehicleModel, where: str) -> Trajectory:
    """As `voliro-sim fly` takes a trajectory file: loaded, then validated against the model."""
    if not path.is_file():
        raise SpecError(f"{where}: {str(path)!r} is neither a built-in "
                        f"({', '.join(BUILTIN_TRAJECTORIES)}) nor a file")
    try:
        traj = load_trajectory(path)
    except (TrajectoryError, ValueError, OSError) as exc:
        raise SpecError(f"{where}: invalid trajectory file {path}: {exc}") from exc
    problems = validate_trajectory(traj, model)
    if problems:
        first = problems[0]
        raise SpecError(f"{where}: trajectory {path} fails validation ({len(problems)} "
                        f"problems), first: {first.field}: {first.message}")
    return traj


class LoadedSpec:
    """A validated spec with its files resolved and its content hash (the flights' seed)."""

    def __init__(self, spec: CampaignSpec, base_dir: Path, source: str) -> None:
        self.spec = spec
        self.base_dir = base_dir
        self.source = source
        self.vehicle_path = (base_dir / spec.vehicle).resolve() if spec.vehicle else None
        try:
            self.model = (VehicleModel.from_file(self.vehicle_path) if self.vehicle_path
                          else VehicleModel.default())
        except ConfigError as exc:
            raise SpecError(f"{source}: vehicle: {exc}") from exc
        self.trajectory_paths: dict[str, Path | None] = {}
        self.trajectories: dict[str, Trajectory] = {}
        for i, name in enumerate(spec.trajectories):
            if name in BUILTIN_TRAJECTORIES:
                self.trajectory_paths[name] = None
                self.trajectories[name] = builtin_trajectory(name)
                continue
            path = (base_dir / name).resolve()
            self.trajectory_paths[name] = path
            self.trajectories[name] = _load_file_trajectory(path, self.model,
                                                            f"{source}: trajectories.{i}")
        _check_params(spec, self.model, source)
        self.hash = self._content_hash()

    def _content_hash(self) -> str:
        """sha256 of the spec and of the bytes of every file it names (not their paths)."""
        h = hashlib.sha256(json.dumps(self.spec.model_dump(mode="json"), sort_keys=True,
                                      allow_nan=False).encode())
        for path in [self.vehicle_path, *self.trajectory_paths.values()]:
            if path is not None:
                h.update(hashlib.sha256(path.read_bytes()).digest())
        return h.hexdigest()

    def with_params(self, values: dict[str, float]) -> LoadedSpec:
        """This campaign without its tuning, ``values`` set in every flight (a tuning trial)."""
        flights = self.spec.flights
        params = {**flights.params, **{k: Dist(value=v) for k, v in values.items()}}
        spec = self.spec.model_copy(
            update={"tune": None, "flights": flights.model_copy(update={"params": params})})
        return LoadedSpec(spec, self.base_dir, self.source)

    def to_portable(self) -> dict[str, Any]:
        """What a worker needs to rebuild this spec: plain data, absolute paths."""
        return {"spec": self.spec.model_dump(mode="json"), "base_dir": str(self.base_dir),
                "source": self.source}

    @classmethod
    def from_portable(cls, data: dict[str, Any]) -> LoadedSpec:
        return cls(CampaignSpec.model_validate(data["spec"]), Path(data["base_dir"]),
                   data["source"])


def parse_spec(data: Any, base_dir: Path, source: str = "<spec>") -> LoadedSpec:
    """Validate plain data as a campaign spec; SpecError naming every bad key."""
    if not isinstance(data, dict):
        raise SpecError(f"{source}: a campaign spec is a YAML mapping")
    try:
        spec = CampaignSpec.model_validate(data)
    except ValidationError as exc:
        raise SpecError(_format_errors(exc, source)) from None
    return LoadedSpec(spec, base_dir.resolve(), source)


def load_spec(path: str | Path) -> LoadedSpec:
    """Read and validate a campaign spec YAML file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecError(f"cannot read campaign spec {path}: {exc.strerror}") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise SpecError(f"{path}: not valid YAML: {exc}") from exc
    return parse_spec(data, path.parent, str(path))
