"""Controllers for gym-cnc: the paper's scripted cognitive neural controller and RL baselines."""

from baselines.policies import make_policy

__all__ = ["make_policy"]
