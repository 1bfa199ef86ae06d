"""Stable-Baselines3 baselines: hyperparameters, training (``train.py``) and trained policies."""
