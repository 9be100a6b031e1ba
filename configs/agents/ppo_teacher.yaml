# Teacher of a teacher-student pair (RMA, Kumar et al. 2021; Lee et al. 2020): ppo_adaptive's env (residual on
# FDP, 16 periods of history, every robustness axis drawn per episode) with the episode's true physics in the
# ACTOR's input too (privileged_actor: agents/privileged.py's columns: log10 K_t, mu, noise std, bias force,
# delay, log10 v_d), and no curriculum (the student is distilled on the full ranges).
# A teacher is NOT a benchmark agent (LearnedController refuses it): distill a student from it with
#   edgefollow distill --teacher runs/ppo_teacher_seed0 --out runs/ppo_student_seed0
# and evaluate the student. agents/teacher.py runs the teacher on a task's known (nominal) physics.
# Never trained on the paper's tasks or on EdgeFollow/Test-v0.
# Floats are written with a decimal point (3.0e-4): PyYAML reads 3e-4 as a string.
algo: ppo
env_id: EdgeFollow/Random-v0
env_kwargs:
  backend: model
  preview_steps: 5
  history: 16
  tangential_speed_range: [0.002, 0.5]  # m/s
  tangential_speed_draw: log-uniform
  stiffness_range: [1000.0, 200000.0]  # N/m, true K_t per episode (log-uniform)
  friction_range: [0.0, 0.2]
  force_noise_std_range: [0.0, 0.3]  # N
  bias_force_range: [8.0, 16.0]  # N
  measurement_delay_range: [0, 3]  # periods
n_envs: 128
n_timesteps: 2621440  # 320 rollouts of 128 x 64
seed: 0
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
  activation_fn: tanh
  log_std_init: -2.0  # initial action std 0.14 (14 mm/s)
hyperparams:
  n_steps: 64
  batch_size: 2048
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
action_rate_penalty: 0.5  # training-only reward shaping r - 0.5 (a_k - a_{k-1})^2, as ppo.yaml
normalize: true
norm_reward: false
clip_obs: 10.0
residual: true
residual_scale: 0.5
base_controller: fdp
privileged_actor: true
eval_env_id: EdgeFollow/Curved-v0
eval_env_kwargs:  # the nominal Curved task, whose physics the teacher is told
  tangential_speed: 0.020  # m/s
  stiffness_range: null
eval_freq: 0
n_eval_episodes: 4
checkpoint_freq: 0
