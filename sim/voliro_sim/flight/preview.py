"""The trajectory's feed-forward wrench ahead of now: the preview a look-ahead allocator takes.

The flight software flies a ``Trajectory`` in PLAYBACK and knows its future; the look-ahead
allocator (``voliro_core.allocation.LookAheadAllocator``) asks for the body wrench the
controller will demand at a few times ahead (``preview_offsets_s``). That is the controller's
law (``control.GeometricController``, eq. f_d with the angular feed-forward) at zero tracking
error, evaluated on the trajectory's samples, vectorised:

    F_b = m R_sp^T (a_sp + g e_z)  [+ m omega_sp x R_sp^T v_sp with the paper's Coriolis term]
    tau_b = J omega_dot_sp + omega_sp x J omega_sp + c x F_b

in each sample's own body frame (the frame the arms will be in when the vehicle tracks it).
Offboard setpoints and hold have no future: no preview, the allocator is the paper's.
"""

from __future__ import annotations

import numpy as np
from voliro_core.so3 import quat_to_rot
from voliro_core.trajectory import TrajectorySamples

from voliro_sim.control import GeometricController
from voliro_sim.physics.layout import FloatArray


def feedforward_wrenches(controller: GeometricController, samples: TrajectorySamples
                         ) -> FloatArray:
    """(k, 6) body wrenches [F, tau] of ``controller``'s law at zero error on ``samples``."""
    R = np.moveaxis(quat_to_rot(samples.quat_wxyz.T), -1, 0)  # (k, 3, 3) body -> world
    acc = samples.acceleration_m_s2 + np.array([0.0, 0.0, controller.model.gravity_m_s2])
    force = np.einsum("kji,kj->ki", R, acc)  # R^T acc
    w = samples.angular_velocity_rad_s
    if controller.include_coriolis:
        force = force + np.cross(w, np.einsum("kji,kj->ki", R, samples.velocity_m_s))
    force = controller.mass_kg * force
    J = controller.inertia_kg_m2
    torque = (samples.angular_acceleration_rad_s2 @ J.T + np.cross(w, w @ J.T)
              + np.cross(controller.com_offset_m, force))
    out: FloatArray = np.concatenate([force, torque], axis=1)
    return out
