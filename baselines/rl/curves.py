"""Learning curves of the shipped RL models: ``python -m baselines.rl.curves --out FILE``.

Reads ``evaluations.csv`` of every model under ``baselines/models/<algo>/<EnvName>/seed<k>/``
(written by ``train.py`` during training: the deterministic policy's mean tracking MSE, eq. 41,
over its evaluation episodes, every ``eval_freq`` steps: the dev scenarios derived from the
training id, or, for a model trained before the dev split, the training id's reset seed 0;
``--table`` says which) and draws one panel per env id: position MSE (x + y) and heading MSE
against environment steps, log-log, one colour per algorithm, the default seed
(:func:`baselines.rl.policy.default_train_seed`) solid and any other seed thin and dashed.
Collided evaluations are marked with a cross (their MSE covers only the steps before the
collision). One plotter, :func:`plot_curves`, draws it, and also each run's
``learning_curve.png`` (``train.py``: one panel, that run's curve).

``--table`` also prints, from each model's ``metadata.json``, a Markdown table of the shipped
models, one row per training seed, the default one marked: training seed, steps (and, with
``keep: best``, the step of the model kept and the dev scenarios that selected it), wall time,
warm-start source, the final evaluation (on the episodes it was evaluated on during training)
and the ``train.py`` command that reproduces it. ``--readme FILE`` writes that table into
``FILE`` between the lines ``<!-- models:begin -->`` and ``<!-- models:end -->`` instead.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

from baselines import files
from baselines.rl.hyperparams import ALGOS
from baselines.rl.policy import MODELS_DIR, SEED_PREFIX, rank_seeds
from gym_cnc import cli

COLOURS = {"ppo": "tab:blue", "sac": "tab:orange", "td3": "tab:green"}


def read_curve(path: Path) -> dict[str, list[float]]:
    """The columns of an ``evaluations.csv`` as float lists."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {key: [float(r[key]) for r in rows] for key in (rows[0] if rows else {})}


def _families(models_dir: Path, name: str) -> dict[tuple[str, str], dict[int, Path]]:
    """(algo, EnvName) -> {seed: folder} for every ``seed<k>/`` folder holding ``name``."""
    out: dict[tuple[str, str], dict[int, Path]] = {}
    for path in sorted(models_dir.glob(f"*/*/{SEED_PREFIX}*/{name}")):
        digits = path.parent.name[len(SEED_PREFIX) :]
        if digits.isdigit():
            family = (path.parent.parent.parent.name, path.parent.parent.name)
            out.setdefault(family, {})[int(digits)] = path.parent
    return {k: dict(sorted(v.items())) for k, v in sorted(out.items())}


def _steps_label(steps: float, _position: object = None) -> str:
    """A step count as a tick label: 3 k, 30 k, 1 M."""
    if steps >= 1e6:
        return f"{steps / 1e6:g} M"
    if steps >= 1e3:
        return f"{steps / 1e3:g} k"
    return f"{steps:g}"


def plot_curves(out: Path, panels: dict[str, dict[str, list[tuple[Path, bool]]]]) -> list[Path]:
    """Draw learning curves into ``out`` (PNG): one column per panel, two rows.

    Args:
        out: the figure's file.
        panels: title -> algorithm -> its runs' ``evaluations.csv``, each with whether it is
            the default seed (drawn solid and labelled with the algorithm; any other thin and
            dashed). The top row is the position MSE (x + y), the bottom one the heading MSE,
            against environment steps, log-log, one colour per algorithm; collided evaluations
            are marked with a cross. Used for the shipped models (:func:`plot_learning_curves`)
            and for one run's ``learning_curve.png`` (``train.py``).

    Returns:
        The CSV files it read, in the order drawn.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    from gym_cnc.figures import save_figure

    fig, axes = plt.subplots(
        2, len(panels), figsize=(3.2 * len(panels), 5.2), squeeze=False, layout="constrained"
    )
    csvs = []
    for col, (title, runs) in enumerate(panels.items()):
        top, bottom = axes[0, col], axes[1, col]
        for algo, curves in runs.items():
            for path, default in curves:
                csvs.append(path)
                curve = read_curve(path)
                steps = curve["timesteps"]
                position = [x + y for x, y in zip(curve["mse_x"], curve["mse_y"], strict=True)]
                style = {"label": algo} if default else {"lw": 0.8, "ls": "--", "alpha": 0.6}
                for ax, values in ((top, position), (bottom, curve["mse_theta"])):
                    ax.loglog(steps, [max(v, 1e-6) for v in values], color=COLOURS[algo], **style)
                    hits = [i for i, c in enumerate(curve["collided"]) if c > 0]
                    ax.loglog(
                        [steps[i] for i in hits],
                        [max(values[i], 1e-6) for i in hits],
                        "x",
                        color=COLOURS[algo],
                    )
        for ax in (top, bottom):
            # Step labels at 1 and 3 per decade (at 1 only where the axis spans more than
            # three decades), no minor labels: in a panel this narrow more labels run into
            # each other.
            low, high = ax.get_xlim()
            subs = (1.0,) if high > 1e3 * low else (1.0, 3.0)
            ax.xaxis.set_major_locator(LogLocator(base=10.0, subs=subs))
            ax.xaxis.set_major_formatter(FuncFormatter(_steps_label))
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.yaxis.set_minor_formatter(NullFormatter())
        top.plot([], [], "x", color="0.4", label="collided")  # what the crosses mean
        top.set_title(title, fontsize=9)
        top.set_ylabel("MSE x + y [m²]")
        bottom.set_ylabel("MSE θ [rad²]")
        bottom.set_xlabel("environment steps (log scale)")
        top.legend(fontsize=7)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, out)
    plt.close(fig)
    return csvs


def plot_learning_curves(out: Path, models_dir: Path = MODELS_DIR) -> list[Path]:
    """Draw the shipped models' figure into ``out``, one panel per env id; returns the CSV files
    it read.

    Raises:
        ValueError: no ``evaluations.csv`` under ``models_dir``.
    """
    families = _families(models_dir, "evaluations.csv")
    envs = sorted({env for _, env in families})
    if not envs:
        raise ValueError(f"no evaluations.csv under {models_dir}")
    panels: dict[str, dict[str, list[tuple[Path, bool]]]] = {}
    for env in envs:
        panels[env] = {}
        for algo in ALGOS:
            folders = families.get((algo, env), {})
            default = rank_seeds(folders)[0] if folders else None
            runs = [(f / "evaluations.csv", seed == default) for seed, f in folders.items()]
            if runs:
                panels[env][algo] = runs
    return plot_curves(out, panels)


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
    """Markdown lines: one row per shipped model (per training seed), from its ``metadata.json``.

    The default seed of each family (what ``make_policy(algo, env)`` loads) says so in its
    *seed* cell; a line after the table states the rule that chose it.

    Raises:
        ValueError: no ``metadata.json`` under ``models_dir``.
    """
    families = _families(models_dir, "metadata.json")
    if not families:
        raise ValueError(f"no metadata.json under {models_dir}")
    lines = [
        "| algo | trained on | seed | steps | selected on | wall [min] | warm start "
        "| evaluated on | MSE x, y [m²], θ [rad²] | failed | command |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for folders in families.values():
        default = rank_seeds(folders)[0]
        for seed, folder in folders.items():
            lines.append(_model_row(folder / "metadata.json", seed == default))
    lines += ["", DEFAULT_RULE]
    return lines


DEFAULT_RULE = (
    "*(default)*: the seed `make_policy(algo, env)` loads: of the seeds whose final evaluation"
    " was on the dev scenarios, the one with the fewest failed episodes, then the lowest MSE sum"
    " (x + y + θ), ties to the lowest seed (a seed evaluated otherwise only where none was on"
    " dev); `make_policy(..., train_seed=k)` loads seed k."
)


def _model_row(path: Path, default: bool) -> str:
    """The table row of the model whose ``metadata.json`` is ``path``."""
    meta = json.loads(path.read_text())
    args, final = meta["args"], meta["final_metrics"]
    seed = f"{meta['seed']} (default)" if default else f"{meta['seed']}"
    mse = ", ".join(_g(final[k]) for k in ("mse_x", "mse_y", "mse_theta"))
    command = f"`python train.py --algo {args['algo']} --env {args['env']} --seed {args['seed']}`"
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
    return (
        f"| {args['algo']} | `{args['env']}` | {seed} | {steps} | {chosen} "
        f"| {meta['wall_time_s'] / 60:.1f} | {meta['hyperparams'].get('init_from', '–')} "
        f"| {_evaluated_on(meta)} | {mse} | {failed:.0%} | {command} |"
    )


def write_readme_table(readme: Path, lines: list[str]) -> None:
    """Replace the lines between :data:`MODELS_BEGIN` and :data:`MODELS_END` of ``readme``.

    Raises:
        ValueError: the file lacks either marker line.
    """
    files.replace_block(readme, MODELS_BEGIN, MODELS_END, lines)


@dataclasses.dataclass
class Args:
    """Command-line arguments of ``python -m baselines.rl.curves``."""

    out: str = "docs/figures/learning_curves.png"
    """PNG file for the learning curves of the shipped models"""
    models_dir: str = str(MODELS_DIR)
    """the shipped models' folder, baselines/models/<algo>/<EnvName>/seed<k>/"""
    table: bool = False
    """also print the models' table (Markdown)"""
    readme: str | None = dataclasses.field(default=None, metadata={"cli": {"metavar": "FILE"}})
    """write the models' table into this Markdown file (between its markers)"""


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    args = cli.parse(Args, argv, prog="python -m baselines.rl.curves")
    if args.table:
        print("\n".join(models_table(Path(args.models_dir))))
    if args.readme:
        write_readme_table(Path(args.readme), models_table(Path(args.models_dir)))
        print(f"wrote the models' table into {args.readme}")
    csvs = plot_learning_curves(Path(args.out), Path(args.models_dir))
    print(f"wrote {args.out} from {len(csvs)} runs")


if __name__ == "__main__":
    from baselines.cli import run

    run(main, "python -m baselines.rl.curves")
