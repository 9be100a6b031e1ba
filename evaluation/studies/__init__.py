"""What runs evaluations: hyperparameter search (``edgefollow tune``) and recipe ablations (``edgefollow ablation``).

Both train agents (:mod:`edgefollow.agents`) and score them with the evaluation (:mod:`edgefollow.evaluation`),
so they sit above both: nothing below imports this package.
"""
