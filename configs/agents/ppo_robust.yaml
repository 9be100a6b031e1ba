# Robust reference agent: PPO as ppo.yaml, trained on what the benchmark scores. Every episode of the
# seeded Random contours draws (from its seed) the tangential speed log-uniformly from 2 to 500 mm/s (the
# speed search's whole range, where ppo saw 15-120 mm/s; a uniform draw did worse on Straight and Curved,
# see the ablation in docs/results.md), the true contact stiffness log-uniformly from
# 1,000 to 200,000 N/m (the robustness suite's grid; the preview stays scaled by the nominal 13,850 N/m),
# and uniformly the friction (mu 0-0.2), the sensor noise (0-0.3 N, 3x the default), the bias force
# (8-16 N) and the sensor delay (0-3 periods): randomize what the evaluation varies (Peng et al. 2018).
# The observation's history (4 past force errors and commands) is the policy's memory for the delay.
# Never trained on the paper's tasks or on EdgeFollow/Test-v0.
# Floats are written with a decimal point (3.0e-4): PyYAML reads 3e-4 as a string.
algo: ppo
env_id: EdgeFollow/Random-v0
env_kwargs:
  backend: model
  preview_steps: 5
  history: 4
  tangential_speed_range: [0.002, 0.5]  # m/s
  tangential_speed_draw: log-uniform  # 2 and 500 mm/s both seen
  stiffness_range: [1000.0, 200000.0]  # N/m, true K_t per episode (log-uniform)
  friction_range: [0.0, 0.2]
  force_noise_std_range: [0.0, 0.3]  # N
  bias_force_range: [8.0, 16.0]  # N
  measurement_delay_range: [0, 3]  # periods
n_envs: 128
n_timesteps: 3014656  # 368 rollouts of 128 x 64 (training times per seed: agents/zoo/README.md)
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
eval_env_id: EdgeFollow/Curved-v0
eval_env_kwargs:  # the nominal Curved task (the draws are training-only; null drops the stiffness draw)
  tangential_speed: 0.020  # m/s
  stiffness_range: null
eval_freq: 500000
n_eval_episodes: 4
checkpoint_freq: 1000000
