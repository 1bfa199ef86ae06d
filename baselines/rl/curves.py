"""Learning curves of the shipped RL models: ``python -m baselines.rl.curves --out FILE``.

Reads ``evaluations.csv`` of every model under ``baselines/models/<algo>/<EnvName>/`` (written by
``train.py`` during training: the deterministic policy's mean tracking MSE, eq. 41, over its
evaluation episodes, every ``eval_freq`` steps: the dev scenarios derived from the training id,
or, for a model trained before the dev split, the training id's reset seed 0; ``--table`` says
which) and draws one panel per env id: position MSE (x + y) and heading MSE
against environment steps, log-log, one colour per algorithm. Collided evaluations are marked
with a cross (their MSE covers only the steps before the collision).

``--table`` also prints, from each model's ``metadata.json``, a Markdown table of the shipped
models: training seed, steps (and, with ``keep: best``, the step of the model kept and the dev
scenarios that selected it), wall time, warm-start source, the final evaluation (on the
episodes it was evaluated on during training) and the ``train.py`` command that reproduces it.
``--readme FILE`` writes that table into ``FILE`` between the lines ``<!-- models:begin -->`` and
``<!-- models:end -->`` instead.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

from baselines import files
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

    csvs = sorted(models_dir.glob("*/*/evaluations.csv"))
    envs = sorted({f.parent.name for f in csvs})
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
    return csvs


def _g(value: float) -> str:
    return "inf" if math.isinf(value) else f"{value:.3g}"


MODELS_BEGIN = "<!-- models:begin -->"
MODELS_END = "<!-- models:end -->"


def _evaluated_on(meta: dict[str, object]) -> str:
    scenarios = meta.get("evaluated_on")
    if not isinstance(scenarios, list):  # trained before evaluation moved to the dev split
        n = int(meta["run"].get("eval_episodes", 1))  # type: ignore[attr-defined]
        seeds = "seed 0" if n == 1 else f"seeds 0–{n - 1}"
        return f"`{meta['args']['env']}` {seeds} (train)"  # type: ignore[index]
    return f"{len(scenarios)} dev scenario(s)"


def models_table(models_dir: Path = MODELS_DIR) -> list[str]:
    """Markdown lines: one row per shipped model, from its ``metadata.json``.

    Raises:
        ValueError: no ``metadata.json`` under ``models_dir``.
    """
    found = sorted(models_dir.glob("*/*/metadata.json")) + sorted(
        models_dir.glob("*/*/seed*/metadata.json")
    )
    if not found:
        raise ValueError(f"no metadata.json under {models_dir}")
    lines = [
        "| algo | trained on | seed | steps | selected on | wall [min] | warm start "
        "| evaluated on | MSE x, y [m²], θ [rad²] | failed | command |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for path in found:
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
        chooser = meta.get("selected_on")
        if chooser:
            chosen = ", ".join(chooser)
        elif meta["run"].get("keep") == "best":  # selected before the dev split existed
            chosen = "its own evaluations (train)"
        else:
            chosen = "— (last)"
        failed = max(final["collided"], final["terminated"])
        lines.append(
            f"| {args['algo']} | `{args['env']}` | {meta['seed']} | {steps} | {chosen} "
            f"| {meta['wall_time_s'] / 60:.1f} | {meta['hyperparams'].get('init_from', '–')} "
            f"| {_evaluated_on(meta)} | {mse} | {failed:.0%} | {command} |"
        )
    return lines


def write_readme_table(readme: Path, lines: list[str]) -> None:
    """Replace the lines between :data:`MODELS_BEGIN` and :data:`MODELS_END` of ``readme``.

    Raises:
        ValueError: the file lacks either marker line.
    """
    files.replace_block(readme, MODELS_BEGIN, MODELS_END, lines)


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="docs/figures/learning_curves.png")
    parser.add_argument("--models-dir", default=str(MODELS_DIR))
    parser.add_argument("--table", action="store_true", help="also print the models' table")
    parser.add_argument("--readme", metavar="FILE", help="write the models' table into FILE")
    args = parser.parse_args(argv)
    if args.table:
        print("\n".join(models_table(Path(args.models_dir))))
    if args.readme:
        write_readme_table(Path(args.readme), models_table(Path(args.models_dir)))
        print(f"wrote the models' table into {args.readme}")
    csvs = plot_learning_curves(Path(args.out), Path(args.models_dir))
    print(f"wrote {args.out} from {len(csvs)} runs")


if __name__ == "__main__":
    main()
