algo: sac
env_id: EdgeFollow/Random-v0
env_kwargs:
  backend: model
  history: 4
  preview_steps: 5
  tangential_speed_range:
  - 0.015
  - 0.12
n_envs: 16
n_timesteps: 300000
seed: 4
policy: MlpPolicy
policy_kwargs:
  log_std_init: -2.0
  net_arch:
  - 64
  - 64
hyperparams:
  batch_size: 256
  buffer_size: 300000
  gamma: 0.98
  gradient_steps: 2
  learning_rate: 0.001
  learning_starts: 5000
  tau: 0.02
  train_freq: 1
normalize: true
norm_reward: false
clip_obs: 10.0
eval_env_id: EdgeFollow/Curved-v0
eval_env_kwargs:
  tangential_speed: 0.02
eval_freq: 50000
n_eval_episodes: 4
checkpoint_freq: 100000
action_rate_penalty: 0.0
residual: false
residual_scale: 1.0
base_controller: standard
vec_env: auto
torch_threads: 1
progress_bar: false
tensorboard: true
verbose: 0
