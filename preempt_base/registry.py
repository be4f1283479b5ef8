"""Name -> item registries.

A registry is the one place where a solver backend, policy, generator set or scenario family is
added. A :class:`Registry` maps names to items in the order they were registered; ``register(name)`` is
a decorator, and looking up a name that is not there raises :class:`InvalidInputError` listing the
names that are.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from typing import Generic, TypeVar

from preempt_base.errors import InvalidInputError

__all__ = ["Registry"]

T = TypeVar("T")


class Registry(Mapping[str, T], Generic[T]):
    """Items by name, in the order of registration.

    Parameters
    ----------
    kind
        What the items are, for error messages (``"policy"``, ``"scenario family"``).
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._items: dict[str, T] = {}

    def register(self, name: str) -> Callable[[T], T]:
        """Register the decorated item under ``name``; a name is registered once.

        Parameters
        ----------
        name
            The name to register the decorated item under (not yet taken).
        """

        def decorate(item: T) -> T:
            self.add(name, item)
            return item

        return decorate

    def add(self, name: str, item: T) -> None:
        """Register ``item`` under ``name``.

        Parameters
        ----------
        name
            The name to register it under (not yet taken).
        item
            The item.

        Raises
        ------
        InvalidInputError
            For an empty name or one that is already registered.
        """
        if not isinstance(name, str) or not name:
            raise InvalidInputError(f"a {self.kind} name must be a non-empty string, got {name!r}")
        if name in self._items:
            raise InvalidInputError(f"{self.kind} {name!r} is already registered")
        self._items[name] = item

    def lookup(self, name: str) -> T:
        """The item registered as ``name``.

        Parameters
        ----------
        name
            A registered name.

        Raises
        ------
        InvalidInputError
            For a name that is not registered; the message lists the registered ones.
        """
        try:
            return self._items[name]
        except (KeyError, TypeError):
            raise InvalidInputError(f"unknown {self.kind} {name!r}; "
                                    f"choose one of {list(self._items)}") from None

    def remove(self, name: str) -> T:
        """Take ``name`` out of the registry and return its item.

        Parameters
        ----------
        name
            A registered name.

        Raises
        ------
        InvalidInputError
            For a name that is not registered.
        """
        item = self.lookup(name)
        del self._items[name]
        return item

    def names(self) -> tuple[str, ...]:
        """The registered names, in the order of registration."""
        return tuple(self._items)

    def __getitem__(self, name: str) -> T:
        return self._items[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, {list(self._items)})"
