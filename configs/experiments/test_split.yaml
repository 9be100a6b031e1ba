# The generalization study of `edgefollow evaluate --protocol full` (stage 3; evaluation/config.py:
# full_protocol()); a test keeps the two equal. `edgefollow evaluate --config configs/experiments/test_split.yaml
# --out results/test_split` runs it alone. Random is the agents' train split; the test split's contours
# (EdgeFollow/Test-v0, envs/test_split.py) are outside its support.
controllers: [standard, fep, fdp, compliance, ppo, ppo_robust, ppo_adaptive, ppo_residual, sac, ppo_stiffness]  # agents over 5 training seeds
tasks: [random, "test:sharp_convex", "test:sharp_concave", "test:small_radius", "test:wave", "test:zigzag",
        "test:castellated", "test:mixed"]
backend: model            # 7 contours + Random x 30 agent-settings would take hours on PyBullet
preview_steps: 5
preview_model: geometry
path_controllers: [fdp, ppo_path]
seeds: [0, 1, 2]          # each speed: 7 contours x 3 seeds
trace_speed_m_s: 0.020
trace_seed: 0
sweep_speeds_m_s: []      # no rms-vs-speed sweep: tolerable speeds and the rms at 20 mm/s
search:
  start_m_s: 0.010
  coarse_step_m_s: 0.010
  resolution_m_s: 0.001
  maximum_m_s: 0.500
  low_speeds_m_s: [0.002, 0.005]
  probe_above: 3
preview_study:
  enabled: false
env_options: {}
training_seeds: [0, 1, 2, 3, 4]
reference_controller: fdp
