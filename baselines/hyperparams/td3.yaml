# TD3 hyperparameters (see baselines/rl/hyperparams.py for the keys).
#
# Why these values:
# - The same budget, networks, learning rate and horizon as sac.yaml, so that the two
#   off-policy methods differ only in the algorithm.
# - action_noise_std 0.05 (normalised units, i.e. 0.0125 N·m): the robot gains 11 m/s per step
#   at full torque, so exploration noise must be small (std 0.05 on each wheel still moves v by
#   ~0.4 m/s, one sigma, in one step, against the lemniscate's 0.1-0.3 m/s).
default:
  timesteps: 60000
  n_envs: 1
  normalize: true
  eval_freq: 5000
  checkpoint_freq: 20000
  action_noise_std: 0.05
  learning_rate: 1.0e-3
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs:
    net_arch: [64, 64]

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
# Fine-tuning is unstable. With a fresh replay buffer of the tracker's own transitions the
# critic soon over-fits them and the policy collapses: SAC on LemniscateObstacle-v0 (lr 1e-4,
# the buffer pre-filled with 2 k steps of the warm-started policy) evaluated at MSE 0.0077,
# 0.026 m², 0.017 rad², no collision, 10 cm clearance after 2 k steps and was 2 m off the path
# by 3 k; SB3's uniform-random warm-up (learning_starts) instead drives the tracker off at
# once. So: prefill 2 k steps of the policy's own actions, learn from the first step at
# lr 1e-4, a short run (10 k steps) evaluated every 1 k, and ship the best evaluation
# (keep: best; a collision or an early end ranks below any clean run, then the MSE sum),
# selected on the dev scenarios derived from the id, 2 episodes each (eval_episodes: 2).
# zero_unseen (the readings, which never varied on the path without the obstacle, start with
# zero weights, so that the network starts as the tracker it was) is set where, without it,
# not one evaluation of the run was collision-free: TD3 on SquareObstacle-v0, whose obstacle is in
# the readings from the first step (0.3 m ahead of the start).
gym_cnc/LemniscateObstacle-v0:
  env_kwargs: {terminate_on_collision: false}
  init_from: gym_cnc/Lemniscate-v0
  timesteps: 10000
  eval_freq: 1000
  prefill: 2000
  learning_starts: 0
  learning_rate: 1.0e-4
  eval_episodes: 2
  keep: best
gym_cnc/SquareObstacle-v0:
  env_kwargs: {terminate_on_collision: false}
  init_from: gym_cnc/Square-v0
  timesteps: 10000
  eval_freq: 1000
  prefill: 2000
  learning_starts: 0
  learning_rate: 1.0e-4
  eval_episodes: 2
  keep: best
  zero_unseen: true

# As in sac.yaml: more steps for the variety of RandomTracking-v0, every dev scenario, and
# no collision termination in the training copies.
# The first 150 k-step runs (keep: last) left the arena on most of the comparison's scenarios
# (SAC clean on 6 of 18, TD3 on 7): twice the steps, and the best of the evaluations is
# shipped, evaluated on every dev scenario of the comparison, 2 episodes each (16 in all).
gym_cnc/RandomTracking-v0:
  timesteps: 300000
  eval_freq: 10000
  eval_episodes: 2
  checkpoint_freq: 100000
  env_kwargs: {terminate_on_collision: false}
  keep: best
