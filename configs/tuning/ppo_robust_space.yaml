# Search space of `edgefollow tune` for the robust PPO recipe (configs/agents/ppo_robust.yaml), as ppo_space.yaml (evaluation/studies/tune_space.py documents the format; docs/usage.md#tuning).
# A name is a key of the tuned config: an argument of its algorithm (hyperparams.<name>), of its policy
# (policy_kwargs.<name>), action_rate_penalty, or net_arch_width (every layer of net_arch at that width).
# The names are PPO's (configs/agents/ppo*.yaml); a SAC config needs its own space.
# Floats are written with a decimal point (1.0e-5): PyYAML reads 1e-5 as a string.
params:
  learning_rate: {low: 1.0e-5, high: 1.0e-3, log: true}
  ent_coef: {low: 1.0e-8, high: 1.0e-2, log: true}  # 1.0e-8 is the floor that stands for 0
  n_epochs: {low: 3, high: 20}
  gamma: {choices: [0.95, 0.98, 0.99, 0.995]}
  gae_lambda: {low: 0.8, high: 1.0}
  clip_range: {choices: [0.1, 0.2, 0.3]}
  action_rate_penalty: {low: 0.0, high: 1.0}
  log_std_init: {low: -3.0, high: -1.0}
  net_arch_width: {choices: [64, 128]}
# The objective: the fraction of episodes completed over every condition x task x speed x seed (model
# backend). 2 and 5 mm/s are the benchmark's low-speed checks; the higher speeds stand in for the
# tolerable-speed search.
objective:
  tasks: [straight, step, curved, random]
  seeds: [0, 1, 2]
  speeds_m_s: [0.002, 0.005, 0.020, 0.050, 0.080, 0.120, 0.200, 0.300]  # m/s: up to 2x FDP on every task and beyond
# Perturbed envs scored beside the nominal one (env overrides, one axis each, from the robustness suite).
objective_conditions:
  - {stiffness: 60000.0, preview_stiffness: 13850.0}  # N/m: beyond where the standard controller holds (43,000)
  - {friction: 0.2}
  - {measurement_delay: 2}  # control periods of sensor delay
  - {bias_force: 8.0}  # N
