# Adaptive residual agent: PPO learns a bounded correction on FDP (Yong's preview controller), with a long
# memory, a privileged critic and a widening curriculum over every robustness axis.
# - residual on FDP: action = FDP's + 0.5 x the learned one (agents/wrappers.py); FDP's filter state is carried
#   by the saved agent. The base puts a floor under the low speeds and the robustness.
# - memory: 16 past force errors and commands (history: 16), from which the actor can tell the sensor delay
#   and the contact stiffness apart (docs/results.md, "Which history identifies the plant").
# - privileged critic (agents/privileged.py): the value function also reads the episode's true K_t, mu, sensor
#   noise, bias force, delay and speed; the actor and the saved agent read the benchmark's observation only.
# - curriculum (agents/curriculum.py): every axis starts at its nominal value (the speed at ppo's 15-120 mm/s)
#   and each end of its range steps out towards the ranges below (ppo_robust's) only while the episodes pinned
#   at that end succeed as often as the rest (threshold 1.0); the ranges' history is in curriculum.csv.
# Never trained on the paper's tasks or on EdgeFollow/Test-v0.
# Floats are written with a decimal point (3.0e-4): PyYAML reads 3e-4 as a string.
algo: ppo
env_id: EdgeFollow/Random-v0
env_kwargs:
  backend: model
  preview_steps: 5
  history: 16
  tangential_speed_range: [0.002, 0.5]  # m/s, the curriculum's target
  tangential_speed_draw: log-uniform
  stiffness_range: [1000.0, 200000.0]  # N/m, true K_t per episode (log-uniform)
  friction_range: [0.0, 0.2]
  force_noise_std_range: [0.0, 0.3]  # N
  bias_force_range: [8.0, 16.0]  # N
  measurement_delay_range: [0, 3]  # periods
n_envs: 128
n_timesteps: 3014656  # 368 rollouts of 128 x 64, ppo_robust's budget (6.0 M widened further but held less: docs/results.md)
seed: 0
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
  activation_fn: tanh
  log_std_init: -2.0  # initial action std 0.14 (14 mm/s): exploring with std 1 saturates the actuator
hyperparams:
  n_steps: 64
  batch_size: 2048
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
# Training-only reward shaping r - 0.5 (a_k - a_{k-1})^2, as ppo.yaml.
action_rate_penalty: 0.5
normalize: true
norm_reward: false
clip_obs: 10.0
residual: true
residual_scale: 0.5
base_controller: fdp
privileged_critic: true
curriculum:
  axes: [tangential_speed, stiffness, friction, force_noise_std, bias_force, measurement_delay]
  start:
    tangential_speed: [0.015, 0.12]  # m/s, ppo's range
  steps: 6  # from the start to the target, per end of a range (the delay: whole periods)
  boundary_share: 0.5  # of the resets pinned to one open end
  window: 32  # pinned episodes per decision
  threshold: 1.0  # widen when the pinned episodes succeed at least as often as the unpinned ones
eval_env_id: EdgeFollow/Curved-v0
eval_env_kwargs:  # the nominal Curved task (the draws are training-only; null drops the stiffness draw)
  tangential_speed: 0.020  # m/s
  stiffness_range: null
eval_freq: 1000000
n_eval_episodes: 4
checkpoint_freq: 0  # a curriculum run cannot resume from a checkpoint (its ranges are not saved)
