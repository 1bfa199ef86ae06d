"""gym-cnc: trajectory tracking for the torque-driven differential-drive robot of Al-Araji et al.

Importing the package registers its environments with Gymnasium (see ``gym_cnc.registration``).
"""

from gym_cnc.registration import PAPER_OBSTACLES, register_envs

__version__ = "0.1.0"
__all__ = ["PAPER_OBSTACLES", "__version__", "register_envs"]

register_envs()
