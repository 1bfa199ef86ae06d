# SAC hyperparameters (see baselines/rl/hyperparams.py for the keys).
#
# Why these values:
# - One gradient step per environment step with 64-64 networks: SAC's cost here is the
#   gradient steps (~180 steps/s on one core), so 60 k steps take ~6 min. A trial run of 20 k
#   steps on Lemniscate-v0 already reached MSE 0.0033 m², 0.0023 m², 0.059 rad².
# - learning_rate 1e-3 (SB3's default is 3e-4), batch 256: a small, smooth task in a short
#   budget; a larger step is our choice, not a measured optimum.
# - gamma 0.98: a ~50-step (25 s) horizon, as for PPO.
# - learning_starts 2000: 20 random lemniscate episodes to fill the buffer first.
# - SAC's tanh-squashed Gaussian starts near zero torque and tunes its own entropy, so the
#   over-powered linear axis (see ppo.yaml) needs no special handling.
default:
  timesteps: 60000
  n_envs: 1
  normalize: true
  eval_freq: 5000
  checkpoint_freq: 20000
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

# A new reference, start offset and obstacles every episode: more steps (~25 min) for the
# variety, and the mean over the dev scenarios (eval_on: dev) rather than one episode. It has
# obstacles, so it trains without collision termination too (see below).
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
