# SAC hyperparameters in RL Baselines3 Zoo's format, one section per env id.
# Generated from baselines/hyperparams/sac.yaml by python -m baselines.rl.zoo;
# do not edit (tests/test_zoo.py checks that this file is what it writes).
#
# Left out, as a comment under each id that sets them:
# - init_from, keep, eval_on, zero_unseen, prefill, vec_env: Zoo has no equivalent
#   (see baselines/rl/hyperparams.py for what they do in train.py);
# - eval_freq (--eval-freq), eval_episodes (--eval-episodes), checkpoint_freq (--save-freq):
#   Zoo sets them on the command line, for the whole run.
# normalize is baselines.rl.training's VecNormalize: observations only, clipped at 10.

gym_cnc/Lemniscate-v0:
  # left out: keep: "best"
  # left out: eval_freq: 2000
  # left out: eval_episodes: 2
  # left out: checkpoint_freq: 4000
  n_timesteps: 40000
  policy: MlpPolicy
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {action_mode: velocity}
  learning_rate: 0.001
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: dict(net_arch=[64, 64])

gym_cnc/LemniscateObstacle-v0:
  # left out: keep: "best"
  # left out: eval_freq: 2000
  # left out: eval_episodes: 10
  # left out: checkpoint_freq: 4000
  n_timesteps: 80000
  policy: MlpPolicy
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs:
    action_mode: velocity
    terminate_on_collision: false
    randomize:
      disturbance_phase: true
      disturbance_scale: [0.5, 1.5]
      start_offset: [0.03, 0.03, 0.05]
  learning_rate: 0.001
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: dict(net_arch=[64, 64])

gym_cnc/Square-v0:
  # left out: keep: "best"
  # left out: eval_freq: 2000
  # left out: eval_episodes: 2
  # left out: checkpoint_freq: 4000
  n_timesteps: 40000
  policy: MlpPolicy
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {action_mode: velocity}
  learning_rate: 0.001
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: dict(net_arch=[64, 64])

gym_cnc/SquareObstacle-v0:
  # left out: keep: "best"
  # left out: eval_freq: 2000
  # left out: eval_episodes: 10
  # left out: checkpoint_freq: 4000
  n_timesteps: 80000
  policy: MlpPolicy
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs:
    action_mode: velocity
    terminate_on_collision: false
    randomize:
      disturbance_phase: true
      disturbance_scale: [0.5, 1.5]
      start_offset: [0.03, 0.03, 0.05]
  learning_rate: 0.001
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: dict(net_arch=[64, 64])

gym_cnc/Tracking-v0:
  # left out: keep: "best"
  # left out: eval_freq: 2000
  # left out: eval_episodes: 2
  # left out: checkpoint_freq: 4000
  n_timesteps: 12000
  policy: MlpPolicy
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {action_mode: velocity}
  learning_rate: 0.001
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: dict(net_arch=[64, 64])

gym_cnc/RandomTracking-v0:
  # left out: keep: "best"
  # left out: eval_freq: 5000
  # left out: eval_episodes: 2
  # left out: checkpoint_freq: 10000
  n_timesteps: 100000
  policy: MlpPolicy
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {action_mode: velocity, terminate_on_collision: false}
  learning_rate: 0.001
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: dict(net_arch=[64, 64])
