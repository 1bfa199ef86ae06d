"""train.py, the hyperparameter files and the trained-model policies."""

from __future__ import annotations

import csv
import dataclasses
import json
import subprocess
import sys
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
    subprocess.run(cmd, check=True, cwd=tmp_path, capture_output=True)
    for name in ("model.zip", "obs_norm.npz", "metadata.json", "evaluations.csv"):
        assert (run_dir / name).is_file(), name
    assert (run_dir / "learning_curve.png").stat().st_size > 1000
    assert any((run_dir / "tb").rglob("events.out.tfevents.*"))
    meta = json.loads((run_dir / "metadata.json").read_text())
    assert meta["timesteps"] == 256 and meta["seed"] == 0
    assert {"torch", "stable_baselines3", "gymnasium", "gym_cnc"} <= set(meta["versions"])
    assert set(meta["final_metrics"]) >= {"mse_x", "mse_y", "mse_theta", "collided"}
    assert meta["wall_time_s"] >= 0.0
    lines = (run_dir / "evaluations.csv").read_text().splitlines()
    assert lines[0].startswith("timesteps,") and [int(r.split(",")[0]) for r in lines[1:]] == [
        128,
        256,
    ]
    checkpoint = run_dir / "checkpoints" / "model_128_steps.zip"
    assert checkpoint.is_file() and (run_dir / "checkpoints" / "replay_buffer.pkl").is_file()
    # A second run into the same directory is refused unless resuming or overwriting.
    refused = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert refused.returncode != 0 and "--overwrite" in refused.stderr
    resumed = main(
        Args(
            algo="sac",
            env="gym_cnc/Square-v0",
            hyperparams=_tiny(tmp_path, "sac"),
            run_dir=str(run_dir),
            resume=str(checkpoint),
            timesteps=384,
            progress=False,
        )
    )
    assert resumed["timesteps"] == 384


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
    env = gym.make(env_id)
    policy = make_policy(algo, env)
    scripted = make_policy("backstepping", env)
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
    for algo in ("ppo", "sac"):
        folder = tmp_path / algo / "Square-v0"
        folder.mkdir(parents=True)
        rows = "".join(f"{k * 100},1.0,2.0,0.1,0.2,0.3,{k % 2},inf\n" for k in range(1, 4))
        (folder / "evaluations.csv").write_text(header + rows)
    out = tmp_path / "curves.png"
    files = plot_learning_curves(out, tmp_path)
    assert len(files) == 2 and out.stat().st_size > 5000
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
    shipped = load_hyperparams("sac", "gym_cnc/SquareObstacle-v0")
    assert shipped["env_kwargs"] == {"terminate_on_collision": False}
    assert "env_kwargs" not in load_hyperparams("sac", "gym_cnc/Square-v0")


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
    from baselines.rl.curves import models_table

    main(_args(tmp_path, "ppo", "run"))
    folder = tmp_path / "models" / "ppo" / "Square-v0"
    folder.mkdir(parents=True)
    (folder / "metadata.json").write_text((tmp_path / "run" / "metadata.json").read_text())
    lines = models_table(tmp_path / "models")
    assert len(lines) == 3 and lines[2].startswith("| ppo | `gym_cnc/Square-v0` | 0 | 256 |")
    assert "| — (last) |" in lines[2] and "| 1 dev scenario(s) |" in lines[2]
    assert "`python train.py --algo ppo --env gym_cnc/Square-v0 --seed 0`" in lines[2]
    readme = tmp_path / "README.md"
    readme.write_text("# x\n<!-- models:begin -->\nold\n<!-- models:end -->\nrest\n")
    from baselines.rl.curves import write_readme_table

    write_readme_table(readme, lines)
    assert readme.read_text() == "\n".join(
        ["# x", "<!-- models:begin -->", *lines, "<!-- models:end -->", "rest", ""]
    )
    with pytest.raises(ValueError, match=r"no metadata\.json"):
        models_table(tmp_path / "empty")


def test_keep_best_ships_the_best_evaluation(tmp_path: Path) -> None:
    from baselines.rl.training import eval_score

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
    from baselines.comparison.scenarios import DEV_SCENARIOS, SCENARIOS
    from baselines.rl.training import evaluation_episodes

    square = evaluation_episodes("gym_cnc/SquareObstacle-v0", "dev", 2)
    names = sorted({e.scenario for e in square})
    assert names == sorted(
        n for n in DEV_SCENARIOS if SCENARIOS[n].base.endswith("SquareObstacle-v0")
    )
    assert [e.seed for e in square if e.scenario == names[0]] == list(SCENARIOS[names[0]].seeds[:2])
    everything = evaluation_episodes("gym_cnc/RandomTracking-v0", "dev", 1)
    assert sorted(e.scenario for e in everything) == sorted(DEV_SCENARIOS)
    train = evaluation_episodes("gym_cnc/Square-v0", "train", 3)
    assert [(e.scenario, e.seed) for e in train] == [("gym_cnc/Square-v0", s) for s in range(3)]
    with pytest.raises(ValueError, match="eval_on must be one of"):
        evaluation_episodes("gym_cnc/Square-v0", "test", 1)


def test_prefill_stores_the_policys_own_steps(tmp_path: Path) -> None:
    from baselines.rl.training import make_vec_env, prefill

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
    from baselines.rl.training import zero_input_weights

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
