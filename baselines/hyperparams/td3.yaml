# TD3 hyperparameters (see baselines/rl/hyperparams.py for the keys).
#
# Why these values (every check was scored on the dev scenarios that train.py evaluates on,
# eval_on: dev, never on a test one):
# - The same action mode, budget, networks, learning rate, horizon and selection rule as
#   sac.yaml (velocity mode, 12 k steps on the lemniscate, 40 k on the square; from scratch and
#   without collision termination on the obstacle paths, 40 k steps on both; keep: best on
#   dev), so that the two
#   off-policy methods differ only in the algorithm. These values were chosen for SAC, not
#   tuned for TD3.
# - action_noise_std 0.1 in normalised units: in velocity mode (gym_cnc/actions.py) that is a
#   commanded-speed noise of 0.04 m/s and a turn-rate noise of 0.15 rad/s, one sigma, small
#   against the references' 0.1-0.3 m/s and the 0.4 m/s, 1.5 rad/s command range. (The earlier
#   torque-mode models used 0.05, because ±1 there is a full wheel torque.)
default:
  timesteps: 12000
  n_envs: 1
  normalize: true
  eval_freq: 2000
  eval_episodes: 2
  checkpoint_freq: 4000
  keep: best
  env_kwargs: {action_mode: velocity}
  action_noise_std: 0.1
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

# What `python -m baselines.rl.sweep --algos td3 --envs gym_cnc/Lemniscate-v0 gym_cnc/Square-v0
# --seeds 0 1 2 3 4 --ship` kept (the best dev evaluation, 2 episodes per dev scenario):
# lemniscate θ MSE 0.0037-0.012 (x, y below 0.0015), square θ 0.05-0.16 (x, y 0.003-0.047):
# the square's corners need more than 12 k steps, as for SAC.
#
# The obstacle ids: as sac.yaml, from scratch and without ending the training episode on
# contact (the collision term, -10 per step in contact, still applies); the dev scenarios that
# choose the kept evaluation do terminate.
#
# SquareObstacle-v0: 40 k steps, as for SAC. The 15 k sweep kept seed 3 clean with θ MSE 0.19,
# seeds 1, 2 and 4 clean but off the path (θ 0.43-3.5) and seed 0 with a collision in 2 of 6
# dev episodes (no evaluation of that run was clean). Run to 40 k (`python -m
# baselines.rl.sweep --algos td3 --envs gym_cnc/SquareObstacle-v0 --seeds 0 1 2 3 4 --runs-dir
# runs --ship` with this file; the first 15 k steps are the 15 k run's), seeds 0, 3 and 4 kept
# clean dev evaluations at 40 k, 26 k and 34 k steps (MSE x 0.0034-0.019, y 0.0052-0.024,
# θ 0.051-0.14); seeds 1 and 2 kept the same evaluations as before (2 k and 8 k, θ 3.5 and
# 3.2): every later evaluation of seed 1 left the arena in all 6 dev episodes, and seed 2's
# failed at least one. The rule, which ranks any clean evaluation above one with a failure,
# keeps such evaluations; a run that never learns the task needs more than a longer budget.
#
# LemniscateObstacle-v0: 40 k steps too (was 15 k, whose seeds 0-4 kept four clean evaluations
# with θ MSE 0.17-0.44 and seed 1 a clean one at 2 k steps that did not track, θ 3.1). The same
# sweep command on this id, with this file, kept clean dev evaluations at 32 k, 24 k, 38 k
# and 40 k steps (seeds 0-3) with MSE x 0.0055-0.025, y 0.0099-0.048, θ 0.071-0.11; seed 4 kept
# its 10 k one (x 0.012, y 0.014, θ 0.44), as the 15 k run did: of its later evaluations only
# the 18 k one was clean, with a larger MSE sum.
# Square-v0: 40 k steps, as sac.yaml (chosen on SAC's seed 0). Seeds 0-4 kept dev θ
# 0.027-0.064, median 0.039, x and y 0.0026-0.019 (12 k: θ 0.05-0.16).
gym_cnc/Square-v0:
  timesteps: 40000
# Retrained with this file once the env checked contact over the whole period (the SAC
# command of sac.yaml's section, 170-189 s per run): every seed kept a clean dev evaluation
# (18 k, 40 k, 30 k, 32 k and 40 k steps) with MSE x 0.0042-0.069, y 0.0085-0.057, θ
# 0.041-0.20 (seed 4 now tracks: θ 0.041 against its 10 k one's 0.44).
# Randomised training episodes, which PPO and SAC train on for the obstacle ids (ppo.yaml),
# checked for TD3 by the same rule on dev and not adopted: `python -m baselines.rl.sweep
# --algos td3 --envs gym_cnc/LemniscateObstacle-v0 gym_cnc/SquareObstacle-v0 --seeds 0 1 2 3 4`
# with `randomize` added to both ids' env_kwargs (190-340 s per run, the machine shared), median
# over the seeds of the kept dev evaluation's MSE (x, y, θ; sum): LemniscateObstacle-v0 fixed
# (0.018, 0.014, 0.10; 0.13), randomised (0.043, 0.046, 1.08; 1.11): heading errors near π,
# tracking backwards; SquareObstacle-v0 fixed (0.40, 0.45, 0.39; 1.36), randomised (0.24, 0.47,
# 0.38; 1.22), seeds 2-4 off the path either way and seeds 2 and 4 failing dev episodes. Sum of
# the two medians 2.33 against the fixed episodes' 1.49: fixed.
# eval_episodes 10 on both obstacle ids (was 2), as sac.yaml and by its rule (failed dev
# episodes first, then the median MSE sum): `python -m baselines.rl.sweep --algos td3 --envs
# gym_cnc/SquareObstacle-v0 gym_cnc/LemniscateObstacle-v0 --seeds 0 1 2 3 4` with this file
# (211-298 s per run; the same training, its returns equal to the bit), each kept model scored
# on the comparison's 10 episodes of every dev scenario of its id, against those kept on 2
# (failed episodes; median MSE x + y + θ):
#   SquareObstacle-v0: 36 of 200 against 41 (2.21 against 1.32): seed 1 now keeps a clean
#   evaluation that does not track (θ 3.5; the one kept on 2 failed 5 of 40), seeds 2 and 4
#   the same failing ones as before (27 and 8 of 40): no evaluation of theirs is clean.
#   LemniscateObstacle-v0: 2 of 150 against 9 (0.27 against 0.15).
# Fewer failures: 10 episodes, at the cost of tracking; the rule ranks failures first.
# 80 k steps on both obstacle ids (was 40 k): at 40 k seeds 1, 3 and 4 of the square kept
# evaluations off the path and the dev returns of seeds 0 and 1 were still rising. The same
# sweep command with this file (236-587 s per run, the machine shared; the first 40 k steps
# are the 40 k run's), each kept model scored on the comparison's 10 episodes of every dev
# scenario of its id as above (`python -m baselines.rl.devcheck --algo td3 --env ID --root
# RUNS_DIR`: failed episodes; median over the seeds of the mean MSE x + y + θ of the completed
# ones):
#   SquareObstacle-v0: 37 of 200 against 36 (0.15 against 2.36): seeds 1 and 3 now keep
#   evaluations that track (54 k and 80 k steps, MSE x + y + θ 0.15 and 0.059 against 4.5 and
#   1.3), seed 1 failing 1 episode; seeds 0, 2 and 4 keep the same evaluations as at 40 k
#   (seeds 2 and 4 failing 27 and 8 of 40: no later evaluation of theirs is clean).
#   LemniscateObstacle-v0: 0 of 150 against 2 (0.11 against 0.27).
# 37 of 350 failed episodes against 38, and the lower MSE on both ids: 80 k.
# Exploration noise std 0.2 (SquareObstacle-v0's, below) checked on LemniscateObstacle-v0 too
# and not adopted (2026-12-24): the same sweep command with action_noise_std 0.2 in this section
# (180-215 s per run), scored as above: 1 of 150 dev episodes failed against 0, median MSE
# x + y + θ 0.134 against 0.11 (seeds 0 and 4 keep evaluations with θ 1.74 and 0.41: headings
# near π off the reference's). 0.1 stays here.
gym_cnc/LemniscateObstacle-v0:
  timesteps: 80000
  eval_episodes: 10
  env_kwargs: {action_mode: velocity, terminate_on_collision: false}
# SquareObstacle-v0 retrained with this file once the env checked contact over the whole
# period (`python -m baselines.rl.sweep --algos td3 sac --envs gym_cnc/SquareObstacle-v0
# --seeds 0 1 2 3 4 --ship`, 166-186 s per run): kept dev MSE x 0.0039 and 0.032 (seeds 0, 1,
# clean), 0.91, 0.40 and 0.47 (seeds 2-4; seeds 2 and 4 failing 67 % and 33 % of those dev
# episodes).
# 160 k steps on SquareObstacle-v0 (was 80 k; tried on this id only, whose seeds 2 and 4 never
# kept a clean evaluation): the same sweep command with this file (596-682 s per run), scored
# by `python -m baselines.rl.devcheck --algo td3 --env gym_cnc/SquareObstacle-v0 --root
# RUNS_DIR`: 32 of 200 dev episodes failed against 37, median MSE x + y + θ 0.158 against
# 0.15. Seed 1 keeps a later evaluation (0 of 40 failed against 1), seed 3 one that tracks
# better (0.045 against 0.059), seed 4 one at 4 of 40 failed against 8 (still off the path,
# 0.39); seeds 0 and 2 keep the same evaluations as at 80 k, seed 2 failing 27 of 40: none of
# its 80 evaluations is clean. Failures first: 160 k.
# Exploration noise std 0.2 on SquareObstacle-v0 (was the default's 0.1; 2026-12-24). Seed 2's
# evaluations all ended early off the path (dev return ~7 against ~50-57 for the seeds that
# track): a policy that never found the way round the obstacle, which more steps did not
# change; SAC, whose exploration is its stochastic policy, kept every seed clean on this id.
# The same sweep command with action_noise_std 0.2 in this section (574-729 s per run, two at
# once), scored as above: 2 of 200 dev episodes failed against 32 (seeds 0-4: 0, 0, 0, 0, 2
# against 1, 0, 27, 0, 4), median MSE x + y + θ 0.072 against 0.158; seed 1 still lags the
# reference (MSE x 0.31), seed 2 tracks (0.072). Failures first: 0.2.
gym_cnc/SquareObstacle-v0:
  timesteps: 160000
  eval_episodes: 10
  env_kwargs: {action_mode: velocity, terminate_on_collision: false}
  action_noise_std: 0.2

# RandomTracking-v0 in velocity mode, as sac.yaml's section (100 k steps, evaluated every 5 k
# on every dev scenario of the comparison, 2 episodes each, checkpoints every 10 k, keep: best,
# no collision termination) with the velocity-mode noise of the default section. The
# torque-mode seed-0 model shipped before (300 k steps, noise 0.05) failed at least 25 % of
# the dev episodes in every evaluation. `python -m baselines.rl.sweep --algos td3 --envs
# gym_cnc/RandomTracking-v0 --seeds 0 1 2 3 4` with this file kept (dev MSE x, y, θ): seed 0
# 95 k, clean (0.016, 0.0078, 0.040: its only clean evaluation); seed 1 90 k, 2 of 16 episodes
# failed, as its best (none of its evaluations was clean; 0.0040, 0.0069, 0.024); seed 2 90 k,
# clean (0.0025, 0.0043, 0.056); seed 3 90 k, clean (0.0030, 0.0039, 0.027: its only clean
# evaluation); seed 4 60 k, clean (0.0096, 0.011, 0.18: of its three clean ones, at 55 k,
# 60 k and 100 k, the lowest MSE). The other evaluations failed 6-75 % of the dev episodes.
gym_cnc/RandomTracking-v0:
  timesteps: 100000
  eval_freq: 5000
  eval_episodes: 2
  checkpoint_freq: 10000
  env_kwargs: {action_mode: velocity, terminate_on_collision: false}
  keep: best
