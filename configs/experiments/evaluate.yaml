# `edgefollow evaluate` defaults (evaluation/config.py: EvaluateConfig()); a test keeps the two equal.
# SI units: speeds in m/s. Write floats with a decimal point (PyYAML reads 3e-4 as a string).
controllers: [standard, fep, fdp, compliance, mpc, ppo, ppo_robust, ppo_adaptive]  # agents over 5 training seeds
tasks: [straight, step, curved, random]
backend: pybullet         # the PUMA 560 in PyBullet; "model" for the planar model
preview_steps: 5          # N_p of the leaderboard runs (Yong §4.2)
preview_model: geometry   # the paper's preview window (docs/design.md §2); "path": the force-estimated tangent
path_controllers: [fep, fdp]  # also run with the path window, reported beside the default rows
seeds: [0, 1, 2, 3, 4]    # tolerable speed = success on every one of these
trace_speed_m_s: 0.020    # Yong Figs. 5-7, 10-12, 14-16; leaderboard rms
trace_seed: 0
sweep_speeds_m_s: [0.010, 0.020, 0.030, 0.040, 0.050, 0.060, 0.070, 0.080, 0.090, 0.100]  # Figs. 8, 17
search:
  start_m_s: 0.010
  coarse_step_m_s: 0.010
  resolution_m_s: 0.001
  maximum_m_s: 0.500      # the cap: the shortest paper contour in 10 control periods; "≥ 500" if reached
  low_speeds_m_s: [0.002, 0.005]  # must be passed too (else tolerable speed 0, reported)
  probe_above: 3          # coarse speeds run above the first failure (non-monotone results are reported)
preview_study:
  enabled: true
  controllers: [fep, fdp]
  tasks: [step, curved]
  preview_steps: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
  seeds: [0, 1, 2]        # fewer seeds: keeps the full run within 15 min on PyBullet
env_options: {}           # extra env kwargs for every run, e.g. {friction: 0.1}
training_seeds: [0, 1, 2, 3, 4]  # zoo agents named without @seed run once per training seed (IQM + interval)
reference_controller: fdp # the probability of improvement is over this controller
