# `edgefollow evaluate --quick` (evaluation/config.py: quick_config()); a smoke test, not a benchmark result.
controllers: [standard, fdp]
tasks: [straight, step]
backend: model
preview_steps: 5
preview_model: geometry
path_controllers: [fdp]
seeds: [0, 1]
trace_speed_m_s: 0.020
trace_seed: 0
sweep_speeds_m_s: [0.020, 0.060]
search:
  start_m_s: 0.020
  coarse_step_m_s: 0.020
  resolution_m_s: 0.001
  maximum_m_s: 0.120
  low_speeds_m_s: [0.002, 0.005]
  probe_above: 3
preview_study:
  enabled: true
  controllers: [fdp]
  tasks: [step]
  preview_steps: [0, 5]
  seeds: [0]
env_options: {}
training_seeds: [0, 1, 2, 3, 4]
reference_controller: fdp
