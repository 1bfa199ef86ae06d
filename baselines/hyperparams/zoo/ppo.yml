# PPO hyperparameters in RL Baselines3 Zoo's format, one section per env id.
# Generated from baselines/hyperparams/ppo.yaml by python -m baselines.rl.zoo;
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
  # left out: vec_env: "numpy"
  # left out: eval_freq: 20000
  # left out: eval_episodes: 2
  # left out: checkpoint_freq: 200000
  n_timesteps: 600000
  policy: MlpPolicy
  n_envs: 64
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {action_mode: velocity}
  n_steps: 32
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: dict(net_arch=[64, 64], log_std_init=-1.0)

gym_cnc/LemniscateObstacle-v0:
  # left out: keep: "best"
  # left out: vec_env: "numpy"
  # left out: eval_freq: 10000
  # left out: eval_episodes: 2
  # left out: checkpoint_freq: 50000
  n_timesteps: 150000
  policy: MlpPolicy
  n_envs: 32
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs:
    action_mode: velocity
    terminate_on_collision: false
    randomize:
      disturbance_phase: true
      disturbance_scale: [0.5, 1.5]
      start_offset: [0.03, 0.03, 0.05]
  n_steps: 64
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: dict(net_arch=[64, 64], log_std_init=-1.0)

gym_cnc/Square-v0:
  # left out: keep: "best"
  # left out: vec_env: "numpy"
  # left out: eval_freq: 80000
  # left out: eval_episodes: 2
  # left out: checkpoint_freq: 800000
  n_timesteps: 2400000
  policy: MlpPolicy
  n_envs: 64
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {action_mode: velocity}
  n_steps: 32
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: dict(net_arch=[64, 64], log_std_init=-1.0)

gym_cnc/SquareObstacle-v0:
  # left out: keep: "best"
  # left out: vec_env: "numpy"
  # left out: eval_freq: 10000
  # left out: eval_episodes: 2
  # left out: checkpoint_freq: 50000
  n_timesteps: 150000
  policy: MlpPolicy
  n_envs: 32
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs:
    action_mode: velocity
    terminate_on_collision: false
    randomize:
      disturbance_phase: true
      disturbance_scale: [0.5, 1.5]
      start_offset: [0.03, 0.03, 0.05]
  n_steps: 64
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: dict(net_arch=[64, 64], log_std_init=-1.0)

gym_cnc/Tracking-v0:
  # left out: keep: "best"
  # left out: vec_env: "numpy"
  # left out: eval_freq: 20000
  # left out: eval_episodes: 2
  # left out: checkpoint_freq: 200000
  n_timesteps: 600000
  policy: MlpPolicy
  n_envs: 64
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {action_mode: velocity}
  n_steps: 32
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: dict(net_arch=[64, 64], log_std_init=-1.0)

gym_cnc/RandomTracking-v0:
  # left out: keep: "best"
  # left out: vec_env: "numpy"
  # left out: eval_freq: 50000
  # left out: eval_episodes: 2
  # left out: checkpoint_freq: 400000
  n_timesteps: 1600000
  policy: MlpPolicy
  n_envs: 64
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {action_mode: velocity, terminate_on_collision: false}
  n_steps: 32
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 0.0003
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: dict(net_arch=[64, 64], log_std_init=-1.0)
