"""The simulated world as parameters: the ``SIM_`` parameters of voliro_core.sim_inputs.

A campaign flight's world (model errors, disturbances, sensor noise, effects, seed) is one
``SIM_`` parameter per input, so a ground station sets the live simulator into any campaign
flight's configuration over MAVLink. The precedent is PX4's simulation-in-hardware module,
whose world is parameters too (SIH_MASS, SIH_IXX, SIH_T_TAU, SIH_WIND_N / SIH_WIND_E:
src/modules/simulation/simulator_sih/sih_params.yaml); ours are in the campaign's units
(fractions and scales of the nominal vehicle, docs/campaigns.md) so one table maps both.

Ranges are the campaign spec's (physics.world.INPUT_RANGES); a value inside them that the
world still refuses (SimConfig's mass error in (-0.5, 1), a scaled vehicle config key out of
its range) is refused by a store guard with the same reason a campaign flight fails with.

When a value takes effect (``WorldParams``): at once while the vehicle is disarmed and on the
ground; otherwise it is stored (and echoed, as PX4 stores any parameter) and the world is
rebuilt at the first control period disarmed on the ground or at the next arm command,
whichever comes first, with a STATUSTEXT saying so. The rebuild keeps the body's pose,
rotor and tilt state and battery (physics.engine.PhysicsEngine.with_world).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from voliro_core.model import ConfigError, VehicleModel
from voliro_core.sim_inputs import SIM_EFFECT_PARAMS, SIM_INPUT_PARAMS, SIM_SEED_PARAM

from voliro_sim.flight.param_spec import FLOAT_MAX, ParamSpec
from voliro_sim.physics.config import SimConfig, SimConfigError
from voliro_sim.physics.world import (
    INPUT_RANGES,
    SEED_RANGE,
    SimWorld,
    nominal_inputs,
    sim_world,
)

GROUP = "Simulator"
SIH_SOURCE = "src/modules/simulation/simulator_sih/sih_params.yaml"
WORLD_PARAM_NAMES = frozenset(
    [*SIM_INPUT_PARAMS.values(), *SIM_EFFECT_PARAMS.values(), SIM_SEED_PARAM]
)
_PARAM_INPUT = {p: c for c, p in SIM_INPUT_PARAMS.items()}
_PARAM_EFFECT = {p: e for e, p in SIM_EFFECT_PARAMS.items()}

# input -> (unit, short description, PX4 SIH counterpart or "")
_DESCRIPTIONS: Mapping[str, tuple[str, str, str]] = {
    "mass": ("", "simulated mass error, fraction of the model's", "SIH_MASS"),
    "com_x_m": ("m", "simulated CoM offset error, body x", ""),
    "com_y_m": ("m", "simulated CoM offset error, body y", ""),
    "com_z_m": ("m", "simulated CoM offset error, body z", ""),
    "inertia_scale": ("", "simulated inertia, scale of the model's", "SIH_IXX/IYY/IZZ"),
    "thrust_coef_scale": ("", "simulated rotor thrust coef., scale", "SIH_T_MAX"),
    "drag_ratio_scale": ("", "simulated rotor drag ratio, scale", "SIH_Q_MAX"),
    "rotor_time_constant_scale": ("", "simulated rotor time constants, scale", "SIH_T_TAU"),
    "servo_bandwidth_scale": ("", "simulated tilt servo bandwidth, scale", ""),
    "wind_e_m_s": ("m/s", "mean wind velocity towards east", "SIH_WIND_E"),
    "wind_n_m_s": ("m/s", "mean wind velocity towards north", "SIH_WIND_N"),
    "wind_u_m_s": ("m/s", "mean wind velocity upwards", ""),
    "gust_std_m_s": ("m/s", "gust standard deviation per axis", ""),
    "gust_tau_s": ("s", "gust correlation time", ""),
    "mocap_position_noise_m": ("m", "motion-capture position noise (std)", ""),
    "mocap_attitude_noise_deg": ("deg", "motion-capture attitude noise (std)", ""),
    "mocap_latency_s": ("s", "motion-capture latency", ""),
    "gyro_noise_rad_s": ("rad/s", "gyro noise (std)", ""),
}
_EFFECT_DESCRIPTIONS = {
    "coaxial_interference": "coaxial interference (lower rotors in the upper's wake)",
    "airflow_interference": "airflow interference between arms",
}
_LONG = ("The simulated world's (a campaign input, docs/campaigns.md); the controller keeps "
         "the nominal model. Applied at once while disarmed on the ground, else at the next "
         "arming. Modelled on PX4's simulation-in-hardware parameters ({sih}" + SIH_SOURCE
         + ").")
_OFF_ON = ((0, "Disabled"), (1, "Enabled"))


def _limit(x: float) -> float:
    return max(-FLOAT_MAX, min(FLOAT_MAX, x))  # float32's range where the input has none


def world_param_specs() -> list[ParamSpec]:
    """The SIM_ parameters: defaults the nominal world (SimConfig's defaults, scales 1,
    effects off, seed 0 as `voliro-sim run --seed`'s default)."""
    nominal = nominal_inputs(SimConfig())
    specs = []
    for column, name in SIM_INPUT_PARAMS.items():
        unit, short, sih = _DESCRIPTIONS[column]
        lo, hi = INPUT_RANGES[column]
        specs.append(ParamSpec(
            name, "float", nominal[column], _limit(lo), _limit(hi), unit, short, group=GROUP,
            long_desc=_LONG.format(sih=f"{sih}, " if sih else ""), decimals=4))
    for effect, name in SIM_EFFECT_PARAMS.items():
        specs.append(ParamSpec(
            name, "int32", 0, 0, 1, "", _EFFECT_DESCRIPTIONS[effect], group=GROUP,
            long_desc=_LONG.format(sih=""), values=_OFF_ON))
    specs.append(ParamSpec(
        SIM_SEED_PARAM, "int32", 0, SEED_RANGE[0], SEED_RANGE[1], "",
        "seed of the simulated noise and gusts", group=GROUP,
        long_desc="The seed of the motion-capture, gyro and gust draws (a campaign flight's "
        "seed); the world restarts its draws from it when any SIM_ parameter is applied. "
        + _LONG.format(sih="")))
    return specs


def world_param_values(
    inputs: Mapping[str, float], effects: Mapping[str, bool], seed: int
) -> dict[str, float | int]:
    """The SIM_ values of a world's inputs, effects and seed (names as sim_inputs)."""
    out: dict[str, float | int] = {SIM_INPUT_PARAMS[c]: float(v) for c, v in inputs.items()}
    out.update({SIM_EFFECT_PARAMS[e]: int(bool(on)) for e, on in effects.items()})
    out[SIM_SEED_PARAM] = int(seed)
    return out


def world_of_params(
    model: VehicleModel, values: Mapping[str, float | int], base: SimConfig
) -> SimWorld:
    """The world the SIM_ parameters among ``values`` describe, on ``base``'s other settings
    (rates, drag area, crash limits): physics.world.sim_world, as a campaign flight."""
    inputs = {_PARAM_INPUT[n]: float(v) for n, v in values.items() if n in _PARAM_INPUT}
    effects = {_PARAM_EFFECT[n]: bool(v) for n, v in values.items() if n in _PARAM_EFFECT}
    seed = int(values.get(SIM_SEED_PARAM, 0))
    return sim_world(model, inputs, effects, seed, base)


class WorldParams:
    """Keeps a simulator's physics world equal to its SIM_ parameters.

    ``values()`` reads the store; ``rebuild(world)`` replaces the simulator's world;
    ``can_apply()`` says whether the vehicle is disarmed on the ground; ``say(sev, text)``
    sends a STATUSTEXT. The store's listener and guard are registered by ``attach``.
    """

    def __init__(
        self,
        model: VehicleModel,
        base: SimConfig,
        values: Callable[[], Mapping[str, float | int]],
        rebuild: Callable[[SimWorld], None],
        can_apply: Callable[[], bool],
        say: Callable[[int, str], None],
    ) -> None:
        self._model = model
        self._base = base
        self._values = values
        self._rebuild = rebuild
        self._can_apply = can_apply
        self._say = say
        self.pending = False  # a stored SIM_ value the physics does not run yet

    def refusal(self, name: str, value: float | int) -> str | None:
        """Store guard: the world these values give must be admissible."""
        if name not in WORLD_PARAM_NAMES:
            return None
        try:
            world_of_params(self._model, {**self._values(), name: value}, self._base)
        except (SimConfigError, ConfigError, ValueError) as exc:
            return f"{name} = {value:g} refused by the simulated world: {exc}"
        return None

    def changed(self, name: str, value: float | int) -> None:
        """Store listener: apply now, or keep for the next arming."""
        if name not in WORLD_PARAM_NAMES:
            return
        if self._can_apply():
            self._apply()
            return
        if not self.pending:
            self._say(5, f"{name} stored: the simulated world changes at the next arming "
                      "(disarmed on the ground)")
        self.pending = True

    def apply_pending(self) -> None:
        """Apply stored values when the vehicle is disarmed on the ground (the simulator
        calls this every control period while pending, and before an arm command)."""
        if self.pending and self._can_apply():
            self._apply()
            self._say(6, "Simulated world updated from the stored SIM_ parameters")

    def _apply(self) -> None:
        self.pending = False
        self._rebuild(world_of_params(self._model, self._values(), self._base))

