# edgefollow tune: best of 10 trials: trial 9, objective 0.3958; merge into the config (agent in trials/9/)
hyperparams:
  learning_rate: 0.0002821685195976612
  ent_coef: 1.0184654284255824e-05
  n_epochs: 20
  gamma: 0.95
  gae_lambda: 0.8603149633349099
  clip_range: 0.1
action_rate_penalty: 0.42876870094576613
policy_kwargs:
  log_std_init: -2.7290518715550993
  net_arch:
  - 128
  - 128
