"""The study episodes' fingerprint: the same for the same code, another for other episodes."""

from __future__ import annotations

import pytest

from benchmarks.episode_hash import format_episode_hash, study_episode_hash
from preempt_base import InvalidInputError


def test_the_same_episodes_give_the_same_hash_and_others_another():
    one = study_episode_hash(["lane-keeping"], [0], ["van-near-uni"])
    again = study_episode_hash(["lane-keeping"], [0], ["van-near-uni"])
    other = study_episode_hash(["lane-keeping"], [0], ["truck-far-bi"])
    assert one == again and one.digest != other.digest
    assert one.episodes == 1 and one.goals == {"lane-keeping": 1} and one.others == ()
    assert format_episode_hash(one).startswith(f"episode hash {one.digest[:16]} (1 episodes)")


def test_an_empty_selection_and_an_unknown_policy_are_refused():
    with pytest.raises(InvalidInputError, match="must each name at least one"):
        study_episode_hash([], [0])
    with pytest.raises(InvalidInputError, match="unknown policy 'nobody'"):
        study_episode_hash(["nobody"], [0], ["van-near-uni"])
