# PPO hyperparameters (see baselines/rl/hyperparams.py for the keys).
#
# Why these values (every check below was scored on the dev scenarios, never on a test one):
# - action_mode velocity (gym_cnc/actions.py): the policy commands (v, omega) and a servo turns
#   the command into wheel torques. In the default torque mode a full action is 23 m/s² of
#   linear acceleration against reference speeds below 0.3 m/s: PPO learnt a bang-bang policy
#   (θ MSE 0.73 on the lemniscate after 1 M steps). In velocity mode, 150 k steps reach dev
#   lemniscate MSE (0.0001, 0.0014, 0.006) and, from scratch, dev lemniscate-obstacle
#   (0.002, 0.007, 0.03) without a collision (the square with its obstacle: see below).
# - log_std_init -1 (std 0.37 of the ±1 command range): SB3's default std of 1 learnt slower and
#   ended worse on the dev lemniscate at 50 k steps (θ 0.018 against 0.009).
# - gamma 0.98: a horizon of ~50 steps (25 s), half a lemniscate lap.
# - 64 copies x 32 steps per update (32 x 64 on the obstacle ids; 2048 steps either way, as
#   4 x 512 before), minibatches of 256, 10 epochs, SB3's defaults otherwise; the copies are
#   the rows of the numpy vector env (vec_env: numpy), where PPO trains ~2.3x faster than over
#   4 single envs (see "Many copies" below for the dev checks that chose them, and the steps
#   per id).
# - net_arch 64-64: enough for a 21-input tracking law, and a small shipped file.
# - Many copies (chosen on dev, 2026-12-24). The recipe before it was 4 single envs x 512 steps
#   per update (DummyVecEnv), 150 k steps (400 k on RandomTracking-v0). Five seeds of every id
#   were retrained with 32 copies x 64 steps on the numpy vector env, once with the same steps
#   and once with 4x as many (600 k, 1.6 M on RandomTracking-v0: about the old runs' wall time,
#   17-20 s per 150 k, 65-70 s per 600 k and 240-250 s per 1.6 M here), eval_freq and
#   checkpoint_freq scaled with the steps. Each kept model was scored by `python -m
#   baselines.rl.devcheck --algo ppo --env ID --root RUNS_DIR` (the comparison's 10 episodes of
#   every dev scenario of the id). Failed dev episodes, then the median over seeds 0-4 of the
#   mean MSE x + y + θ:
#     id                     4 x 512, 150 k/400 k   32 x 64, same steps   32 x 64, 4x steps
#     Lemniscate-v0          0 of 50, 0.0072        0 of 50, 0.0059       0 of 50, 0.0038
#     Square-v0              0 of 50, 0.018         0 of 50, 0.020        0 of 50, 0.015
#     LemniscateObstacle-v0  1 of 150, 0.031        0 of 150, 0.049       1 of 150, 0.028
#     SquareObstacle-v0      11 of 200, 0.11        9 of 200, 0.17        17 of 200, 0.046
#     RandomTracking-v0      70 of 450, 0.079       35 of 450, 0.105      19 of 450, 0.081
#   One recipe per group of ids, as the file is organised (the plain ids in default, the two
#   obstacle ids together, RandomTracking-v0), failed episodes first, then the MSE: 4x steps
#   for the plain ids (lower MSE, no failure either way) and RandomTracking-v0 (19 failures
#   against 35 and 70); the same 150 k steps for the obstacle ids (9 failures of 350 against 12
#   and 18; most of every column's failures are on dev-square-obstacle-torque-disturbed).
# - 64 copies x 32 steps (the same 2048 steps per update), checked the same way afterwards
#   (`python -m baselines.rl.devcheck`, five seeds, the steps above): Lemniscate-v0 0 of 50,
#   0.0037; Square-v0 0 of 50, 0.0145; LemniscateObstacle-v0 3 of 150, 0.036;
#   SquareObstacle-v0 18 of 200, 0.26; RandomTracking-v0 9 of 450, 0.081. By the same rule:
#   64 copies for the plain ids (no failure either way, MSE 0.0037 + 0.0145 against 0.0038 +
#   0.015: within what seeds differ by, but the rule takes it) and RandomTracking-v0 (9 failures
#   against 19); 32 copies stay on the two obstacle ids (9 of 350 against 21).
# - keep: best on the dev scenarios derived from the id (2 episodes each): an evaluation with a
#   collision or an early end ranks below any clean one, then the MSE sum.
# - Checked on dev and not adopted (seed 0, everything else as below; the square's MSE θ, which
#   its corners dominate, is above the RL target, a quarter of Table 1's 0.0317):
#   - Square-v0 with the reward's heading weight 1.0 instead of 0.25: best dev evaluation
#     (0.0018, 0.0022, 0.033) at 90 k steps, and worse from there to 150 k (θ 0.045), against
#     (0.0002, 0.0007, 0.022) for the shipped seed 0.
#   - Square-v0 with velocity mode's max_turn_rate 2.0 or 2.5 rad/s instead of 1.5 (full
#     differential torque turns at up to 2.2 rad/s²): best (0.0007, 0.0012, 0.018) and
#     (0.0009, 0.0015, 0.020), both at 90-100 k steps; one seed, within what seeds differ by.
#   - RandomTracking-v0 ending the training episode on contact, or the collision weight 50
#     instead of 10: the share of failed dev episodes over 25-250 k steps was 0-31 % and
#     0-31 %, against 0-50 % for the shipped seed 0 over 25-400 k; neither is cleaner.
#   - RandomTracking-v0 with the reward's proximity term on (reward_weights: {proximity: 1.0,
#     proximity_scale: 0.1}: up to -1 per step within 10 cm of an obstacle, gym_cnc/rewards.py),
#     five seeds, 400 k steps, under the whole-period contact check: 16.6 % of the dev episodes
#     of all 80 evaluations failed (17.5 % from 200 k on), against 17.5 % (18.3 %) for the same
#     five seeds without it. Every failure was a collision either way. Not cleaner.
default:
  timesteps: 600000
  n_envs: 64
  vec_env: numpy
  normalize: true
  eval_freq: 20000
  eval_episodes: 2
  checkpoint_freq: 200000
  keep: best
  env_kwargs: {action_mode: velocity}
  n_steps: 32
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.0

# Square-v0: 2.4 M steps (4x the default's 600 k), chosen on dev (2026-12-24). The square's
# MSE θ, which its corners dominate, stayed above the RL target (a quarter of Table 1's 0.0317)
# at 600 k. Five seeds retrained at 2.4 M steps (eval_freq and checkpoint_freq scaled with the
# steps; 141-153 s per run here), once on the id's fixed episode as the default trains and once
# on randomised episodes (the obstacle ids' `randomize` below), each kept model scored by
# `python -m baselines.rl.devcheck --algo ppo --env gym_cnc/Square-v0 --root RUNS_DIR` (10
# episodes of dev-square-large). Failed dev episodes; median over seeds 0-4 of the mean MSE
# x + y + θ; the seeds' MSE θ:
#   600 k, fixed (shipped before)   0 of 50, 0.0145; θ 0.0183, 0.0112, 0.0148, 0.0135, 0.0109
#   2.4 M, fixed                    0 of 50, 0.0123; θ 0.0183, 0.0082, 0.0157, 0.0093, 0.0114
#   2.4 M, randomised               0 of 50, 0.0143; θ 0.0241, 0.0106, 0.0163, 0.0112, 0.0133
# No failure anywhere; the lower MSE: 2.4 M on the fixed episode. Seed 0 keeps the same
# evaluation as at 600 k (its best of both runs).
gym_cnc/Square-v0:
  timesteps: 2400000
  eval_freq: 80000
  checkpoint_freq: 800000

# The obstacle ids: train without ending the episode on contact (the collision term, -10 per
# step in contact, still applies), so that a collision is a cost to reduce by steering around
# rather than an episode end to flee. Evaluation uses the dev scenarios, which do terminate.
# Randomised training episodes (`randomize`, gym_cnc/randomization.py): each training reset
# draws the disturbance's phase, an amplitude scale in [0.5, 1.5] and a start offset of up to
# (3 cm, 3 cm, 0.05 rad), the variation of the comparison's randomised scenarios, dev and test
# alike (baselines/comparison/scenarios.py, EPISODE_RANDOMIZATION), instead of the id's one
# fixed episode. Chosen on dev, by one rule for the three families: per family one recipe for
# both obstacle ids, the one with the lower sum over the two ids of the median over seeds 0-4
# of the kept dev evaluation's MSE x + y + θ (the sum the default-seed rule ranks). The five
# seeds of each id, trained both ways with this file otherwise unchanged (`python -m
# baselines.rl.sweep --algos ppo --envs gym_cnc/LemniscateObstacle-v0
# gym_cnc/SquareObstacle-v0 --seeds 0 1 2 3 4`), kept dev evaluations with no failure either
# way; medians (x, y, θ; sum):
#   LemniscateObstacle-v0: fixed (0.0012, 0.0057, 0.024; 0.032), randomised (0.0012, 0.0057,
#   0.024; 0.031); SquareObstacle-v0: fixed (0.062, 0.014, 0.068; 0.16), randomised (0.039,
#   0.0078, 0.072; 0.11).
# A tie on the lemniscate, better in x and y on the square: randomised (sum of the two medians
# 0.14 against 0.19). Randomised, the kept evaluations were at 150 k, 100 k, 120 k, 150 k, 150 k (lemniscate, seeds 0-4) and
# 130 k, 140 k, 150 k, 150 k, 150 k steps (square), 77-136 s per run. The fixed-episode runs
# before them: lemniscate kept 100-140 k, MSE x 0.0011-0.0020, y 0.0052-0.0066, θ 0.020-0.030;
# square kept 100-150 k, x 0.030-0.18, y 0.0087-0.042, θ 0.063-0.69.
# 400 k steps on both obstacle ids (instead of the default's 150 k) were tried and not adopted.
# At 150 k most seeds kept their last evaluation and seed 0's dev return was still rising.
# `python -m baselines.rl.sweep --algos ppo --envs gym_cnc/SquareObstacle-v0
# gym_cnc/LemniscateObstacle-v0 --seeds 0 1 2 3 4` with `timesteps: 400000` on both ids (117-131
# s per run, the machine shared) kept dev evaluations with no failure at 260 k, 340 k, 290 k,
# 290 k, 190 k (square, seeds 0-4) and 160 k, 200 k, 120 k, 210 k, 230 k steps (lemniscate);
# median over the seeds of the kept MSE x + y + θ: square 0.041 against 0.109 at 150 k,
# lemniscate 0.028 against 0.031 (sum 0.069 against 0.140). But each kept model scored on the
# comparison's 10 episodes of every dev scenario of its id (`python -m baselines.rl.devcheck
# --algo ppo --env ID --root RUNS_DIR`), as sac.yaml's and td3.yaml's recipes were, failed
# more episodes: 16 of 350 against 12 (square 16 of 200
# against 11, 13 of them on dev-square-obstacle-torque-disturbed against 7; lemniscate 0 of
# 150 against 1). Failed episodes rank first: 150 k stays. (The kept evaluations above see
# only the three dev scenarios the RL runs are evaluated on, not the torque-disturbed one.)
gym_cnc/LemniscateObstacle-v0:
  timesteps: 150000
  n_envs: 32
  n_steps: 64
  eval_freq: 10000
  checkpoint_freq: 50000
  env_kwargs: &randomised_obstacle_training
    action_mode: velocity
    terminate_on_collision: false
    randomize:
      disturbance_phase: true
      disturbance_scale: [0.5, 1.5]
      start_offset: [0.03, 0.03, 0.05]
# SquareObstacle-v0 from scratch (seed 0, 150 k steps) avoids the dev obstacles but lags behind
# the reference (best dev evaluation: MSE x 0.14 m², no failure). Warm-started from the same
# seed's Square-v0 model instead (init_from, zero_unseen; seed 1), it tracked but collided in
# every dev episode of every evaluation up to 120 k steps: it learnt to pass the training
# obstacle, not the dev ones elsewhere on the square. Failures rank first, so from scratch.
gym_cnc/SquareObstacle-v0:
  timesteps: 150000
  n_envs: 32
  n_steps: 64
  eval_freq: 10000
  checkpoint_freq: 50000
  env_kwargs: *randomised_obstacle_training

# RandomTracking-v0: more steps for the variety, evaluated on every dev scenario.
# 3.2 M steps (twice the 1.6 M, eval_freq 100 k, checkpoint_freq 800 k; 396-590 s per run, the
# machine shared) checked on dev and not adopted (2026-12-24): `python -m baselines.rl.devcheck
# --algo ppo --env gym_cnc/RandomTracking-v0 --root RUNS_DIR` (10 episodes of every dev
# scenario) failed 13 of 450 dev episodes (seeds 0-4: 0, 2, 7, 3, 1) against 9 (0, 5, 0, 3, 1)
# for the shipped 1.6 M runs, median MSE x + y + θ 0.084 against 0.081; seeds 0 and 4 keep the
# same evaluations either way.
gym_cnc/RandomTracking-v0:
  timesteps: 1600000
  eval_freq: 50000
  checkpoint_freq: 400000
  env_kwargs: {action_mode: velocity, terminate_on_collision: false}
