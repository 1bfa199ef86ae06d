# PPO hyperparameters (see baselines/rl/hyperparams.py for the keys).
#
# Why these values:
# - log_std_init -2 (std 0.14): at full torque the robot gains 11 m/s in one 0.5 s step
#   (README, "Robot"), while tracking needs |a| ~ 0.1; SB3's default std of 1 makes almost every
#   exploratory episode leave the arena within a few steps.
# - gamma 0.98: a horizon of ~50 steps (25 s), half a lemniscate lap; errors a few seconds ahead
#   matter, the end of the lap does not.
# - 4 copies x 512 steps per update (20 lemniscate episodes), minibatches of 256, 10 epochs:
#   SB3's defaults otherwise. PPO runs at ~4 k steps/s here, so 1 M steps take ~5 min.
# - net_arch 64-64: enough for a 21-input tracking law, and a small shipped file.
default:
  timesteps: 1000000
  n_envs: 4
  normalize: true
  eval_freq: 20000
  checkpoint_freq: 250000
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -2.0

# The obstacle ids: train without ending the episode on contact (the collision term, -10 per
# step in contact, still applies), so that a collision is a cost to reduce by steering around
# rather than an episode end to flee. With termination, SAC's first LemniscateObstacle-v0 run
# (60 k steps) learnt to back away from the obstacle and lose the reference (MSE x 1.3 m²).
# Evaluation, during training and after, uses the dev scenarios of the comparison derived from
# the id (eval_on: dev, the default), which do terminate.
#
# And warm-start from the shipped model of the same path without the obstacle (init_from): the
# reference runs through the obstacle, so from scratch the agent meets the collision penalty
# before it can track, and SAC's first run without termination (35 k steps) still ended up
# about 1 m from the path (MSE x 1.3 m²). Starting from a tracker, it only has to learn the
# detour. The model of the plain id must be trained and shipped first.
#
# Fine-tuning drifts (see sac.yaml), so the model shipped is the best evaluation of the run
# (keep: best; a collision or an early end ranks below any clean run, then the MSE sum),
# selected on the dev scenarios derived from the id, 2 episodes each (eval_episodes: 2).
# zero_unseen (the readings, which never varied on the path without the obstacle, start with
# zero weights, so that the network starts as the tracker it was) is set where, without it,
# not one evaluation of the run was collision-free: PPO on LemniscateObstacle-v0 (every
# evaluation of its first run, 1 M steps, collided).
gym_cnc/LemniscateObstacle-v0:
  env_kwargs: {terminate_on_collision: false}
  init_from: gym_cnc/Lemniscate-v0
  eval_episodes: 2
  keep: best
  zero_unseen: true
gym_cnc/SquareObstacle-v0:
  env_kwargs: {terminate_on_collision: false}
  init_from: gym_cnc/Square-v0
  eval_episodes: 2
  keep: best

# RandomTracking-v0: twice the steps for the variety (PPO is cheap per step), every dev
# scenario, and no collision termination in the training copies, as for the obstacle ids.
gym_cnc/RandomTracking-v0:
  timesteps: 2000000
  eval_freq: 50000
  eval_episodes: 2
  checkpoint_freq: 500000
  env_kwargs: {terminate_on_collision: false}
