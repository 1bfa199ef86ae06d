"""Train an RL baseline: ``python train.py --algo sac --env gym_cnc/Lemniscate-v0 --seed 0``.

A thin script over :func:`baselines.rl.training.main`; ``python train.py --help`` lists the
options, and ``baselines/rl/training.py`` documents what a run writes.
"""

from baselines.cli import run
from baselines.rl.training import main, parse_args

if __name__ == "__main__":
    run(lambda: main(parse_args()), "train.py")
