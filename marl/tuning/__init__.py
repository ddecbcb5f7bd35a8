"""``marl tune``: Optuna searches over the learners' hyperparameters and ``prompt_config`` (the ray extra)."""
