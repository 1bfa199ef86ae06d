"""train.py, the hyperparameter files and the trained-model policies."""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

import gym_cnc
from baselines import make_policy
from baselines.rl.hyperparams import ALGOS, HYPERPARAMS_DIR, load_hyperparams
from baselines.rl.policy import SB3Policy
from baselines.rl.training import Args, main, parse_args

ROOT = Path(__file__).resolve().parent.parent
TINY = """
default:
  timesteps: 256
  eval_freq: 128
  checkpoint_freq: 128
  {extra}
  policy_kwargs: {{net_arch: [8, 8]}}
"""
TINY_EXTRA = {
    "ppo": "n_steps: 64\n  batch_size: 32\n  n_epochs: 2",
    "sac": "learning_starts: 64\n  batch_size: 16\n  buffer_size: 1000",
    "td3": "learning_starts: 64\n  batch_size: 16\n  buffer_size: 1000\n  action_noise_std: 0.05",
}


def _tiny(tmp_path: Path, algo: str) -> str:
    path = tmp_path / f"{algo}.yaml"
    path.write_text(TINY.format(extra=TINY_EXTRA[algo]))
    return str(path)


def _args(
    tmp_path: Path,
    algo: str,
    name: str,
    hyperparams: Path | None = None,
    env: str = "gym_cnc/Square-v0",
    **kw: object,
) -> Args:
    """A quiet run into ``tmp_path / name``, with the tiny settings unless ``hyperparams``."""
    return Args(
        algo=algo,
        env=env,
        hyperparams=str(hyperparams) if hyperparams is not None else _tiny(tmp_path, algo),
        run_dir=str(tmp_path / name),
        progress=False,
        **kw,  # type: ignore[arg-type]
    )


def _params(run_dir: Path, algo: str) -> list[np.ndarray]:
    policy = SB3Policy(run_dir, algo=algo)
    return [p.detach().numpy().copy() for p in policy.model.policy.parameters()]


@pytest.mark.slow
@pytest.mark.parametrize("algo", ALGOS)
def test_tiny_seeded_training_is_deterministic(tmp_path: Path, algo: str) -> None:
    first = main(_args(tmp_path, algo, "a", seed=3))
    second = main(_args(tmp_path, algo, "b", seed=3))
    for p, q in zip(_params(tmp_path / "a", algo), _params(tmp_path / "b", algo), strict=True):
        np.testing.assert_array_equal(p, q)
    assert _scores(first) == _scores(second)
    assert _eval_rows(tmp_path / "a") == _eval_rows(tmp_path / "b")
    other = main(_args(tmp_path, algo, "c", seed=4))
    assert _scores(other) != _scores(first)


def _scores(metadata: dict[str, Any]) -> dict[str, float]:
    """The final metrics without the wall-clock ones."""
    return {k: v for k, v in metadata["final_metrics"].items() if "compute" not in k}


def _eval_rows(run_dir: Path) -> list[list[str]]:
    """evaluations.csv without its wall-time column."""
    rows = (run_dir / "evaluations.csv").read_text().splitlines()
    return [[c for i, c in enumerate(r.split(",")) if i != 1] for r in rows]


@pytest.mark.slow
def test_train_script_end_to_end_and_resume(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    cmd = [
        sys.executable,
        str(ROOT / "train.py"),
        "--algo",
        "sac",
        "--env",
        "gym_cnc/Square-v0",
        "--hyperparams",
        _tiny(tmp_path, "sac"),
        "--run-dir",
        str(run_dir),
        "--no-progress",
    ]
    started = time.perf_counter()
    done = subprocess.run(cmd, check=True, cwd=tmp_path, capture_output=True, text=True)
    elapsed = time.perf_counter() - started
    for name in ("model.zip", "obs_norm.npz", "metadata.json", "evaluations.csv"):
        assert (run_dir / name).is_file(), name
    assert (run_dir / "learning_curve.png").stat().st_size > 1000
    assert any((run_dir / "tb").rglob("events.out.tfevents.*"))
    meta = json.loads((run_dir / "metadata.json").read_text())
    assert meta["timesteps"] == 256 and meta["seed"] == 0
    assert {"torch", "stable_baselines3", "gymnasium", "gym_cnc"} <= set(meta["versions"])
    assert set(meta["final_metrics"]) >= {"mse_x", "mse_y", "mse_theta", "collided"}
    # The training's own clock: inside the process's lifetime, and not zero.
    assert 0.0 < meta["wall_time_s"] < elapsed
    assert json.loads((run_dir / "run.json").read_text())["status"] == "finished"
    lines = (run_dir / "evaluations.csv").read_text().splitlines()
    assert lines[0].startswith("timesteps,") and [int(r.split(",")[0]) for r in lines[1:]] == [
        128,
        256,
    ]
    # --no-progress: a line per evaluation, then the summary.
    printed = done.stdout
    assert "step 128/256: MSE x" in printed and "step 256/256: MSE x" in printed
    assert f"run directory: {run_dir}" in printed and "steps: 256" in printed
    assert "wall time:" in printed and "final evaluation" in printed
    # A checkpoint at step 128 (the schedule) and one as training ended, each complete.
    for step in (128, 256):
        folder = run_dir / "checkpoints" / f"step_{step}"
        names = {p.name for p in folder.iterdir()}
        assert {"model.zip", "obs_norm.npz", "replay_buffer.pkl", "state.pkl"} <= names, names
        assert json.loads((folder / "checkpoint.json").read_text())["step"] == step
    assert not [p for p in run_dir.rglob(".*") if p.name != ".gitignore"]  # no temporary left
    # A second run into the same directory is refused unless resuming or overwriting.
    refused = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert refused.returncode != 0 and "--overwrite" in refused.stderr
    resumed = main(
        Args(
            algo="sac",
            env="gym_cnc/Square-v0",
            hyperparams=_tiny(tmp_path, "sac"),
            resume=str(run_dir / "checkpoints" / "step_256"),
            timesteps=384,
            progress=False,
        )
    )
    assert resumed["timesteps"] == 384
    assert resumed["resumed_from"] == str(run_dir / "checkpoints" / "step_256")


def test_parse_args() -> None:
    args = parse_args(["--algo", "td3", "--env", "gym_cnc/Square-v0", "--n-envs", "2", "--ship"])
    assert (args.algo, args.env, args.n_envs, args.ship, args.timesteps) == (
        "td3",
        "gym_cnc/Square-v0",
        2,
        True,
        None,
    )
    with pytest.raises(SystemExit):
        parse_args(["--algo", "dqn"])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"algo": "dqn"}, "valid: ppo, sac, td3"),
        ({"env": "gym_cnc/Nope-v0"}, "gym_cnc/Lemniscate-v0"),
        ({"timesteps": 0}, "timesteps must be >= 1"),
    ],
)
def test_bad_arguments_name_what_is_wrong(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        main(Args(**{"progress": False, **kwargs}))  # type: ignore[arg-type]


def test_unknown_hyperparameter_is_named(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("default:\n  learning_rat: 0.001\n")
    with pytest.raises(ValueError, match=r"'learning_rat'.*valid keys:.*learning_rate"):
        load_hyperparams("sac", "gym_cnc/Square-v0", path)
    path.write_text("default:\n  n_envs: two\n")
    with pytest.raises(ValueError, match="n_envs"):
        load_hyperparams("ppo", "gym_cnc/Square-v0", path)
    path.write_text("default:\n  policy_kwargs: {activation_fn: swish}\n")
    with pytest.raises(ValueError, match="activation_fn must be one of"):
        load_hyperparams("ppo", "gym_cnc/Square-v0", path)


@pytest.mark.parametrize("algo", ALGOS)
def test_shipped_hyperparameters_are_valid(algo: str) -> None:
    for env_id in gym_cnc.registration.PAPER_ENV_IDS:
        settings = load_hyperparams(algo, env_id)
        assert settings["timesteps"] >= 1
    assert (HYPERPARAMS_DIR / f"{algo}.yaml").read_text().count("#") > 3  # reasoning beside


def test_env_overrides_merge_over_defaults(tmp_path: Path) -> None:
    path = tmp_path / "h.yaml"
    path.write_text(
        "default:\n  gamma: 0.9\n  policy_kwargs: {net_arch: [8], log_std_init: -1.0}\n"
        "gym_cnc/Square-v0:\n  gamma: 0.95\n  policy_kwargs: {net_arch: [4]}\n"
    )
    square = load_hyperparams("ppo", "gym_cnc/Square-v0", path)
    assert square["gamma"] == 0.95
    assert square["policy_kwargs"] == {"net_arch": [4], "log_std_init": -1.0}
    assert load_hyperparams("ppo", "gym_cnc/Lemniscate-v0", path)["gamma"] == 0.9


@pytest.mark.slow
def test_model_for_another_observation_space_is_refused(tmp_path: Path) -> None:
    main(_args(tmp_path, "ppo", "run"))
    policy = SB3Policy(tmp_path / "run")  # the algorithm comes from metadata.json
    assert policy.algo == "ppo"
    other = gym.spaces.Box(-1.0, 1.0, (5,), np.float32)
    with pytest.raises(ValueError, match=r"trained on observations of shape \(21,\)"):
        SB3Policy(tmp_path / "run", observation_space=other)
    with pytest.raises(ValueError, match="no trained model"):
        SB3Policy(tmp_path / "missing")


def test_missing_shipped_model_lists_the_shipped_ones() -> None:
    env = gym.make("gym_cnc/Tracking-v0")
    with pytest.raises(ValueError, match="no shipped sac model for 'gym_cnc/Tracking-v0'"):
        make_policy("sac", env)


SHIPPED = [(algo, env_id) for algo in ALGOS for env_id in gym_cnc.registration.PAPER_ENV_IDS]


@pytest.mark.parametrize(("algo", "env_id"), SHIPPED)
def test_shipped_models_load_and_act_like_the_scripted_policies(algo: str, env_id: str) -> None:
    from baselines.rl import policy as rl

    mode = rl.model_action_mode(rl.read_metadata(rl.shipped_model_dir(algo, env_id)))
    env = gym.make(env_id, action_mode=mode.to_dict())
    policy = make_policy(algo, env)
    assert policy.action_mode == mode == env.unwrapped.action_mode
    if mode.name != "torque":  # a torque-mode env would misread the model's actions
        with pytest.raises(ValueError, match="trained with action_mode"):
            make_policy(algo, gym.make(env_id))
    scripted = make_policy("backstepping", gym.make(env_id))
    obs, _ = env.reset(seed=0)
    action, state = policy.predict(obs, state=None, episode_start=np.array([True]))
    scripted_action, scripted_state = scripted.predict(obs, episode_start=np.array([True]))
    assert action.shape == scripted_action.shape == env.action_space.shape
    assert action.dtype == np.float32 and env.action_space.contains(action)
    assert state is None and scripted_state is None
    again, _ = policy.predict(obs, deterministic=True)
    np.testing.assert_array_equal(again, policy.predict(obs, deterministic=True)[0])
    assert policy.metadata["args"]["env"] == env_id and policy.metadata["args"]["algo"] == algo
    # The shipped files are small.
    assert sum(p.stat().st_size for p in policy.model_dir.iterdir()) < 1_000_000


def test_learning_curves_figure(tmp_path: Path) -> None:
    from baselines.rl.curves import plot_learning_curves

    header = "timesteps,wall_s,ep_return,mse_x,mse_y,mse_theta,collided,min_clearance\n"
    for algo, seed in (("ppo", 0), ("sac", 0), ("sac", 3)):
        folder = tmp_path / algo / "Square-v0" / f"seed{seed}"
        folder.mkdir(parents=True)
        rows = "".join(f"{k * 100},1.0,2.0,0.1,0.2,0.3,{k % 2},inf\n" for k in range(1, 4))
        (folder / "evaluations.csv").write_text(header + rows)
    out = tmp_path / "curves.png"
    files = plot_learning_curves(out, tmp_path)
    assert len(files) == 3 and out.stat().st_size > 5000
    with pytest.raises(ValueError, match=r"no evaluations\.csv"):
        plot_learning_curves(out, tmp_path / "empty")


def test_env_kwargs_reach_the_training_copies_only(tmp_path: Path) -> None:
    from baselines.rl.training import make_vec_env

    path = tmp_path / "h.yaml"
    path.write_text("default:\n  env_kwargs: {terminate_on_collision: false}\n")
    settings = load_hyperparams("sac", "gym_cnc/SquareObstacle-v0", path)
    assert settings["env_kwargs"] == {"terminate_on_collision": False}
    venv = make_vec_env("gym_cnc/SquareObstacle-v0", 2, 0, True, settings["env_kwargs"])
    assert [e.unwrapped.terminate_on_collision for e in venv.venv.envs] == [False, False]
    # The shipped settings: an id's env_kwargs replace the default's (they are not merged).
    shipped = load_hyperparams("td3", "gym_cnc/SquareObstacle-v0")
    assert shipped["env_kwargs"] == {"action_mode": "velocity", "terminate_on_collision": False}
    # SAC's obstacle ids train on randomised episodes; the training copies draw them.
    sac = load_hyperparams("sac", "gym_cnc/SquareObstacle-v0")["env_kwargs"]
    assert sac["randomize"] == {
        "disturbance_phase": True,
        "disturbance_scale": [0.5, 1.5],
        "start_offset": [0.03, 0.03, 0.05],
    }
    venv = make_vec_env("gym_cnc/SquareObstacle-v0", 2, 0, True, sac)
    venv.reset()
    starts = [e.unwrapped.scenario.initial_pose for e in venv.venv.envs]
    assert all(e.unwrapped.randomization.active for e in venv.venv.envs)
    assert starts[0] != starts[1]  # each copy drew its own start offset
    assert load_hyperparams("sac", "gym_cnc/Square-v0")["env_kwargs"] == {"action_mode": "velocity"}
    td3 = load_hyperparams("td3", "gym_cnc/Square-v0")
    assert td3["env_kwargs"] == {"action_mode": "velocity"}


def test_evaluate_a_run_directory(tmp_path: Path) -> None:
    from baselines import evaluate

    main(_args(tmp_path, "ppo", "run"))
    args = evaluate.Args(policy="ppo", env="gym_cnc/Square-v0", model=str(tmp_path / "run"))
    result = evaluate.main(args)
    assert result["mean"]["steps"] > 0 and np.isfinite(result["mean"]["mse_x"])
    with pytest.raises(ValueError, match="not a directory"):
        evaluate.main(dataclasses.replace(args, model=str(tmp_path / "missing")))
    with pytest.raises(ValueError, match="--model is for the RL policies"):
        evaluate.main(dataclasses.replace(args, policy="cognitive"))


def test_warm_start_carries_the_weights_over(tmp_path: Path) -> None:
    main(_args(tmp_path, "sac", "source"))
    source = tmp_path / "source"
    path = tmp_path / "init.yaml"
    # 64 steps, all before learning_starts: no gradient step, so the weights stay the source's
    # but for those of the readings, which never varied on Square-v0 and start at zero.
    path.write_text(
        "default:\n  timesteps: 64\n  learning_starts: 64\n  eval_freq: 64\n"
        "  policy_kwargs: {net_arch: [8, 8]}\n"
        f"  init_from: {source}\n  env_kwargs: {{terminate_on_collision: false}}\n"
        "  zero_unseen: true\n"
    )
    target = tmp_path / "target"
    args = _args(tmp_path, "sac", "target", path, env="gym_cnc/SquareObstacle-v0")
    meta = main(args)
    assert meta["timesteps"] == 64
    with np.load(source / "obs_norm.npz") as src, np.load(target / "obs_norm.npz") as dst:
        assert np.all(src["var"][16:] < 1e-6)  # no obstacle on Square-v0: readings constant
        assert np.all(dst["var"][16:] > 0.01)  # unit variance, then SquareObstacle's readings
        unseen = np.flatnonzero(src["var"] < 1e-6)  # the readings, and v_r (constant too)
    assert set(range(16, 21)) <= set(unseen) and len(unseen) < 10
    for a, b in zip(_params(source, "sac"), _params(target, "sac"), strict=True):
        if a.ndim == 2 and a.shape[1] in (21, 23):  # a first layer: unseen entries weigh 0
            np.testing.assert_array_equal(b[:, unseen], 0.0)
            a, b = np.delete(a, unseen, axis=1), np.delete(b, unseen, axis=1)
        np.testing.assert_array_equal(a, b)
    path.write_text(path.read_text().replace(str(source), str(tmp_path / "nothing")))
    with pytest.raises(ValueError, match=r"init_from .*: no model\.zip"):
        main(dataclasses.replace(args, overwrite=True))
    path.write_text(path.read_text().replace("[8, 8]", "[16, 16]").replace("nothing", "source"))
    with pytest.raises(ValueError, match="this run asks for"):
        main(dataclasses.replace(args, overwrite=True))


def test_models_table_reads_the_metadata(tmp_path: Path) -> None:
    from baselines.rl.curves import DEFAULT_RULE, models_table, write_readme_table

    meta = main(_args(tmp_path, "ppo", "run"))
    for seed, mse in ((0, 1.0), (2, 0.001)):  # seed 2 has the better dev evaluation
        folder = tmp_path / "models" / "ppo" / "Square-v0" / f"seed{seed}"
        folder.mkdir(parents=True)
        final = {**meta["final_metrics"], "mse_x": mse}
        args = {**meta["args"], "seed": seed}
        text = json.dumps({**meta, "args": args, "seed": seed, "final_metrics": final})
        (folder / "metadata.json").write_text(text)
    lines = models_table(tmp_path / "models")
    assert len(lines) == 6 and lines[-2:] == ["", DEFAULT_RULE]
    assert lines[2].startswith("| ppo | `gym_cnc/Square-v0` | 0 | 256 |")
    assert lines[3].startswith("| ppo | `gym_cnc/Square-v0` | 2 (default) | 256 |")
    assert "| — (last) |" in lines[2] and "| 1 dev scenario(s) |" in lines[2]
    assert "`python train.py --algo ppo --env gym_cnc/Square-v0 --seed 0`" in lines[2]
    assert "`python train.py --algo ppo --env gym_cnc/Square-v0 --seed 2`" in lines[3]
    readme = tmp_path / "README.md"
    readme.write_text("# x\n<!-- models:begin -->\nold\n<!-- models:end -->\nrest\n")
    write_readme_table(readme, lines)
    assert readme.read_text() == "\n".join(
        ["# x", "<!-- models:begin -->", *lines, "<!-- models:end -->", "rest", ""]
    )
    with pytest.raises(ValueError, match=r"no metadata\.json"):
        models_table(tmp_path / "empty")


def test_keep_best_ships_the_best_evaluation(tmp_path: Path) -> None:
    from baselines.rl.callbacks import eval_score

    path = tmp_path / "best.yaml"
    path.write_text(TINY.format(extra=TINY_EXTRA["sac"] + "\n  keep: best"))
    run_dir = tmp_path / "run"
    args = _args(tmp_path, "sac", "run", path)
    meta = main(args)
    rows = list(csv.DictReader((run_dir / "evaluations.csv").open()))
    scores = [eval_score({k: float(v) for k, v in r.items()}) for r in rows]
    best = rows[scores.index(min(scores))]
    assert meta["selected_timesteps"] == int(best["timesteps"]) and meta["timesteps"] == 256
    for key in ("mse_x", "mse_y", "mse_theta"):  # the shipped model is the evaluated one
        assert meta["final_metrics"][key] == pytest.approx(float(best[key]), rel=1e-9)
    assert eval_score(
        {"collided": 1.0, "terminated": 1.0, "mse_x": 0, "mse_y": 0, "mse_theta": 0}
    ) > (eval_score({"collided": 0.0, "terminated": 0.0, "mse_x": 9, "mse_y": 9, "mse_theta": 9}))
    assert meta["selected_on"] == ["dev-square-large"] == meta["evaluated_on"]
    path.write_text(TINY.format(extra=TINY_EXTRA["sac"] + "\n  keep: first"))
    with pytest.raises(ValueError, match="keep must be 'last' or 'best', got 'first'"):
        main(dataclasses.replace(args, overwrite=True))
    path.write_text(TINY.format(extra=TINY_EXTRA["sac"] + "\n  keep: best\n  eval_on: train"))
    with pytest.raises(ValueError, match="allows on the dev split only; set eval_on: dev"):
        main(dataclasses.replace(args, overwrite=True))


def test_evaluation_episodes_come_from_the_dev_split() -> None:
    from baselines.comparison.scenarios import DEV_SCENARIOS, FIRST_DEV_SCENARIOS, SCENARIOS
    from baselines.rl.callbacks import evaluation_episodes

    square = evaluation_episodes("gym_cnc/SquareObstacle-v0", "dev", 2)
    names = sorted({e.scenario for e in square})
    assert names == sorted(
        n for n in FIRST_DEV_SCENARIOS if SCENARIOS[n].base.endswith("SquareObstacle-v0")
    )
    assert [e.seed for e in square if e.scenario == names[0]] == list(SCENARIOS[names[0]].seeds[:2])
    everything = evaluation_episodes("gym_cnc/RandomTracking-v0", "dev", 1)
    assert sorted(e.scenario for e in everything) == sorted(FIRST_DEV_SCENARIOS)
    assert set(FIRST_DEV_SCENARIOS) < set(DEV_SCENARIOS)
    train = evaluation_episodes("gym_cnc/Square-v0", "train", 3)
    assert [(e.scenario, e.seed) for e in train] == [("gym_cnc/Square-v0", s) for s in range(3)]
    with pytest.raises(ValueError, match="eval_on must be one of"):
        evaluation_episodes("gym_cnc/Square-v0", "test", 1)


def test_prefill_stores_the_policys_own_steps(tmp_path: Path) -> None:
    from baselines.rl.training import make_vec_env
    from baselines.rl.warmstart import prefill

    main(_args(tmp_path, "td3", "source"))
    venv = make_vec_env("gym_cnc/Square-v0", 1, 0, True)
    policy = SB3Policy(tmp_path / "source", algo="td3")
    model = policy.model
    model.set_env(venv)
    model.replay_buffer.reset()
    prefill(model, venv, 40)
    assert model.replay_buffer.size() == 40
    stored = model.replay_buffer.actions[:40, 0]
    assert np.all(np.abs(stored) <= 1.0) and np.ptp(stored[:, 0]) > 0.0  # noisy, in bounds
    main(_args(tmp_path, "ppo", "ppo_source"))
    path = tmp_path / "ppo_prefill.yaml"
    path.write_text(
        TINY.format(extra=TINY_EXTRA["ppo"])
        + f"  init_from: {tmp_path / 'ppo_source'}\n  prefill: 10\n"
    )
    with pytest.raises(ValueError, match="prefill is for SAC and TD3, not ppo"):
        main(_args(tmp_path, "ppo", "ppo_target", path))


def test_zero_input_weights_silences_the_unseen_entries(tmp_path: Path) -> None:
    from baselines.rl.warmstart import zero_input_weights

    main(_args(tmp_path, "sac", "source"))
    policy = SB3Policy(tmp_path / "source", algo="sac").model.policy
    obs = np.zeros((1, 21), dtype=np.float32)
    before = policy.actor(torch.as_tensor(obs), deterministic=True).detach().numpy()
    # Actor, two critics and their two targets: every layer that reads the observation.
    assert zero_input_weights(policy, np.arange(16, 21), 21) == 5
    assert all(
        float(torch.abs(m.weight.detach()[:, 16:21]).max()) == 0.0 for m in _first_layers(policy)
    )
    obs[0, 16:] = 5.0  # the silenced entries no longer change anything
    after = policy.actor(torch.as_tensor(obs), deterministic=True).detach().numpy()
    np.testing.assert_array_equal(before, after)


def _first_layers(policy: Any) -> list[Any]:
    return [
        m for m in policy.modules() if isinstance(m, torch.nn.Linear) and m.in_features in (21, 23)
    ]


def test_shipped_readme_models_block_is_the_generated_table() -> None:
    """The README's models table is what ``python -m baselines.rl.curves --readme`` writes."""
    from baselines import files
    from baselines.rl.curves import MODELS_BEGIN, MODELS_END, models_table

    text, begin, end = files.marked_block(ROOT / "README.md", MODELS_BEGIN, MODELS_END)
    assert text[begin + 1 : end] == models_table()


RESUME = """
default:
  timesteps: 256
  eval_freq: 64
  checkpoint_freq: 128
  {extra}
  policy_kwargs: {{net_arch: [8, 8]}}
"""


def _resume_args(tmp_path: Path, algo: str, name: str, **kw: object) -> Args:
    """Tiny settings with an evaluation every 64 steps and a checkpoint every 128."""
    path = tmp_path / f"resume-{algo}.yaml"
    path.write_text(RESUME.format(extra=TINY_EXTRA[algo]))
    return _args(tmp_path, algo, name, path, **kw)


def _assert_same_run(first: Path, second: Path, algo: str) -> None:
    for p, q in zip(_params(first, algo), _params(second, algo), strict=True):
        np.testing.assert_array_equal(p, q)
    assert _eval_rows(first) == _eval_rows(second)
    meta = [json.loads((d / "metadata.json").read_text()) for d in (first, second)]
    assert _scores(meta[0]) == _scores(meta[1])


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_a_crashed_run_is_refused_then_resumes_exactly(
    tmp_path: Path, algo: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    from baselines.rl import callbacks

    main(_resume_args(tmp_path, algo, "a"))
    # Run b dies at its evaluation of step 256: its last checkpoint is step 128's, and it has
    # written the evaluation of step 192 after it.
    real = callbacks.evaluate_model

    def crash(model: Any, venv: Any, episodes: Any) -> dict[str, float]:
        if model.num_timesteps >= 256:
            raise RuntimeError("simulated crash")
        return real(model, venv, episodes)

    monkeypatch.setattr(callbacks, "evaluate_model", crash)
    args = _resume_args(tmp_path, algo, "b")
    with pytest.raises(RuntimeError, match="simulated crash"):
        main(args)
    monkeypatch.setattr(callbacks, "evaluate_model", real)
    run_dir = tmp_path / "b"
    assert [int(r[0]) for r in _eval_rows(run_dir)[1:]] == [64, 128, 192]
    assert sorted(p.name for p in (run_dir / "checkpoints").iterdir()) == ["step_128"]
    # A second run into it is refused, with the command that resumes it.
    with pytest.raises(ValueError, match="holds an unfinished run") as refused:
        main(args)
    command = next(line for line in str(refused.value).splitlines() if "train.py" in line)
    words = shlex.split(command)
    assert words[:2] == ["python", "train.py"]
    assert words[-2:] == ["--resume", str(run_dir / "checkpoints" / "step_128")]
    resumed = main(parse_args(words[2:]))
    assert resumed["timesteps"] == 256
    _assert_same_run(tmp_path / "a", run_dir, algo)


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "td3"])
def test_a_shorter_run_extended_by_resume_ends_as_the_full_run(tmp_path: Path, algo: str) -> None:
    main(_resume_args(tmp_path, algo, "a"))
    short = _resume_args(tmp_path, algo, "b", timesteps=192)
    main(short)
    # Its last checkpoint is where training ended (for PPO after the update on the rollout).
    checkpoint = tmp_path / "b" / "checkpoints" / "step_192"
    assert (checkpoint / "checkpoint.json").is_file()
    main(dataclasses.replace(short, timesteps=256, resume=str(checkpoint / "model.zip")))
    _assert_same_run(tmp_path / "a", tmp_path / "b", algo)


@pytest.mark.slow
def test_resume_refuses_a_checkpoint_of_another_run(tmp_path: Path) -> None:
    args = _resume_args(tmp_path, "sac", "run")
    main(args)
    checkpoint = tmp_path / "run" / "checkpoints" / "step_128"
    resume = dataclasses.replace(args, resume=str(checkpoint), run_dir=None)
    with pytest.raises(
        ValueError, match=r"checkpoint\.json: a checkpoint of seed 0, .* asks for 1"
    ):
        main(dataclasses.replace(resume, seed=1))
    with pytest.raises(ValueError, match=r"checkpoint\.json: a checkpoint of algo 'sac'"):
        main(dataclasses.replace(resume, algo="td3", hyperparams=_tiny(tmp_path, "td3")))
    with pytest.raises(ValueError, match=r"other settings \(eval_freq\) than this one"):
        main(dataclasses.replace(resume, hyperparams=_tiny(tmp_path, "sac")))
    with pytest.raises(ValueError, match="a run resumes in its own directory"):
        main(dataclasses.replace(resume, run_dir=str(tmp_path / "elsewhere")))
    with pytest.raises(ValueError, match="checkpoint not found"):
        main(dataclasses.replace(resume, resume=str(tmp_path / "run")))
    with pytest.raises(ValueError, match="does not go with --resume"):
        main(dataclasses.replace(resume, overwrite=True))
    (checkpoint / "replay_buffer.pkl").unlink()
    with pytest.raises(ValueError, match=r"step_128/replay_buffer\.pkl: missing"):
        main(resume)
    shutil.copy2(checkpoint.with_name("step_256") / "replay_buffer.pkl", checkpoint)
    (checkpoint / "obs_norm.npz").unlink()
    with pytest.raises(ValueError, match=r"step_128/obs_norm\.npz: no such file"):
        main(resume)


@pytest.mark.slow
def test_overwrite_removes_only_a_train_py_run(tmp_path: Path) -> None:
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("not a run")
    for overwrite in (False, True):
        with pytest.raises(
            ValueError, match=re.escape(f"{foreign} exists and is not a train.py run")
        ):
            main(_args(tmp_path, "ppo", "mine", overwrite=overwrite))
    assert (foreign / "notes.txt").read_text() == "not a run"
    (foreign / "run.json").write_text('{"status": "finished"}')  # someone else's run.json
    with pytest.raises(ValueError, match=r"is not a train\.py run"):
        main(_args(tmp_path, "ppo", "mine", overwrite=True))
    assert (foreign / "notes.txt").is_file()
    # A run that died before its first checkpoint cannot be resumed: only --overwrite helps.
    args = _args(tmp_path, "ppo", "run")
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "run.json").write_text(
        json.dumps({"written_by": "gym-cnc train.py", "status": "running", "args": {}})
    )
    with pytest.raises(ValueError, match=r"unfinished run with no checkpoint .* --overwrite"):
        main(args)
    main(dataclasses.replace(args, overwrite=True))
    with pytest.raises(ValueError, match="already holds a finished run; pass --overwrite"):
        main(args)
    (run_dir / "stale.txt").write_text("from the old run")
    main(dataclasses.replace(args, overwrite=True))
    assert not (run_dir / "stale.txt").exists() and (run_dir / "model.zip").is_file()


@pytest.mark.slow
def test_loading_refuses_inconsistent_model_directories(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from baselines.rl.policy import load_policy

    main(_args(tmp_path, "ppo", "run"))
    run_dir = tmp_path / "run"
    square = gym.make("gym_cnc/Square-v0")
    with pytest.raises(ValueError, match=r"metadata\.json: a ppo model, not sac"):
        SB3Policy(run_dir, algo="sac")
    with pytest.raises(ValueError, match=r"metadata\.json: trained on 'gym_cnc/Square-v0', not"):
        SB3Policy(run_dir, env_id="gym_cnc/Lemniscate-v0")
    # path= is the caller's choice of model (any env); trained_on= says what it must be.
    assert load_policy("ppo", gym.make("gym_cnc/Lemniscate-v0"), path=run_dir).algo == "ppo"
    load_policy("ppo", square, path=run_dir, trained_on="gym_cnc/Square-v0")
    with pytest.raises(ValueError, match="trained on 'gym_cnc/Square-v0', not 'gym_cnc/Random"):
        load_policy("ppo", square, path=run_dir, trained_on="gym_cnc/RandomTracking-v0")
    # A shipped folder whose metadata names another id than the one it is filed under.
    models = tmp_path / "models"
    monkeypatch.setattr("baselines.rl.policy.MODELS_DIR", models)
    shutil.copytree(run_dir, models / "ppo" / "RandomTracking-v0" / "seed0")
    with pytest.raises(ValueError, match="trained on 'gym_cnc/Square-v0', not 'gym_cnc/Random"):
        load_policy("ppo", square, trained_on="gym_cnc/RandomTracking-v0")
    shutil.copytree(run_dir, models / "ppo" / "Square-v0" / "seed1")
    with pytest.raises(ValueError, match=r"seed1/metadata\.json: training seed 0, not that of"):
        load_policy("ppo", square)
    # The observation statistics: missing although the run normalised, or of another shape.
    broken = tmp_path / "broken"
    shutil.copytree(run_dir, broken)
    (broken / "obs_norm.npz").unlink()
    with pytest.raises(ValueError, match=r"broken/obs_norm\.npz: missing, but .*metadata\.json"):
        SB3Policy(broken)
    np.savez(broken / "obs_norm.npz", mean=np.zeros(5), var=np.ones(5), clip=10.0, epsilon=1e-8)
    with pytest.raises(ValueError, match=r"obs_norm\.npz: statistics of shape \(5,\), but"):
        SB3Policy(broken)
    (broken / "obs_norm.npz").write_text("not an npz")
    with pytest.raises(ValueError, match=r"broken/obs_norm\.npz: not normalisation statistics"):
        SB3Policy(broken)
    shutil.copy2(run_dir / "obs_norm.npz", broken / "obs_norm.npz")
    marker = json.loads((broken / "run.json").read_text())
    (broken / "run.json").write_text(json.dumps({**marker, "status": "running"}))
    with pytest.raises(ValueError, match=r"broken/run\.json: this train\.py run has not finished"):
        SB3Policy(broken)
    (broken / "run.json").unlink()  # a folder of files, as shipped: no run.json
    # model.zip: a text file, a zip cut in half, a zip of something else.
    whole = (run_dir / "model.zip").read_bytes()
    # Cut short, what is left may end in one of the zips that torch wrote inside it.
    truncated = "not a (zip archive|complete Stable-Baselines3 model)"
    for content, message in (
        (b"not a model", "not a zip archive"),
        (whole[:-100], truncated),
        (whole[: len(whole) // 2], truncated),
    ):
        (broken / "model.zip").write_bytes(content)
        with pytest.raises(ValueError, match=rf"broken/model\.zip: {message}"):
            SB3Policy(broken)
    with zipfile.ZipFile(broken / "model.zip", "w") as archive:
        archive.writestr("readme.txt", "hello")
    with pytest.raises(ValueError, match=r"broken/model\.zip: not a complete Stable-Baselines3"):
        SB3Policy(broken)


def _fake_seed(models: Path, seed: int, final: dict[str, float], eval_on: str | None) -> None:
    folder = models / "sac" / "Square-v0" / f"seed{seed}"
    folder.mkdir(parents=True)
    (folder / "model.zip").write_bytes(b"")
    run = {"eval_on": eval_on} if eval_on else {}
    meta = {"seed": seed, "run": run, "final_metrics": final}
    if eval_on == "dev":
        meta["evaluated_on"] = ["dev-square-large"]
    (folder / "metadata.json").write_text(json.dumps(meta))


def _final(failed: float, mse: float) -> dict[str, float]:
    return {"collided": 0.0, "terminated": failed, "mse_x": mse, "mse_y": 0.0, "mse_theta": 0.0}


def test_default_train_seed_is_the_best_dev_evaluation(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from baselines.rl import policy as rl

    monkeypatch.setattr("baselines.rl.policy.MODELS_DIR", tmp_path)
    env_id = "gym_cnc/Square-v0"
    with pytest.raises(ValueError, match="no shipped sac model for 'gym_cnc/Square-v0'"):
        rl.default_train_seed("sac", env_id)
    _fake_seed(tmp_path, 4, _final(0.0, 0.001), None)  # best, but evaluated on train
    assert rl.default_train_seed("sac", env_id) == 4  # eligible while no seed was on dev
    _fake_seed(tmp_path, 1, _final(0.5, 0.001), "dev")  # failed half its episodes
    _fake_seed(tmp_path, 3, _final(0.0, 0.2), "dev")
    _fake_seed(tmp_path, 2, _final(0.0, 0.2), "dev")  # ties with 3: the lower seed
    _fake_seed(tmp_path, 5, _final(0.0, float("nan")), "dev")  # NaN ranks last
    assert rl.train_seeds("sac", env_id) == (1, 2, 3, 4, 5)
    assert rl.default_train_seed("sac", env_id) == 2
    assert rl.rank_seeds(rl.seed_folders(tmp_path / "sac" / "Square-v0")) == [2, 3, 5, 1, 4]
    assert rl.shipped_model_dir("sac", env_id) == tmp_path / "sac" / "Square-v0" / "seed2"
    assert rl.shipped_model_dir("sac", env_id, 4) == tmp_path / "sac" / "Square-v0" / "seed4"
    with pytest.raises(ValueError, match="with training seed 7; shipped seeds: 1, 2, 3, 4, 5"):
        rl.load_policy("sac", gym.make(env_id), train_seed=7)


@pytest.mark.parametrize(
    ("algo", "env_id"), [(a, e) for a in ALGOS for e in gym_cnc.registration.ENV_IDS]
)
def test_shipped_models_live_in_seed_folders(algo: str, env_id: str) -> None:
    from baselines.rl import policy as rl

    family = rl.MODELS_DIR / algo / rl.env_name(env_id)
    if not family.exists():
        assert rl.train_seeds(algo, env_id) == ()
        return
    assert not (family / "model.zip").exists()  # no model outside a seed folder
    seeds = rl.train_seeds(algo, env_id)
    assert seeds and rl.default_train_seed(algo, env_id) in seeds
    for seed in seeds:
        meta = json.loads((family / f"seed{seed}" / "metadata.json").read_text())
        assert meta["seed"] == seed and meta["args"]["env"] == env_id
        # Made with the shipped hyperparameter file, so that the one sweep command of the
        # README remakes it: a file changed after its models were trained fails here.
        assert meta["hyperparams"] == load_hyperparams(algo, env_id), family / f"seed{seed}"


@pytest.mark.slow
def test_ship_replaces_only_its_seed_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from baselines.rl.policy import load_policy

    monkeypatch.setattr("baselines.rl.policy.MODELS_DIR", tmp_path / "models")
    family = tmp_path / "models" / "ppo" / "Square-v0"
    (family / "seed0").mkdir(parents=True)
    (family / "seed0" / "model.zip").write_text("seed 0's")
    args = _args(tmp_path, "ppo", "run", seed=1, ship=True)
    main(args)
    (family / "seed1" / "stale.txt").write_text("from an older seed-1 model")
    meta = main(dataclasses.replace(args, overwrite=True))
    names = sorted(p.name for p in (family / "seed1").iterdir())
    assert names == [
        "evaluations.csv",
        "learning_curve.png",
        "metadata.json",
        "model.zip",
        "obs_norm.npz",
    ]
    assert (family / "seed0" / "model.zip").read_text() == "seed 0's"
    assert sorted(p.name for p in family.iterdir()) == ["seed0", "seed1"]  # no temporaries
    policy = load_policy("ppo", gym.make("gym_cnc/Square-v0"), train_seed=1)
    assert policy.metadata["final_metrics"] == meta["final_metrics"]


def test_atomic_dir_replaces_a_folder_whole(tmp_path: Path) -> None:
    from baselines import files

    target = tmp_path / "seed0"
    target.mkdir()
    (target / "old.txt").write_text("old")
    with pytest.raises(RuntimeError), files.atomic_dir(target) as folder:
        (folder / "new.txt").write_text("half")
        raise RuntimeError("interrupted")
    assert [p.name for p in tmp_path.iterdir()] == ["seed0"]  # the old one, untouched
    assert [p.name for p in target.iterdir()] == ["old.txt"]
    with files.atomic_dir(target) as folder:
        (folder / "new.txt").write_text("new")
    assert [p.name for p in tmp_path.iterdir()] == ["seed0"]
    assert [p.name for p in target.iterdir()] == ["new.txt"]
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o777 & ~umask  # as mkdir makes it, not 0700
    with files.atomic_dir(tmp_path / "fresh") as folder:
        (folder / "a.txt").write_text("a")
    assert (tmp_path / "fresh" / "a.txt").read_text() == "a"


def test_a_velocity_mode_model_is_trained_evaluated_and_run_in_velocity_mode(
    tmp_path: Path,
) -> None:
    from baselines.rl.callbacks import evaluation_episodes
    from baselines.rl.policy import load_policy

    hyperparams = tmp_path / "ppo.yaml"
    extra = TINY_EXTRA["ppo"] + "\n  env_kwargs: {action_mode: velocity}"
    hyperparams.write_text(TINY.format(extra=extra))
    main(_args(tmp_path, "ppo", "run", hyperparams=hyperparams))
    # The evaluation envs (dev scenarios or the id itself) take the run's action mode.
    for eval_on in ("dev", "train"):
        for episode in evaluation_episodes("gym_cnc/Square-v0", eval_on, 1, "velocity"):
            assert episode.env.unwrapped.action_mode.name == "velocity"
    velocity = gym.make("gym_cnc/Square-v0", action_mode="velocity")
    policy = load_policy("ppo", velocity, path=tmp_path / "run")
    assert policy.action_mode.name == "velocity"
    with pytest.raises(ValueError, match=r"trained with action_mode .*velocity.*action_mode="):
        load_policy("ppo", gym.make("gym_cnc/Square-v0"), path=tmp_path / "run")


@pytest.mark.slow
def test_the_numpy_vector_env_trains_and_resumes_the_same_model(tmp_path: Path) -> None:
    """vec_env: numpy steps the same environments as DummyVecEnv: the same parameters."""
    numpy_yaml = tmp_path / "numpy.yaml"
    numpy_yaml.write_text(RESUME.format(extra=TINY_EXTRA["ppo"] + "\n  vec_env: numpy"))
    main(_resume_args(tmp_path, "ppo", "dummy"))
    numpy_meta = main(_args(tmp_path, "ppo", "numpy", hyperparams=numpy_yaml))
    dummy, rows = _params(tmp_path / "dummy", "ppo"), _params(tmp_path / "numpy", "ppo")
    for p, q in zip(dummy, rows, strict=True):
        np.testing.assert_array_equal(p, q)
    dummy_meta = json.loads((tmp_path / "dummy" / "metadata.json").read_text())
    assert _scores(dummy_meta) == _scores(numpy_meta)
    # (evaluations.csv's training return differs in the last bits: VecMonitor sums in float32.)
    # Its checkpoints pickle the numpy vector env and resume exactly too.
    short = _args(tmp_path, "ppo", "short", hyperparams=numpy_yaml, timesteps=192)
    main(short)
    checkpoint = tmp_path / "short" / "checkpoints" / "step_192"
    main(dataclasses.replace(short, timesteps=256, resume=str(checkpoint)))
    _assert_same_run(tmp_path / "numpy", tmp_path / "short", "ppo")
    bad = tmp_path / "bad.yaml"
    bad.write_text(TINY.format(extra=TINY_EXTRA["ppo"] + "\n  vec_env: subproc"))
    with pytest.raises(ValueError, match="vec_env must be one of"):
        main(_args(tmp_path, "ppo", "bad", hyperparams=bad))
