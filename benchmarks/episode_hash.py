"""A fingerprint of the study's closed-loop episodes, to show that a change kept behaviour.

:func:`study_episode_hash` drives the 8 study scenes with each planner policy and seed (by
default lane keeping, rule and learned x seeds 0-2: 72 episodes, no perception latency) and
hashes every episode's states, applied inputs, envelope bounds at the ego and outcome. The
arrays are rounded to 1e-9 before hashing, so the figure is the same on every run of the same
code and changes when a plan moves by more than that. ``preempt bench episode-hash`` prints it;
run it on the code before and after a change.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from benchmarks.closed_loop import run_episode
from benchmarks.policies import make_policy
from preempt_base import InvalidInputError
from scenarios import STUDY_SCENARIO_NAMES, study_scenario

__all__ = ["EpisodeHash", "format_episode_hash", "study_episode_hash"]

_DECIMALS = 9
"""Rounding of the hashed arrays (1e-9 in their units: m, rad, m/s, m/s^2)."""


@dataclass(frozen=True)
class EpisodeHash:
    """The fingerprint of a set of study episodes."""

    digest: str
    """SHA-256 over every episode, in order (the first 16 hex digits identify it)."""
    episodes: int
    """Episodes hashed."""
    goals: dict[str, int]
    """Episodes that reached the goal, per policy."""
    others: tuple[str, ...]
    """``policy/scenario/seed: outcome (collision)`` of every episode that did not."""


def study_episode_hash(policies: Sequence[str] = ("lane-keeping", "rule", "learned"),
                       seeds: Sequence[int] = (0, 1, 2),
                       scenarios: Sequence[str] = STUDY_SCENARIO_NAMES) -> EpisodeHash:
    """Drive and hash the study's episodes (see the module docstring).

    Parameters
    ----------
    policies
        Registered policy names, in the order they are hashed.
    seeds
        Episode seeds.
    scenarios
        Study scene names.

    Raises
    ------
    InvalidInputError
        For an empty selection, or a name that is not registered.
    """
    if not policies or not seeds or not scenarios:
        raise InvalidInputError("episode hash: policies, seeds and scenarios must each name at least one")
    digest = hashlib.sha256()
    goals: dict[str, int] = {}
    others: list[str] = []
    count = 0
    for name in policies:
        policy = make_policy(name)
        goals[name] = 0
        for scenario in scenarios:
            spec = study_scenario(scenario)
            for seed in seeds:
                log = run_episode(spec, policy, int(seed))
                for array in (log.ego_states, log.applied_inputs, log.envelope_bounds):
                    digest.update(np.ascontiguousarray(np.round(array, _DECIMALS)).tobytes())
                digest.update(f"{log.outcome}:{log.collision}".encode())
                count += 1
                if log.outcome == "goal":
                    goals[name] += 1
                else:
                    others.append(f"{name}/{scenario}/{seed}: {log.outcome} ({log.collision})")
    return EpisodeHash(digest.hexdigest(), count, goals, tuple(others))


def format_episode_hash(result: EpisodeHash) -> str:
    """The fingerprint and the outcomes as text.

    Parameters
    ----------
    result
        The fingerprint of :func:`episode_hash`.
    """
    lines = [f"episode hash {result.digest[:16]} ({result.episodes} episodes)"]
    lines += [f"  {name}: {n} reached the goal" for name, n in result.goals.items()]
    lines += [f"  {other}" for other in result.others]
    return "\n".join(lines)
