"""The project's public interface, walked once for the tests that check it.

``tests/test_docstrings.py`` (every parameter documented) and ``tests/test_public_types.py`` (no
``Any`` in a signature) look at the same callables: each name in a package's ``__all__`` that
the project defines, and for a class the public methods it defines or inherits from the
project's own classes (a private base's public methods are part of the class's interface; the
first definition in the MRO wins).
"""

from __future__ import annotations

import inspect
import types
from collections.abc import Callable, Iterator
from collections.abc import Set as AbstractSet

PACKAGES = ("preempt_base", "vehicle", "scenarios", "scenarios.io", "study", "study.recorder",
            "constraints", "planner", "planner.mpc", "benchmarks", "preempt_cli")
"""The packages whose ``__all__`` is the public interface."""


def is_own(obj: object, package: str) -> bool:
    """True for an object defined in this project (not re-exported from a dependency)."""
    root = getattr(obj, "__module__", "") or ""
    return root.split(".")[0] == package.split(".")[0]


def public_objects(module: types.ModuleType, skip_modules: AbstractSet[str] = frozenset()
                   ) -> Iterator[tuple[str, type | Callable[..., object]]]:
    """``(label, object)`` for each class or function of ``module.__all__`` the project defines.

    Objects defined in a module of ``skip_modules`` are left out, whichever package exports them.
    """
    for name in getattr(module, "__all__", ()):
        obj = getattr(module, name)
        if not is_own(obj, module.__name__) or getattr(obj, "__module__", "") in skip_modules:
            continue
        if inspect.isclass(obj) or inspect.isfunction(obj) or inspect.isfunction(inspect.unwrap(obj)):
            yield f"{module.__name__}.{name}", obj


def public_methods(cls: type, include: Callable[[type, str], bool] = lambda klass, name: False,
                   properties: bool = False) -> Iterator[tuple[str, Callable[..., object]]]:
    """``(name, function)`` for each public method of ``cls`` (see the module docstring).

    ``include(klass, name)`` admits a dunder or private name as well (e.g. ``__init__``);
    ``properties`` adds each property's getter.
    """
    seen: set[str] = set()
    for klass in cls.__mro__:
        if not is_own(klass, cls.__module__):
            continue
        for name, member in vars(klass).items():
            if (name.startswith("_") and not include(klass, name)) or name in seen:
                continue
            seen.add(name)
            if isinstance(member, staticmethod | classmethod):
                member = member.__func__
            if properties and isinstance(member, property):
                member = member.fget
            if inspect.isfunction(member):
                yield name, member
