algo: ppo
env_id: EdgeFollow/Random-v0
env_kwargs:
  backend: model
  bias_force_range:
  - 8.0
  - 16.0
  force_noise_std_range:
  - 0.0
  - 0.3
  friction_range:
  - 0.0
  - 0.2
  history: 16
  measurement_delay_range:
  - 0
  - 3
  preview_steps: 5
  stiffness_range:
  - 1000.0
  - 200000.0
  tangential_speed_draw: log-uniform
  tangential_speed_range:
  - 0.002
  - 0.5
n_envs: 128
n_timesteps: 3014656
seed: 4
policy: MlpPolicy
policy_kwargs:
  activation_fn: tanh
  log_std_init: -2.0
  net_arch:
  - 64
  - 64
hyperparams:
  batch_size: 2048
  clip_range: 0.2
  ent_coef: 0.0
  gae_lambda: 0.95
  gamma: 0.98
  learning_rate: 0.0003
  n_epochs: 5
  n_steps: 64
normalize: true
norm_reward: false
clip_obs: 10.0
eval_env_id: EdgeFollow/Curved-v0
eval_env_kwargs:
  stiffness_range: null
  tangential_speed: 0.02
eval_freq: 1000000
n_eval_episodes: 4
checkpoint_freq: 0
action_rate_penalty: 0.5
residual: true
residual_scale: 0.5
base_controller: fdp
privileged_critic: true
curriculum:
  axes:
  - tangential_speed
  - stiffness
  - friction
  - force_noise_std
  - bias_force
  - measurement_delay
  boundary_share: 0.5
  start:
    tangential_speed:
    - 0.015
    - 0.12
  steps: 6
  threshold: 1.0
  window: 32
vec_env: auto
torch_threads: 1
progress_bar: false
tensorboard: false
verbose: 0
