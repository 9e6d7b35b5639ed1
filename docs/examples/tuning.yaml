# Tuning example (docs/campaigns.md "Tuning"): the singularity handling's phi_t and c_t and the
# attitude gain k_R against tracking RMS and energy, over the paper's five experiments with
# +5 % mass and gusts. `voliro-sim campaign docs/examples/tuning.yaml --out campaigns/tuning`
name: tuning-example
trajectories: [paper-translation, paper-rotation, paper-flip, paper-singular-translation, paper-cartwheel]
seeds: [0]
objectives: [pos_err_rms_m, energy_J]
flights:
  model_errors:
    mass: 0.05
  disturbances:
    gust_std_m_s: 0.3
tune:
  trials: 16
  params:
    VX_PHIT: {uniform: [5, 40]}
    VX_CT: {uniform: [2, 30]}
    VX_KR: {uniform: [100, 500]}
