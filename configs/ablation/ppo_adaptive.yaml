# Ablation of the adaptive residual recipe (configs/agents/ppo_adaptive.yaml): each variant removes one part
# and is trained over the same training seeds at the same budget; `full` is the zoo's ppo_adaptive (seeds 0-2).
#   edgefollow ablation --spec configs/ablation/ppo_adaptive.yaml --runs runs/ablation_adaptive --out results/ablation_adaptive
# The residual's scale is swept in configs/ablation/ppo_adaptive_scale.yaml.
base: configs/agents/ppo_adaptive.yaml
seeds: [0, 1, 2]
overrides:
  - progress_bar=false
  - n_timesteps=3014656  # ppo_adaptive's own budget, so that `full` is the same recipe
variants:
  full:
    zoo: ppo_adaptive
  no_curriculum:  # every range from the first update (ppo_robust's draws)
    overrides: ["curriculum={}"]
  no_privileged_critic:  # the critic reads the observation only
    overrides: [privileged_critic=false]
  no_residual:  # PPO alone, no FDP under it
    overrides: [residual=false]
  short_history:  # the default memory of 4 periods
    overrides: [env_kwargs.history=4]
