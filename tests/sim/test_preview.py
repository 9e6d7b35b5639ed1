"""The preview a look-ahead allocator takes: the controller's law at zero error on the
trajectory ahead, handed over by the control law only to an allocator that asks for it."""

from __future__ import annotations

import numpy as np
from voliro_core.allocation import LookAheadAllocator, SingularityHandlingAllocator
from voliro_core.model import VehicleModel
from voliro_core.trajectory import builtin_trajectory
from voliro_core.types import KinematicState, Setpoint
from voliro_sim.control import GeometricController
from voliro_sim.flight.control_law import ControlLaw
from voliro_sim.flight.params import ParameterStore
from voliro_sim.flight.preview import feedforward_wrenches

MODEL = VehicleModel.default()
DT_S = 0.004


def test_feedforward_wrenches_are_the_controller_law_at_zero_error() -> None:
    traj = builtin_trajectory("stress-tumble")
    samples = traj.sample_many(np.linspace(0.0, traj.duration_s, 37))
    for coriolis in (False, True):
        c = GeometricController(MODEL, include_coriolis=coriolis, angular_feedforward=True)
        c.com_offset_m = np.array([0.01, -0.004, 0.002])
        got = feedforward_wrenches(c, samples)
        for i in range(len(samples)):
            sp = samples.setpoint(i)
            est = KinematicState(position_m=sp.position_m, velocity_m_s=sp.velocity_m_s,
                                 quat_wxyz=sp.quat_wxyz,
                                 angular_velocity_rad_s=sp.angular_velocity_rad_s)
            np.testing.assert_allclose(got[i], c.update(est, sp).wrench_b, atol=1e-9)


class _Recording(LookAheadAllocator):
    def __init__(self, model: VehicleModel) -> None:
        super().__init__(model)
        self.previews: list[np.ndarray | None] = []

    def set_preview(self, wrenches: object) -> None:  # type: ignore[override]
        self.previews.append(None if wrenches is None else np.array(wrenches))
        super().set_preview(wrenches)  # type: ignore[arg-type]


def test_paper_allocator_keeps_the_compiled_path_and_asks_for_no_preview() -> None:
    law = ControlLaw(MODEL, ParameterStore(MODEL), DT_S, SingularityHandlingAllocator(MODEL))
    assert law.compiled
    assert law.preview_offsets_s.size == 0


def test_lookahead_allocator_runs_the_plain_path_and_gets_the_preview_wrenches() -> None:
    alloc = _Recording(MODEL)
    law = ControlLaw(MODEL, ParameterStore(MODEL), DT_S, alloc)
    assert not law.compiled  # the compiled path fuses the paper's kernel only
    np.testing.assert_array_equal(law.preview_offsets_s, alloc.preview_offsets_s)
    traj = builtin_trajectory("stress-sweep-arm-axis")
    ahead = traj.sample_many(2.0 + law.preview_offsets_s)
    law.load_estimate(KinematicState(position_m=np.array([0.0, 0.0, 1.5])))
    sp = Setpoint.hold(np.array([0.0, 0.0, 1.5]), np.array([1.0, 0.0, 0.0, 0.0]))
    law.step(sp, np.zeros(6), integrate=False, preview=ahead)
    law.step(sp, np.zeros(6), integrate=False)  # hold: no future
    assert alloc.previews[1] is None
    first = alloc.previews[0]
    assert first is not None
    np.testing.assert_allclose(first, feedforward_wrenches(law.controller, ahead))
