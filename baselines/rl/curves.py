"""Learning curves of the shipped RL models: ``python -m baselines.rl.curves --out FILE``.

Reads ``evaluations.csv`` of every model under ``baselines/models/<algo>/<EnvName>/`` (written by
``train.py`` during training: the deterministic policy's tracking MSE, eq. 41, on reset seed 0,
every ``eval_freq`` steps) and draws one panel per env id: position MSE (x + y) and heading MSE
against environment steps, log-log, one colour per algorithm. Collided evaluations are marked
with a cross (their MSE covers only the steps before the collision).

``--table`` also prints, from each model's ``metadata.json``, a Markdown table of the shipped
models: steps (and, with ``keep: best``, the step of the model kept), wall time, warm-start
source, the final evaluation (reset seed 0) and the ``train.py`` command that reproduces it.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

from baselines.rl.hyperparams import ALGOS
from baselines.rl.policy import MODELS_DIR

COLOURS = {"ppo": "tab:blue", "sac": "tab:orange", "td3": "tab:green"}


def read_curve(path: Path) -> dict[str, list[float]]:
    """The columns of an ``evaluations.csv`` as float lists."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {key: [float(r[key]) for r in rows] for key in (rows[0] if rows else {})}


def plot_learning_curves(out: Path, models_dir: Path = MODELS_DIR) -> list[Path]:
    """Draw the figure into ``out``; returns the CSV files it read."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gym_cnc.rendering import save_figure

    files = sorted(models_dir.glob("*/*/evaluations.csv"))
    envs = sorted({f.parent.name for f in files})
    if not envs:
        raise ValueError(f"no evaluations.csv under {models_dir}")
    fig, axes = plt.subplots(
        2, len(envs), figsize=(3.2 * len(envs), 5.2), squeeze=False, layout="constrained"
    )
    for col, env in enumerate(envs):
        top, bottom = axes[0, col], axes[1, col]
        for algo in ALGOS:
            path = models_dir / algo / env / "evaluations.csv"
            if not path.is_file():
                continue
            curve = read_curve(path)
            steps = curve["timesteps"]
            position = [x + y for x, y in zip(curve["mse_x"], curve["mse_y"], strict=True)]
            for ax, values in ((top, position), (bottom, curve["mse_theta"])):
                ax.loglog(steps, [max(v, 1e-6) for v in values], color=COLOURS[algo], label=algo)
                hits = [i for i, c in enumerate(curve["collided"]) if c > 0]
                ax.loglog(
                    [steps[i] for i in hits],
                    [max(values[i], 1e-6) for i in hits],
                    "x",
                    color=COLOURS[algo],
                )
        top.set_title(env, fontsize=9)
        top.set_ylabel("MSE x + y [m²]")
        bottom.set_ylabel("MSE θ [rad²]")
        bottom.set_xlabel("environment steps (log scale)")
        top.legend(fontsize=7)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, out)
    plt.close(fig)
    return files


def _g(value: float) -> str:
    return "inf" if math.isinf(value) else f"{value:.3g}"


def models_table(models_dir: Path = MODELS_DIR) -> list[str]:
    """Markdown lines: one row per shipped model, from its ``metadata.json``.

    Raises:
        ValueError: no ``metadata.json`` under ``models_dir``.
    """
    files = sorted(models_dir.glob("*/*/metadata.json"))
    if not files:
        raise ValueError(f"no metadata.json under {models_dir}")
    lines = [
        "| algo | trained on | steps | wall [min] | warm start | MSE x, y [m²], θ [rad²] "
        "| episode steps | collided | min clearance [m] | command |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for path in files:
        meta = json.loads(path.read_text())
        args, final = meta["args"], meta["final_metrics"]
        mse = ", ".join(_g(final[k]) for k in ("mse_x", "mse_y", "mse_theta"))
        command = (
            f"`python train.py --algo {args['algo']} --env {args['env']} --seed {args['seed']}`"
        )
        selected = meta.get("selected_timesteps", meta["timesteps"])
        steps = f"{meta['timesteps']}" + (
            f" (kept {selected})" if selected != meta["timesteps"] else ""
        )
        lines.append(
            f"| {args['algo']} | `{args['env']}` | {steps} "
            f"| {meta['wall_time_s'] / 60:.1f} | {meta['hyperparams'].get('init_from', '–')} "
            f"| {mse} | {int(final['steps'])}{' (ended early)' if final['terminated'] else ''} "
            f"| {'yes' if final['collided'] else 'no'} | {_g(final['min_clearance'])} "
            f"| {command} |"
        )
    return lines


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="docs/figures/learning_curves.png")
    parser.add_argument("--models-dir", default=str(MODELS_DIR))
    parser.add_argument("--table", action="store_true", help="also print the models' table")
    args = parser.parse_args(argv)
    if args.table:
        print("\n".join(models_table(Path(args.models_dir))))
    files = plot_learning_curves(Path(args.out), Path(args.models_dir))
    print(f"wrote {args.out} from {len(files)} runs")


if __name__ == "__main__":
    main()
