"""Planner cycle time with a crowd of road users in view, side by side with the study street.

The same study episodes run twice per seed, interleaved episode by episode so that both see the
same machine load: once as the study has them, once with ``n_users`` further road users added to
what the planner perceives every cycle (oncoming cars, cyclists beside the kerb, pedestrians
on the pavement, parked cars at the far kerb, all within the 100 m around the ego and none in
its lane, so the episodes drive the same way and only the work per cycle grows; see
:func:`crowd_around`).
:func:`time_crowded_cycles` reports the cycle-time median and 99th percentile of both and the
ratio of the medians.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmarks.closed_loop import PolicyStep, run_episode
from benchmarks.policies import make_policy
from preempt_base import InvalidInputError
from preempt_base.validation import require_range
from scenarios import STUDY_SCENARIO_NAMES, ScenarioSpec, study_scenario

__all__ = ["CrowdTiming", "crowd_around", "format_crowd_timing", "time_crowded_cycles"]


@dataclass(frozen=True)
class _Crowded:
    """One perceived road user of the crowd (the perception contract's fields)."""

    kind: str
    """Road-user kind."""
    s_m: float
    """Arc length of its centre [m]."""
    d_m: float
    """Lateral offset of its centre [m]."""
    length_m: float
    """Length [m]."""
    width_m: float
    """Width [m]."""
    vs_mps: float = 0.0
    """Velocity along the road [m/s]."""
    vd_mps: float = 0.0
    """Velocity across the road [m/s]."""
    parked: bool = False
    """Never moves."""


def crowd_around(spec: ScenarioSpec, ego_s_m: float, n_users: int, t_s: float = 0.0) -> list[_Crowded]:
    """``n_users`` road users in the 100 m around ``ego_s_m`` at time ``t_s``, none in the ego's lane.

    Each moves at its own velocity from an even spread at t = 0 (parked cars stand), and one that
    leaves the 100 m window at one end comes back in at the other: a crowd of the same size
    all the time, whose parked cars stand where they stood while in view.
    """
    road = spec.road
    right, left = road.right_edge_d_m, road.left_edge_d_m
    start = ego_s_m - 20.0
    rows = []
    for i in range(n_users):
        kind = i % 4
        speed = (-9.0 if road.traffic == "bi" else 9.0, 4.0, 0.0, 0.0)[kind]
        s = start + (100.0 * (i + 0.5) / n_users + speed * t_s - start) % 100.0
        if kind == 0:  # driving in the other lane, against the ego on a two-way street
            vs = -9.0 if road.traffic == "bi" else 9.0
            rows.append(_Crowded("car", s, road.lane_width_m, 4.5, 1.8, vs))
        elif kind == 1:  # a cyclist on a cycle path beside the kerb
            rows.append(_Crowded("bicycle", s, right - 1.5, 1.8, 0.6, 4.0))
        elif kind == 2:  # a pedestrian on the pavement
            rows.append(_Crowded("pedestrian", s, right - 3.0, 0.6, 0.6, 1.2, 0.0))
        else:  # parked at the far kerb
            rows.append(_Crowded("car", s, left + 1.2, 4.5, 1.8, parked=True))
    return rows


class _WithCrowd:
    """A planner policy that perceives the crowd as well."""

    def __init__(self, inner: Any, n_users: int) -> None:
        self.inner, self.n_users = inner, n_users
        self.name = getattr(inner, "name", "policy")
        self._spec: ScenarioSpec | None = None

    def reset(self, spec: ScenarioSpec, seed: int) -> None:
        self._spec = spec
        self.inner.reset(spec, seed)

    def act(self, ego_state: np.ndarray, visible_objects: list[Any], t_s: float) -> PolicyStep:
        spec = self._spec
        if spec is None:  # pragma: no cover - run_episode resets first
            raise InvalidInputError("call reset(spec, seed) before act()")
        s, _d = spec.road.reference_path.to_frenet(ego_state[0], ego_state[1])
        crowd = crowd_around(spec, float(s), self.n_users, t_s)
        step: PolicyStep = self.inner.act(ego_state, [*visible_objects, *crowd], t_s)
        return step


@dataclass(frozen=True)
class CrowdTiming:
    """Cycle times of one policy, the study street against the same street with a crowd."""

    policy: str
    """The planner policy."""
    n_users: int
    """Road users added to perception every cycle."""
    episodes: int
    """Episodes of each kind."""
    cycles: int
    """Planner cycles of each kind (the fewer of the two)."""
    study_median_ms: float
    """Median cycle on the study street [ms]."""
    study_p99_ms: float
    """99th percentile on the study street [ms]."""
    crowd_median_ms: float
    """Median cycle with the crowd [ms]."""
    crowd_p99_ms: float
    """99th percentile with the crowd [ms]."""

    @property
    def median_ratio(self) -> float:
        """Crowd median over study median."""
        return self.crowd_median_ms / self.study_median_ms


def time_crowded_cycles(policy: str = "learned", n_users: int = 30, seeds: Sequence[int] = range(3),
                        scenarios: Sequence[str] = STUDY_SCENARIO_NAMES) -> CrowdTiming:
    """Time the planner on the study episodes with and without ``n_users`` more in view.

    See the module docstring; ``seeds`` x ``scenarios`` episodes of each kind.
    """
    require_range("n_users", n_users, 1, 10_000, low_inclusive=True)
    plain, crowded = make_policy(policy), _WithCrowd(make_policy(policy), n_users)
    study: list[np.ndarray] = []
    crowd: list[np.ndarray] = []
    episodes = 0
    for seed in seeds:
        for name in scenarios:
            spec = study_scenario(name)
            for target, runner in ((study, plain), (crowd, crowded)):
                cycles = run_episode(spec, runner, seed).cycle_times_s
                target.append(cycles[np.isfinite(cycles)])
            episodes += 1
    a, b = np.concatenate(study) * 1e3, np.concatenate(crowd) * 1e3
    return CrowdTiming(policy=policy, n_users=n_users, episodes=episodes, cycles=int(min(a.size, b.size)),
                       study_median_ms=float(np.median(a)), study_p99_ms=float(np.percentile(a, 99)),
                       crowd_median_ms=float(np.median(b)), crowd_p99_ms=float(np.percentile(b, 99)))


def format_crowd_timing(timing: CrowdTiming) -> str:
    """A two-row table of the timing."""
    ratio = timing.median_ratio
    return "\n".join([
        f"| {timing.policy}, {timing.episodes} episodes each | median | p99 |",
        "|---|---:|---:|",
        f"| study street | {timing.study_median_ms:.3f} ms | {timing.study_p99_ms:.3f} ms |",
        f"| + {timing.n_users} road users in view | {timing.crowd_median_ms:.3f} ms | "
        f"{timing.crowd_p99_ms:.3f} ms |",
        f"median ratio {ratio:.2f}" if math.isfinite(ratio) else "median ratio n/a",
    ])
