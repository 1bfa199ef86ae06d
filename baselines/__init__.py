"""Controllers for gym-cnc: the paper's scripted cognitive neural controller and RL baselines."""
