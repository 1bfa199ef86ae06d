"""Property test: any keyword arguments give a clear error or an env that stays in its space.

Hypothesis draws keyword arguments of :class:`gym_cnc.env.TrackingEnv` (numbers of every kind:
NaN, inf, bools, strings, huge and tiny values; lists; mappings) and checks that either the
constructor raises ``ValueError``/``TypeError`` whose message names one of the arguments drawn,
or the env's seeded random steps (and its vector env's) give finite observations inside
``observation_space`` and finite rewards (issue #12). Derandomised, so that CI draws the same
examples every run.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from gym_cnc.dynamics import RobotParams
from gym_cnc.env import TrackingEnv
from gym_cnc.rewards import RewardWeights
from gym_cnc.vector import TrackingVectorEnv

ODD_NUMBERS: list[Any] = [
    0.0, -1.0, 1e-300, 1e300, 5e-324, 1.7e308, -1.7e308, math.nan, math.inf, -math.inf,
    True, False, "0.5", "1e-7", "", None, 10**20, np.float32(0.5), np.int64(2), 1 + 1j,
]  # fmt: skip


def numbers(*valid: float) -> st.SearchStrategy[Any]:
    """Seven times in ten one of ``valid``, else any float, an int or an odd value."""
    odd = st.one_of(
        st.sampled_from(ODD_NUMBERS),
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(-3, 10**6),
    )
    if not valid:
        return odd
    usual = st.sampled_from(valid)
    return st.integers(0, 9).flatmap(lambda i: usual if i < 7 else odd)


def pairs(*valid: float) -> st.SearchStrategy[Any]:
    return st.one_of(
        st.lists(numbers(*valid), min_size=2, max_size=2),
        st.lists(numbers(*valid), max_size=4),
        st.sampled_from(["12", {"x": 1}, 3.0]),
    )


CENTER = pairs(0.0, 0.5)
SHAPE_ARGUMENTS: dict[str, dict[str, st.SearchStrategy[Any]]] = {
    "lemniscate": {"duration": numbers(25.0, 50.0), "center": CENTER, "amplitude": pairs(0.75)},
    "square": {"side": numbers(1.0, 0.5), "speed": numbers(0.125), "origin": CENTER},
    "circle": {"radius": numbers(0.5), "period": numbers(20.0), "laps": numbers(1.0, 2.0)},
    "figure_eight": {"size": numbers(1.0), "period": numbers(30.0), "center": CENTER},
    "spiral": {"inner_radius": numbers(0.2), "turns": numbers(2.0), "duration": numbers(60.0)},
}
SHAPES = list(SHAPE_ARGUMENTS)
TRAJECTORY = st.one_of(
    st.sampled_from([*SHAPES, "bogus", 3, None]),
    *(
        st.fixed_dictionaries({"type": st.just(shape)}, optional=arguments)
        for shape, arguments in SHAPE_ARGUMENTS.items()
    ),
    st.fixed_dictionaries({"type": st.sampled_from(SHAPES), "laps": numbers(1.0)}),
)
RECTANGLE = st.fixed_dictionaries(
    {"type": st.just("rectangle"), "center": pairs(2.0, 3.0), "size": pairs(0.1, 0.2)},
    optional={"angle": numbers(0.0, 0.5)},
)
POLYGON = st.lists(pairs(2.0, 3.0, 2.5), min_size=2, max_size=4)
OBSTACLES = st.one_of(st.none(), st.lists(st.one_of(RECTANGLE, POLYGON), max_size=2))
DISTURBANCE = st.one_of(
    st.sampled_from(["velocity", "torque", "none", None, "wind"]),
    st.fixed_dictionaries(
        {},
        optional={
            "mode": st.sampled_from(["velocity", "torque", "none", "wind", True]),
            "amplitude": st.one_of(numbers(0.01), pairs(0.01, 0.0)),
            "frequency": numbers(2.0, 0.0),
            "phase": numbers(0.0, 1.0),
        },
    ),
)
ROBOT_FIELDS = [f.name for f in RobotParams.__dataclass_fields__.values()]
ROBOT = st.one_of(
    st.none(),
    st.dictionaries(st.sampled_from([*ROBOT_FIELDS, "masss"]), numbers(0.1, 0.65), max_size=3),
)
WEIGHT_FIELDS = list(RewardWeights.__dataclass_fields__)
KWARGS = st.fixed_dictionaries(
    {},
    optional={
        "trajectory": TRAJECTORY,
        "obstacles": OBSTACLES,
        "initial_pose": st.one_of(st.none(), pairs(0.0, 0.5), st.text(max_size=3)),
        "disturbance": DISTURBANCE,
        "robot": ROBOT,
        "nominal_robot": ROBOT,
        "control_dt": numbers(0.25, 0.5, 1.0),
        "terminate_on_collision": st.one_of(st.booleans(), st.sampled_from(["false", 0, 1, None])),
        "arena_margin": numbers(0.5, 1.0, 3.0),
        "reward_weights": st.one_of(
            st.none(),
            st.dictionaries(st.sampled_from(WEIGHT_FIELDS), numbers(0.1, 1.0), max_size=2),
        ),
        "sensor_angles": st.one_of(st.lists(numbers(0.0, 1.0, -1.0), max_size=5), st.just("0")),
        "sensor_range": numbers(0.5, 1.0, 2.0),
        "preview_steps": st.one_of(
            st.lists(st.one_of(st.integers(-1, 300), numbers()), max_size=3), st.just(2)
        ),
        "quadrature_panels": st.one_of(st.integers(-1, 4), numbers()),
        "randomize": st.one_of(
            st.none(),
            st.fixed_dictionaries(
                {},
                optional={
                    "disturbance_phase": st.one_of(st.booleans(), numbers()),
                    "disturbance_scale": pairs(0.5, 1.5),
                    "start_offset": st.lists(numbers(0.0, 0.05), max_size=4),
                },
            ),
        ),
        "action_mode": st.one_of(
            st.sampled_from(["torque", "velocity", "bogus", None, 1]),
            st.fixed_dictionaries(
                {"name": st.sampled_from(["torque", "velocity"])},
                optional={"max_speed": numbers(0.3), "max_turn_rate": numbers(1.5)},
            ),
        ),
    },
)
# What an error about each argument may call it besides its own name.
ALIASES: dict[str, tuple[str, ...]] = {
    "control_dt": ("dt",),
    "trajectory": tuple(SHAPES),
    "robot": ("RobotParams",),
    "nominal_robot": ("RobotParams",),
    "disturbance": ("Disturbance",),
    "reward_weights": ("RewardWeights",),
    "randomize": ("EpisodeRandomization",),
    "action_mode": ("ActionMode",),
}


@settings(
    max_examples=300,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(kwargs=KWARGS)
def test_any_arguments_give_a_clear_error_or_a_sound_env(kwargs: dict[str, Any]) -> None:
    check_clear_error_or_sound_env(kwargs)


def check_clear_error_or_sound_env(kwargs: dict[str, Any]) -> None:
    """A ValueError/TypeError naming a drawn argument, or 30 seeded random steps in the space."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy overflow on the way is a failure too
        try:
            env = TrackingEnv(**kwargs)
        except (ValueError, TypeError) as error:
            message = str(error)
            names = [n for key in kwargs for n in (key, *ALIASES.get(key, ()))]
            assert any(name in message for name in names), (message, sorted(kwargs))
            event("refused")
            return
        event("built")
        env.action_space.seed(0)
        obs, info = env.reset(seed=0)
        assert env.observation_space.contains(obs), obs
        for _ in range(30):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert np.isfinite(obs).all() and env.observation_space.contains(obs), obs
            assert math.isfinite(reward)
            assert np.isfinite(info["pose"]).all()
            if terminated or truncated:
                break
        # The vector env builds the same template and must stay in the same space.
        envs = TrackingVectorEnv(num_envs=2, **kwargs)
        envs.action_space.seed(0)
        envs.reset(seed=0)
        for _ in range(10):
            obs, reward, *_ = envs.step(envs.action_space.sample())
            assert envs.observation_space.contains(obs) and np.isfinite(reward).all(), obs


def magnitudes(low: float, high: float) -> st.SearchStrategy[float]:
    """Finite positive numbers spread evenly in log scale over [low, high]."""
    return st.floats(math.log10(low), math.log10(high)).map(lambda e: 10.0**e)


PHYSICAL = st.fixed_dictionaries(
    {},
    optional={
        "robot": st.dictionaries(st.sampled_from(ROBOT_FIELDS), magnitudes(1e-6, 1e6), max_size=4),
        "nominal_robot": st.dictionaries(
            st.sampled_from(ROBOT_FIELDS), magnitudes(1e-6, 1e6), max_size=2
        ),
        "disturbance": st.fixed_dictionaries(
            {"mode": st.sampled_from(["velocity", "torque"])},
            optional={"amplitude": magnitudes(1e-6, 1e8), "frequency": magnitudes(1e-3, 1e9)},
        ),
        "control_dt": st.sampled_from([0.01, 0.1, 0.5, 2.5, 25.0]),
        "arena_margin": magnitudes(1e-6, 1e8),
        "sensor_range": magnitudes(1e-6, 1e8),
        "obstacles": st.just([[[1.2, 0.95], [1.35, 0.95], [1.35, 1.05], [1.2, 1.05]]]),
        "action_mode": st.fixed_dictionaries(
            {"name": st.sampled_from(["torque", "velocity"])},
            optional={"max_speed": magnitudes(1e-6, 1e8), "max_turn_rate": magnitudes(1e-6, 1e8)},
        ),
        "randomize": st.fixed_dictionaries(
            {"disturbance_scale": st.tuples(st.just(0.0), magnitudes(1e-3, 1e3))}
        ),
    },
)


@settings(max_examples=120, deadline=None, derandomize=True)
@given(kwargs=PHYSICAL)
def test_extreme_but_valid_parameters_keep_the_env_in_its_space(kwargs: dict[str, Any]) -> None:
    """Finite values over twelve decades: either refused by name, or sound (bound checks)."""
    check_clear_error_or_sound_env(kwargs)
