# A 360 deg flip about body y at 1.5 m (docs/trajectories.md). Keyframes must be less than
# 180 deg apart (the interpolation takes the shorter arc), so the turn is given every 45 deg,
# with the body rate at each keyframe (rad/s, body frame) so it turns at a steady 0.6 rad/s
# between the spin-up and spin-down. q = [cos(a/2), 0, sin(a/2), 0] for pitch angle a.
name: flip
frame: world_enu
keyframes:
  - {t: 0.0, position: [0, 0, 1.5], quat_wxyz: [1, 0, 0, 0]}
  - {t: 2.0, position: [0, 0, 1.5], quat_wxyz: [1, 0, 0, 0], angular_velocity: [0, 0, 0]}
  - {t: 4.6, position: [0, 0, 1.5], quat_wxyz: [0.9238795, 0, 0.3826834, 0], angular_velocity: [0, 0.6, 0]}
  - {t: 5.9, position: [0, 0, 1.5], quat_wxyz: [0.7071068, 0, 0.7071068, 0], angular_velocity: [0, 0.6, 0]}
  - {t: 7.2, position: [0, 0, 1.5], quat_wxyz: [0.3826834, 0, 0.9238795, 0], angular_velocity: [0, 0.6, 0]}
  - {t: 8.5, position: [0, 0, 1.5], quat_wxyz: [0, 0, 1, 0], angular_velocity: [0, 0.6, 0]}
  - {t: 9.8, position: [0, 0, 1.5], quat_wxyz: [-0.3826834, 0, 0.9238795, 0], angular_velocity: [0, 0.6, 0]}
  - {t: 11.1, position: [0, 0, 1.5], quat_wxyz: [-0.7071068, 0, 0.7071068, 0], angular_velocity: [0, 0.6, 0]}
  - {t: 12.4, position: [0, 0, 1.5], quat_wxyz: [-0.9238795, 0, 0.3826834, 0], angular_velocity: [0, 0.6, 0]}
  - {t: 15.0, position: [0, 0, 1.5], quat_wxyz: [-1, 0, 0, 0], angular_velocity: [0, 0, 0]}
  - {t: 17.0, position: [0, 0, 1.5], quat_wxyz: [1, 0, 0, 0]}
