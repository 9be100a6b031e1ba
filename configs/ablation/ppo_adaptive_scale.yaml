# The residual's scale alpha of the adaptive recipe (configs/agents/ppo_adaptive.yaml, alpha = 0.5): the applied
# action is FDP's + alpha x the learned one, so alpha bounds how far the agent may leave FDP.
#   edgefollow ablation --spec configs/ablation/ppo_adaptive_scale.yaml --runs runs/ablation_adaptive --out results/ablation_adaptive_scale
base: configs/agents/ppo_adaptive.yaml
seeds: [0]  # one seed per scale (the budget of this machine); the parts ablation has three
overrides:
  - progress_bar=false
  - n_timesteps=3014656
variants:
  full:  # alpha = 0.5
    zoo: ppo_adaptive
  scale_0.2:
    overrides: [residual_scale=0.2]
  scale_1.0:
    overrides: [residual_scale=1.0]
