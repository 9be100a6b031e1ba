# Ablation of the robust recipe (configs/agents/ppo_robust.yaml): each variant removes one ingredient and
# is trained over the same training seeds; `full` is the zoo's ppo_robust (its seeds 0-2, no training).
#   edgefollow ablation --spec configs/ablation/ppo_robust.yaml --runs runs/ablation --out results/ablation
# `overrides` apply to every trained variant (the budget: set n_timesteps to ppo_robust's own when comparing
# with `full`); a variant's overrides are edgefollow train's key=value strings, null removes a per-episode draw.
# The base already draws the speed log-uniformly, so that ingredient's variant is the uniform draw.
base: configs/agents/ppo_robust.yaml
seeds: [0, 1, 2]
overrides:
  - progress_bar=false
  - n_timesteps=3014656  # ppo_robust's own budget, so that `full` is the same recipe
variants:
  full:
    zoo: ppo_robust
  nominal_speeds:  # ppo's speed range, 15-120 mm/s (still drawn log-uniformly)
    overrides: ["env_kwargs.tangential_speed_range=[0.015, 0.12]"]
  no_delay:  # no sensor delay in training
    overrides: [env_kwargs.measurement_delay_range=null]
  no_physics:  # only the speed range: fixed stiffness, friction, noise, bias and delay
    overrides:
      - env_kwargs.stiffness_range=null
      - env_kwargs.friction_range=null
      - env_kwargs.force_noise_std_range=null
      - env_kwargs.bias_force_range=null
      - env_kwargs.measurement_delay_range=null
  uniform_speed:  # the speed range drawn uniformly in m/s (2-500 mm/s), not log-uniformly
    overrides: [env_kwargs.tangential_speed_draw=uniform]
