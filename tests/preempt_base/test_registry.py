"""The name -> item registry behind backends, policies, generator sets and scenario families."""

from __future__ import annotations

import pytest

from preempt_base import InvalidInputError, Registry


def test_register_keeps_order_and_looks_up() -> None:
    registry: Registry[int] = Registry("widget")
    registry.register("b")(2)
    registry.add("a", 1)
    assert registry.names() == ("b", "a") and list(registry) == ["b", "a"]
    assert registry.lookup("a") == 1 and registry["b"] == 2 and len(registry) == 2 and "a" in registry


@pytest.mark.parametrize("name", ["c", "", None])
def test_unknown_names_list_the_registered_ones(name: str) -> None:
    registry: Registry[int] = Registry("widget")
    registry.add("a", 1)
    with pytest.raises(InvalidInputError, match=r"unknown widget .*; choose one of \['a'\]"):
        registry.lookup(name)


def test_a_name_is_registered_once() -> None:
    registry: Registry[int] = Registry("widget")
    registry.add("a", 1)
    with pytest.raises(InvalidInputError, match="widget 'a' is already registered"):
        registry.add("a", 2)
    with pytest.raises(InvalidInputError, match="non-empty string"):
        registry.add("", 3)


def test_an_item_can_be_taken_out() -> None:
    registry: Registry[int] = Registry("thing")
    registry.add("a", 1)
    registry.add("b", 2)
    assert registry.remove("a") == 1
    assert registry.names() == ("b",) and "a" not in registry
    with pytest.raises(InvalidInputError, match="unknown thing 'a'"):
        registry.remove("a")
    registry.add("a", 3)  # the name is free again
    assert registry.names() == ("b", "a")
