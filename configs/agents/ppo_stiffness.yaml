# PPO as ppo.yaml, trained with the environment stiffness drawn per episode (log-uniform 1,000-200,000 N/m)
# for the stiffness study (Kazerooni; docs/protocol.md, "Stiffness study"). The preview stays scaled by the
# nominal 13,850 N/m.
# Trained on seeded Random contours (straight runs, arcs, convex and concave corners) with the
# tangential speed drawn per episode from tangential_speed_range (m/s), so one agent serves all
# speeds; evaluated on the paper's tasks (Straight, Step, Curved), which it never sees in training.
# Floats are written with a decimal point (3.0e-4): PyYAML reads 3e-4 as a string.
algo: ppo
env_id: EdgeFollow/Random-v0
env_kwargs:
  backend: model
  preview_steps: 5
  history: 4
  tangential_speed_range: [0.015, 0.12]  # m/s
  stiffness_range: [1000.0, 200000.0]  # N/m, true K_t per episode (log-uniform)
n_envs: 128
n_timesteps: 1000000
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
# Training-only reward shaping r - 0.5 (a_k - a_{k-1})^2: without it PPO learns a command that flips sign
# every period (rms change 50 mm/s per step on Curved at 20 mm/s, vs 14 mm/s with it); evaluation and
# the logged returns use the env's reward.
action_rate_penalty: 0.5
normalize: true
norm_reward: false
clip_obs: 10.0
eval_env_id: EdgeFollow/Curved-v0
eval_env_kwargs:
  tangential_speed: 0.020  # m/s
eval_freq: 500000
n_eval_episodes: 4
checkpoint_freq: 1000000
