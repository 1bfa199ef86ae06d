"""Re-planning the reference around static obstacles with PSO (paper §3.2, eqs. 30–38).

Three pieces, all pure functions of their arguments (docs/paper-notes.md §6 is the reading
followed):

1. :func:`find_crossing` — the start point is the sample just before the first reference sample
   inside an obstacle (C_o = 1, eqs. 26–29), the end point the first later sample outside; a
   segment between two outside samples that still cuts an obstacle counts too.
2. :func:`detour_cost` — the fitness of eq. 36 for offsets of a window's samples, vectorised
   over particles for the generic swarm of :mod:`baselines.cognitive.pso` (eqs. 30–31, with a
   seeded ``numpy.random.Generator`` passed in).
3. :func:`replan` — one detour per crossing: fitness eq. 36 = length (eq. 35) / collision-free
   flag (eqs. 32–34), speed check eqs. 37–38, spliced into the reference one sample for one.

Choices where the paper is silent or breaks down (docs/paper-notes.md §6):

* **Search along the chord normal.** The paper spaces the via-points evenly in x between start
  and end and searches their y only; that fails where the path is near-vertical. Here the
  via-points are evenly spaced along the straight start→end chord and PSO searches their offsets
  along the chord's left normal — for a chord pointing +x that is exactly the paper's y-search.
* **Both sides.** The "optimal side" is undefined: PSO runs once with offsets in [0, R] (left of
  the chord) and once in [-R, 0] (right), and the shorter collision-free detour is kept.
* **Window widening.** When no collision-free detour exists between the paper's start and end
  samples, or it breaks the speed limit (e.g. the start sample is a few millimetres from the
  inflated obstacle, so the first segment would have to be almost perpendicular to the path), the
  window grows by one sample on each side and PSO runs again, up to ``max_widen`` times. Windows
  that would overlap are merged into one detour.
* **Length, eq. 35,** is the whole detour polyline start → via-points → end (the paper's sum runs
  over the via-points only, which ignores the two connecting segments).
* **Speed, eqs. 37–38:** ``V = length / (phi Ts)`` with phi the number of replaced samples, as
  printed; the true time from start to end sample is (phi + 1) Ts, so the check is slightly
  conservative. The largest per-segment speed is reported as well.
* **PSO update:** not the paper's eq. 30 as printed, which does not converge; see
  :mod:`baselines.cognitive.pso`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from baselines.cognitive.obstacle_model import ObstacleNet, build_nets
from baselines.cognitive.pso import CostFn, PSOParams, minimize
from gym_cnc.geometry import FloatArray, wrap_angle
from gym_cnc.scenario import Task
from gym_cnc.trajectories import Reference

# The obstacle margin [m]: the robot's footprint radius (RobotParams.footprint_radius) plus a
# margin for the tracking error; chosen on the dev split by python -m baselines.cognitive.tune.
DEFAULT_INFLATE = 0.08


# ----------------------------------------------------------------------------- crossings


class Crossing(NamedTuple):
    """Where the reference crosses obstacles: samples start < k < end are replaced.

    ``start = -1`` means sample 0 is inside an obstacle; ``end = K`` means the last one is.
    """

    start: int
    end: int

    @property
    def phi(self) -> int:
        """The number of samples between start and end (the paper's phi)."""
        return self.end - self.start - 1


def _path_hits(
    path: FloatArray, nets: Sequence[ObstacleNet]
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """(..., P) points inside any net and (..., P - 1) segments cutting any polygon."""
    inside = np.zeros(path.shape[:-1], dtype=bool)
    hit = np.zeros(inside[..., 1:].shape, dtype=bool)
    for net in nets:
        net_inside, net_hit = net.path_hits(path)
        inside |= net_inside
        hit |= net_hit
    return inside, hit


def find_crossing(reference_xy: ArrayLike, nets: Sequence[ObstacleNet]) -> list[Crossing]:
    """The start and end samples of every stretch of the reference that meets an obstacle.

    A segment between consecutive samples is blocked when either end is inside an obstacle
    (C_o > 0.5, eqs. 26–29) or it cuts the (exact, inflated) polygon; each maximal run of
    blocked segments a..b gives ``Crossing(a, b + 1)``: the sample just before the first inside
    sample and the first later sample outside (docs/paper-notes.md §6).

    Args:
        reference_xy: (K, 2) reference positions [m].
        nets: the obstacle models.

    Returns:
        The crossings in order; see :class:`Crossing` for the sentinels -1 and K.
    """
    xy = np.asarray(reference_xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) < 2:
        raise ValueError(f"reference_xy must be (K >= 2, 2), got shape {xy.shape}")
    inside, hit = _path_hits(xy, nets)
    blocked = inside[:-1] | inside[1:] | hit
    idx = np.flatnonzero(blocked)
    if len(idx) == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1)
    firsts = np.concatenate([idx[:1], idx[breaks + 1]])
    lasts = np.concatenate([idx[breaks], idx[-1:]])
    out = []
    for a, b in zip(firsts.tolist(), lasts.tolist(), strict=True):
        start = -1 if inside[a] else a
        end = len(xy) if inside[b + 1] else b + 1
        out.append(Crossing(start, end))
    return out


# ------------------------------------------------------------------------------- detours


@dataclasses.dataclass(frozen=True)
class PlannerParams:
    """Settings of the re-planner (the paper gives none of them).

    Attributes:
        inflate: margin the obstacles are grown by [m]: the robot's footprint radius plus a
            margin for the tracking error (docs/paper-notes.md §5). The default is chosen on the
            dev split by ``python -m baselines.cognitive.tune``
            (``baselines/cognitive/data/tuning.json``).
        p: steepness of the obstacle model, eq. 29 [m].
        v_max: V_Imax of eq. 37 [m/s]; 0.3 m/s is a little above the lemniscate's fastest
            reference speed (0.268 m/s).
        max_widen: how many samples a window may grow by on each side when the widened
            window leaves no feasible detour.
        extend: samples added on each side of the paper's start/end window before planning
            (clipped at the reference's ends and at the neighbouring windows). The paper's
            window starts one sample before the obstacle, so the shortest detour has to turn
            sharply within a sample; over a longer window it can leave the path gently, at the
            cost of re-planning more of it. The default is chosen on the dev split by
            ``python -m baselines.cognitive.tune`` (``baselines/cognitive/data/tuning.json``).
        smoothness: weight of the turning term S of :func:`detour_cost` [m/rad²]; 0 is the
            paper's fitness (length only). With ``extend`` > 0 and no turning term, the
            shortest detour of a curved stretch cuts across it (the lemniscate's lobe). The
            default is chosen on the dev split by ``python -m baselines.cognitive.tune``
            (``baselines/cognitive/data/tuning.json``).
        search_range: R, the largest offset from the path [m]; ``None`` for 1.5 times the
            farthest vertex of the obstacles met from its nearest window sample plus 0.05 m.
        check_segment_speed: also require every segment's |Δposition| / Ts < v_max, not only
            the mean of eq. 37 (off by default, as in the paper).
        pso: swarm settings.
    """

    inflate: float = DEFAULT_INFLATE
    p: float = 0.01
    v_max: float = 0.3
    max_widen: int = 10
    extend: int = 4
    smoothness: float = 1.0
    search_range: float | None = None
    check_segment_speed: bool = False
    pso: PSOParams = dataclasses.field(default_factory=PSOParams)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.v_max) and self.v_max > 0):
            raise ValueError(
                f"PlannerParams.v_max must be a finite speed > 0 [m/s], got {self.v_max!r}"
            )
        if self.max_widen < 0:
            raise ValueError(f"PlannerParams.max_widen must be >= 0, got {self.max_widen}")
        if self.extend < 0:
            raise ValueError(f"PlannerParams.extend must be >= 0, got {self.extend}")
        if not (math.isfinite(self.smoothness) and self.smoothness >= 0):
            raise ValueError(
                f"PlannerParams.smoothness must be a finite number >= 0 [m/rad²], got "
                f"{self.smoothness!r}"
            )
        if self.search_range is not None and not self.search_range > 0:
            raise ValueError(
                f"PlannerParams.search_range must be None or > 0 [m], got {self.search_range!r}"
            )


@dataclasses.dataclass(frozen=True, eq=False)
class Detour:
    """One planned detour (empty ``via_points`` when none could be planned).

    Attributes:
        crossing: the crossing as :func:`find_crossing` found it (after merging).
        start, end: the samples kept at either end; samples start < k < end are replaced.
        via_points: (phi, 2) the new positions of those samples [m].
        offsets: (phi,) their offsets along the chord's left normal [m] (the PSO variables).
        side: +1 left of the start→end chord, -1 right, 0 when not planned.
        length: MD_Fit of eq. 35 over start, via-points, end [m] (``inf`` when not planned).
        speed: V of eq. 37, length / (phi Ts) [m/s].
        max_segment_speed: the largest |Δposition| / Ts along the detour [m/s].
        history: (n_iterations + 1,) PSO gbest cost per iteration for the chosen side.
        ok: whether the detour is collision-free and below v_max.
        reason: why not, empty when ok.
    """

    crossing: Crossing
    start: int
    end: int
    via_points: FloatArray
    offsets: FloatArray
    side: int
    length: float
    speed: float
    max_segment_speed: float
    history: FloatArray
    ok: bool
    reason: str = ""
    cost: float = math.inf

    @property
    def phi(self) -> int:
        """The number of replaced samples."""
        return self.end - self.start - 1


def _failed(
    crossing: Crossing,
    reason: str,
    start: int | None = None,
    end: int | None = None,
    history: FloatArray | None = None,
) -> Detour:
    start = crossing.start if start is None else start
    end = crossing.end if end is None else end
    return Detour(
        crossing=crossing,
        start=start,
        end=end,
        via_points=np.zeros((0, 2)),
        offsets=np.zeros(0),
        side=0,
        length=math.inf,
        speed=math.inf,
        max_segment_speed=math.inf,
        history=np.zeros(0) if history is None else history,
        ok=False,
        reason=reason,
    )


def detour_cost(
    window: ArrayLike,
    nets: Sequence[ObstacleNet],
    smoothness: float = 0.0,
    before: ArrayLike | None = None,
    after: ArrayLike | None = None,
    origin: ArrayLike | None = None,
) -> tuple[CostFn, FloatArray, FloatArray]:
    """The fitness of eq. 36 for offsets of the window's inner samples along the path normal.

    Via-point i (1..phi) is the original sample ``window[i]`` moved by ``offset_i`` along n,
    the left unit normal of the start→end chord; the first and last samples stay. On a
    straight, evenly sampled stretch (the paper's square) the via-points are the paper's: evenly
    spaced along the chord, and for a chord along +x the search is the paper's y-search
    (docs/paper-notes.md §6). Zero offsets give back the original path, curved or not, and
    since every via-point moves in the same direction a curved stretch cannot fold over itself
    (offsets along the local normals would, beyond the radius of curvature: about 7 cm at the
    top of the lemniscate's lobe).

    Cost = MD_Fit + smoothness × S if no via-point is inside an obstacle (eq. 32, C_o > 0.5)
    and no segment cuts an inflated polygon (eq. 33), else ``inf`` (eqs. 34, 36). MD_Fit is
    the length of the polyline start → via-points → end [m] (eq. 35). S = Σ_j wrap(ψ_j - ψ°_j)²
    [rad²] over its segments and the two that join it to the samples just outside the window,
    ψ_j the segment's direction and ψ°_j that of the original segment it replaces: how far the
    detour turns away from the path. ``smoothness = 0`` is the paper's fitness.

    Args:
        window: (phi + 2, 2) the original samples start..end [m], phi >= 1.
        nets: the (inflated) obstacle models.
        smoothness: weight of S [m/rad²], >= 0.
        before, after: (2,) the original samples just before start and just after end, or
            None at the ends of the reference [m].
        origin: (3,) the robot's pose (x, y, theta) [m, m, rad] when the detour begins there
            instead of at ``window[0]`` (a window that begins at sample 0): the polyline starts
            at (x, y), and S compares its first segment with the robot's heading theta (the
            others with the original path).

    Returns:
        cost: (n, phi) offsets [m] -> (n,) costs; base: (phi, 2) the original via samples;
        normal: (2,) n.

    Raises:
        ValueError: the window's first and last samples coincide (no chord).
    """
    win = np.asarray(window, dtype=np.float64)
    base = win[1:-1]
    chord = win[-1] - win[0]
    size = math.hypot(chord[0], chord[1])
    if size < 1e-9:
        raise ValueError(f"the window's first and last samples coincide at {win[0].tolist()}")
    normal = np.array([-chord[1], chord[0]]) / size
    head = [np.asarray(before, dtype=np.float64)[None]] if before is not None else []
    tail = [np.asarray(after, dtype=np.float64)[None]] if after is not None else []
    lead = np.concatenate([*head, win[:1]])  # kept samples up to start
    trail = np.concatenate([win[-1:], *tail])  # kept samples from end
    original = np.concatenate([lead, base, trail])
    psi0 = np.arctan2(*np.diff(original, axis=0)[:, ::-1].T)
    if origin is not None:
        pose = np.asarray(origin, dtype=np.float64).reshape(3)
        lead = lead.copy()
        lead[-1] = pose[:2]
        psi0[len(head)] = pose[2]
        chord = win[-1] - lead[-1]
        size = math.hypot(chord[0], chord[1])
        if size < 1e-9:
            raise ValueError(f"origin coincides with the window's last sample {win[-1].tolist()}")
        normal = np.array([-chord[1], chord[0]]) / size
    first, last = len(head), len(original) - len(tail)  # path = full[first:last]

    def cost(offsets: FloatArray) -> FloatArray:
        via = base + offsets[..., None] * normal  # (n, phi, 2)
        n = len(offsets)
        full = np.concatenate(
            [
                np.broadcast_to(lead, (n, *lead.shape)),
                via,
                np.broadcast_to(trail, (n, *trail.shape)),
            ],
            axis=1,
        )
        path = full[:, first:last]
        step = np.diff(path, axis=1)
        value = np.sum(np.hypot(step[..., 0], step[..., 1]), axis=1)
        if smoothness > 0.0:
            steps = np.diff(full, axis=1)
            turn = wrap_angle(np.arctan2(steps[..., 1], steps[..., 0]) - psi0)
            value = value + smoothness * np.sum(turn**2, axis=1)
        # eq. 32 on the via-points, eq. 33 on every segment, eq. 34: both must hold.
        inside, hit = _path_hits(path, nets)
        collides = np.any(inside[:, 1:-1], axis=1) | np.any(hit, axis=1)
        return np.where(collides, np.inf, value)

    return cost, base, normal


def _search_range(window: FloatArray, nets: Sequence[ObstacleNet]) -> float:
    """R: 1.5 × the farthest vertex of the obstacles met from its nearest window sample + 5 cm."""
    hit = [net for net in nets if np.any(_path_hits(window, [net])[1])]
    verts = np.concatenate([net.vertices for net in (hit or nets)])
    gap = np.hypot(*(verts[:, None, :] - window[None, :, :]).transpose(2, 0, 1))
    return 1.5 * float(np.max(np.min(gap, axis=1))) + 0.05


def _ramp(crossing: Crossing, start: int, end: int) -> FloatArray:
    """(phi,) 1 on the crossing's inner samples, falling linearly to 0 at the window's ends."""
    k = np.arange(start + 1, end, dtype=np.float64)
    first, last = max(crossing.start, start) + 1, min(crossing.end, end) - 1
    up = (k - start) / max(first - start, 1)
    down = (end - k) / max(end - last, 1)
    return np.clip(np.minimum(up, down), 0.0, 1.0)


def _seeds(
    cost: CostFn,
    bound: FloatArray,
    ramp: FloatArray,
    n_particles: int,
    rng: np.random.Generator,
    spread: float = 0.1,
) -> FloatArray:
    """Starting positions for the swarm: the best simple detours and jittered copies of the best.

    Candidates: the ramp profile (:func:`_ramp`) and a flat plateau, each at 16 heights up to
    the search bound. In a window widened by many samples almost all of the box has infinite
    cost, so a swarm spread uniformly over it has nearly no feasible particle and drifts only
    towards gbest; started around the lowest feasible ramp it refines a smooth detour.

    Args:
        cost: the vectorised fitness.
        bound: (phi,) the far end of the box on this side [m].
        ramp: (phi,) the ramp profile in [0, 1].
        n_particles: swarm size; that many seeds are returned (fewer if nothing is feasible).
        rng: random generator for the jitter.
        spread: jitter standard deviation as a fraction of |bound|.

    Returns:
        (s, phi) seeds, s <= n_particles: the four best feasible candidates, then copies of
        the best with Gaussian jitter; the far plateau alone if no candidate is feasible.
    """
    heights = np.linspace(1.0 / 16.0, 1.0, 16)[:, None]
    candidates = np.concatenate([heights * ramp * bound, heights * bound])
    values = cost(candidates)
    order = np.argsort(values, kind="stable")
    best = [candidates[i] for i in order[: min(4, n_particles)] if np.isfinite(values[i])]
    if not best:
        return bound[None].copy()
    lower, upper = np.minimum(0.0, bound), np.maximum(0.0, bound)
    jitter = rng.normal(0.0, spread, (n_particles - len(best), len(bound))) * np.abs(bound)
    return np.concatenate([np.stack(best), np.clip(best[0] + jitter, lower, upper)])


def _plan_window(
    xy: FloatArray,
    crossing: Crossing,
    start: int,
    end: int,
    nets: Sequence[ObstacleNet],
    dt: float,
    params: PlannerParams,
    rng: np.random.Generator,
    origin: FloatArray | None = None,
) -> Detour:
    """PSO on both sides of the path between samples ``start`` and ``end``.

    ``origin``, the robot's pose at t = 0, replaces sample 0 when the window begins there.
    """
    phi = end - start - 1
    if phi < 1:
        return _failed(crossing, "no sample between start and end to move", start, end)
    window = xy[start : end + 1]
    at_robot = start == 0 and origin is not None
    first = origin[:2] if at_robot and origin is not None else window[0]
    if math.hypot(*(window[-1] - first)) < 1e-9:
        return _failed(crossing, "start and end samples coincide: no chord normal", start, end)
    before = xy[start - 1] if start > 0 else None
    after = xy[end + 1] if end + 1 < len(xy) else None
    cost, base, normal = detour_cost(
        window, nets, params.smoothness, before, after, origin if at_robot else None
    )
    reach = params.search_range or _search_range(window, nets)
    ramp = _ramp(crossing, start, end)
    best: tuple[float, int, FloatArray, FloatArray] | None = None
    for side in (1, -1):
        bound = np.full(phi, side * reach)
        lower, upper = np.minimum(0.0, bound), np.maximum(0.0, bound)
        seeds = _seeds(cost, bound, ramp, params.pso.n_particles, rng)
        position, value, history = minimize(cost, lower, upper, params.pso, rng, seeds)
        if best is None or value < best[0]:
            best = (value, side, position, history)
    assert best is not None
    value, side, offsets, history = best
    if not math.isfinite(value):
        reason = f"no collision-free detour between samples {start} and {end}"
        return _failed(crossing, reason, start, end, history)
    via = base + offsets[:, None] * normal
    path = np.concatenate([first[None], via, window[-1:]])
    seg = np.hypot(*np.diff(path, axis=0).T)
    length = float(np.sum(seg))
    speed = length / (phi * dt)  # eqs. 37–38
    max_segment_speed = float(np.max(seg) / dt)
    reason = ""
    if not speed < params.v_max:
        reason = (
            f"detour of {length:.3f} m over {phi} samples needs {speed:.3f} m/s >= "
            f"v_max = {params.v_max} m/s (eqs. 37-38)"
        )
    elif params.check_segment_speed and not max_segment_speed < params.v_max:
        reason = f"a detour segment needs {max_segment_speed:.3f} m/s >= v_max = {params.v_max} m/s"
    return Detour(
        crossing=crossing,
        start=start,
        end=end,
        via_points=via,
        offsets=offsets,
        side=side,
        length=length,
        speed=speed,
        max_segment_speed=max_segment_speed,
        history=history,
        ok=not reason,
        reason=reason,
        cost=value,
    )


def _plan_crossing(
    xy: FloatArray,
    crossing: Crossing,
    lo: int,
    hi: int,
    nets: Sequence[ObstacleNet],
    dt: float,
    params: PlannerParams,
    rng: np.random.Generator,
    origin: FloatArray | None = None,
) -> tuple[Detour, int]:
    """Plan one crossing, widening its window within [lo, hi] until a detour works.

    Returns:
        The detour (the last attempt when none works) and -1 / +1 when widening was stopped
        by the previous / next window (the caller merges and retries), else 0.
    """
    k = len(xy)
    if crossing.start < 0:
        return _failed(crossing, "the first reference sample is inside an obstacle"), 0
    if crossing.end >= k:
        return _failed(crossing, "the last reference sample is inside an obstacle"), 0
    detour = _failed(crossing, "not planned")
    first = params.extend
    for widen in range(first, first + params.max_widen + 1):
        start, end = max(crossing.start - widen, lo), min(crossing.end + widen, hi)
        if widen > first and (start, end) == (detour.start, detour.end):
            break  # boxed in on both sides
        detour = _plan_window(xy, crossing, start, end, nets, dt, params, rng, origin)
        if detour.ok:
            return detour, 0
    reach = params.extend + params.max_widen
    if detour.start == lo and lo > 0 and crossing.start - reach < lo:
        return detour, -1
    if detour.end == hi and hi < k - 1 and crossing.end + reach > hi:
        return detour, 1
    return detour, 0


@dataclasses.dataclass(frozen=True, eq=False)
class ReplanResult:
    """The outcome of :func:`replan`.

    Attributes:
        ok: every crossing got a detour and the new reference is collision-free.
        reason: why not, empty when ok (the policy warns and falls back).
        reference: the re-planned reference, same K and dt as the original; detours that
            failed leave their samples unchanged.
        original: the reference given.
        crossings: what :func:`find_crossing` found on the original.
        detours: one per (merged) crossing, in order.
        nets: the obstacle models used (inflated).
    """

    ok: bool
    reason: str
    reference: Reference
    original: Reference
    crossings: tuple[Crossing, ...]
    detours: tuple[Detour, ...]
    nets: tuple[ObstacleNet, ...]


def replan(
    reference: Reference,
    obstacles_vertices: Sequence[ArrayLike],
    params: PlannerParams | None = None,
    rng: np.random.Generator | None = None,
    name: str | None = None,
    origin: ArrayLike | None = None,
) -> ReplanResult:
    """Find every crossing of the reference with an obstacle and splice a PSO detour into it.

    The via-points replace the samples between start and end one for one, so the number of
    samples, dt and the clock are unchanged; theta_r, v_r and omega_r are recomputed by
    :meth:`Reference.from_positions` (docs/paper-notes.md §6). Never raises for an unavoidable
    obstacle: it returns ``ok=False`` with a reason.

    Args:
        reference: the reference to re-plan.
        obstacles_vertices: convex polygons, each (M, 2) [m] (not yet inflated).
        params: planner settings (default :class:`PlannerParams`).
        rng: random generator for PSO (default ``numpy.random.default_rng(0)``).
        name: name of the new reference (default ``"<name>_replanned"``).
        origin: (3,) the robot's pose (x, y, theta) at t = 0 [m, m, rad], if known. A detour
            whose window begins at sample 0 then begins at the robot, along its heading,
            rather than at the reference's first sample (sample 0 of the new reference is
            moved there): a robot that starts off the path is not sent back across it on the
            way round an obstacle just ahead.
    """
    params = params or PlannerParams()
    pose0 = None if origin is None else np.asarray(origin, dtype=np.float64).reshape(3)
    rng = rng if rng is not None else np.random.default_rng(0)
    nets = build_nets(obstacles_vertices, p=params.p, inflate=params.inflate)
    xy = np.stack([reference.x, reference.y], axis=1)
    crossings = tuple(find_crossing(xy, nets)) if nets else ()
    pending = list(crossings)
    detours: list[Detour] = []
    k = len(xy)
    i = 0
    while i < len(pending):
        lo = detours[-1].end if detours else 0
        hi = pending[i + 1].start if i + 1 < len(pending) else k - 1
        detour, blocked = _plan_crossing(
            xy, pending[i], lo, hi, nets, reference.dt, params, rng, pose0
        )
        if blocked == 1:
            pending[i : i + 2] = [Crossing(pending[i].start, pending[i + 1].end)]
            continue
        if blocked == -1:
            previous = detours.pop()
            i -= 1
            pending[i : i + 2] = [Crossing(previous.crossing.start, pending[i + 1].end)]
            continue
        detours.append(detour)
        i += 1
    new_xy = xy.copy()
    for d in detours:
        if d.ok:
            new_xy[d.start + 1 : d.end] = d.via_points
            if d.start == 0 and pose0 is not None:
                new_xy[0] = pose0[:2]
    new_ref = Reference.from_positions(
        new_xy[:, 0], new_xy[:, 1], reference.dt, name=name or f"{reference.name}_replanned"
    )
    reasons = [f"samples {d.start}..{d.end}: {d.reason}" for d in detours if not d.ok]
    if not reasons and nets:
        left = find_crossing(new_xy, nets)
        if left:
            reasons.append(f"the re-planned reference still crosses an obstacle at {left}")
    return ReplanResult(
        ok=not reasons,
        reason="; ".join(reasons),
        reference=new_ref,
        original=reference,
        crossings=crossings,
        detours=tuple(detours),
        nets=nets,
    )


def replan_task(task: Task, params: PlannerParams | None, seed: int) -> ReplanResult:
    """:func:`replan` of an episode's task: its reference round its obstacles, from its initial
    pose, PSO drawing from ``numpy.random.default_rng(seed)``. What ``cognitive`` and ``nmpc``
    do at an episode start, so that with one seed they plan one path."""
    return replan(
        task.reference,
        [np.asarray(p) for p in task.obstacles.polygons],
        params,
        np.random.default_rng(seed),
        origin=task.initial_pose,
    )


def stop_short(result: ReplanResult, origin: ArrayLike | None = None) -> tuple[Reference, int]:
    """The fallback when re-planning fails: follow the plan, then stop before the obstacle.

    The reference is ``result.reference`` (the detours that worked are spliced in) up to the
    start sample of the first crossing that got no detour (the sample just before the path
    meets the inflated obstacle, so at least ``inflate`` minus the robot's radius from it), and
    that sample repeated for the rest of the episode (v_r = omega_r = 0); if every detour
    worked but the spliced reference still meets an obstacle, up to the start of the first
    such crossing. If the reference's first sample is already inside an obstacle, every sample
    is ``origin`` (the robot holds its initial position), or the first sample when no origin is
    given.

    Args:
        result: a :func:`replan` result.
        origin: (2,) or (3,) the robot's initial position or pose [m, m, rad].

    Returns:
        (reference, sample): the fallback reference, same K and dt, and the sample it stops at
        (0 when it holds from the start); ``(result.reference, -1)`` when ``result.ok``.
    """
    if result.ok:
        return result.reference, -1
    ref = result.reference
    starts = [d.crossing.start for d in result.detours if not d.ok]
    if not starts:  # every detour worked, yet the spliced reference still meets an obstacle
        left = find_crossing(np.stack([ref.x, ref.y], axis=1), result.nets)
        starts = [c.start for c in left] or [-1]
    x, y = ref.x.copy(), ref.y.copy()
    sample = max(min(starts), 0)
    if min(starts) < 0:
        if origin is not None:
            point = np.asarray(origin, dtype=np.float64).reshape(-1)[:2]
            x[:], y[:] = point[0], point[1]
        else:
            x[:], y[:] = x[0], y[0]
    else:
        x[sample:], y[sample:] = x[sample], y[sample]
    stopped = Reference.from_positions(x, y, ref.dt, name=f"{ref.name}_stopped")
    return stopped, sample
