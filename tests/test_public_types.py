"""No public signature says ``Any``: the house rule "type hints everywhere, no ``Any`` in public
signatures", checked.

For each name in a package's ``__all__`` that is a function or a class (the same walk as
``tests/test_docstrings.py``), every parameter and return annotation of the function, of the
class's ``__init__`` and of each public method and property the class defines or inherits from
the project's own classes, and every dataclass field's annotation, must not contain
``typing.Any``. Annotations are strings (``from __future__ import annotations`` everywhere), so
each is evaluated in its module's namespace: a named alias that hides an ``Any``
(``Rhs = Callable[[Any], Any]``) is found as well. A name that only exists for the type checker
(imported under ``TYPE_CHECKING``) cannot be evaluated; such an annotation is read as text and
each of its names that the module does define is resolved and checked.
"""

from __future__ import annotations

import ast
import builtins
import dataclasses
import importlib
import inspect
import sys
import types
import typing
from collections.abc import Callable, Iterator, Mapping
from collections.abc import Set as AbstractSet

import pytest

from tests.public_api import PACKAGES, public_methods, public_objects

# Modules other work is rewriting at this moment: their ``Any`` goes when that work lands, and
# each entry must then go too (the pending test below fails once a module is clean, so the list
# cannot outlive its reason).
PENDING_MODULES: dict[str, str] = {}


def _contains_any(hint: object) -> bool:
    """True when the evaluated annotation ``hint`` is ``Any`` or has ``Any`` among its arguments."""
    if hint is typing.Any:
        return True
    if isinstance(hint, list | tuple):  # a Callable's parameter list
        return any(_contains_any(h) for h in hint)
    if isinstance(hint, str | typing.ForwardRef):  # left unevaluated inside a generic
        text = hint if isinstance(hint, str) else hint.__forward_arg__
        return "Any" in _names(text)
    args = typing.get_args(hint)
    if args and any(_contains_any(a) for a in args if not isinstance(a, int | bool | type(...))):
        return True
    # A type alias statement or a NewType keeps its target behind an attribute.
    for attribute in ("__value__", "__supertype__"):
        target = getattr(hint, attribute, None)
        if target is not None and _contains_any(target):
            return True
    return False


def _names(text: str) -> set[str]:
    """The identifiers in the annotation text (``typing.Any`` gives ``Any``)."""
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError:
        return {text}
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Name):
            names.add(node.id)
        elif isinstance(node, ast.Attribute):
            names.add(node.attr)
    return names


def _annotation_has_any(annotation: object, namespace: Mapping[str, object]) -> bool:
    """True when ``annotation`` (a string or an object) refers to ``typing.Any``."""
    if not isinstance(annotation, str):
        return _contains_any(annotation)
    try:
        hint = eval(annotation, dict(namespace))  # the text of an annotation of the project's own code
    except (NameError, AttributeError, TypeError):
        # A TYPE_CHECKING-only name: check the text, and every name the module does define.
        names = _names(annotation)
        if "Any" in names:
            return True
        return any(_contains_any(namespace[n]) for n in names
                   if n in namespace and not isinstance(namespace[n], types.ModuleType))
    return _contains_any(hint)


def _namespace(obj: object) -> dict[str, object]:
    """The globals an annotation of ``obj`` is written in (its module's, over the builtins)."""
    module = sys.modules.get(getattr(obj, "__module__", "") or "")
    return {**vars(builtins), **(vars(module) if module else {})}


def _check_function(label: str, function: Callable[..., object]) -> Iterator[str]:
    function = inspect.unwrap(function)
    namespace = {**_namespace(function), **getattr(function, "__globals__", {})}
    for name, annotation in getattr(function, "__annotations__", {}).items():
        if name.startswith("_"):  # a private parameter is not part of the interface
            continue
        if _annotation_has_any(annotation, namespace):
            where = "return" if name == "return" else f"parameter {name!r}"
            yield f"{label}: {where} is annotated {annotation!r}, which contains Any"


def _check_class(label: str, cls: type) -> Iterator[str]:
    if dataclasses.is_dataclass(cls):
        namespace = _namespace(cls)
        for field in dataclasses.fields(cls):
            if not field.name.startswith("_") and _annotation_has_any(field.type, namespace):
                yield f"{label}: field {field.name!r} is annotated {field.type!r}, which contains Any"
    # The constructor too, unless it is a dataclass's, which repeats the fields checked above.
    def constructor(klass: type, name: str) -> bool:
        return name == "__init__" and not dataclasses.is_dataclass(klass)

    for name, member in public_methods(cls, constructor, properties=True):
        yield from _check_function(f"{label}.{name}", member)


def check_module(module: types.ModuleType, skip_modules: AbstractSet[str] = frozenset()) -> list[str]:
    """Every public annotation in ``module.__all__`` that contains ``typing.Any``.

    Parameters
    ----------
    module
        A module or package with an ``__all__``.
    skip_modules
        Names of modules whose classes and functions are not checked (where they are defined,
        whichever package exports them).

    Returns
    -------
    list of str
        One line per offending annotation, empty when all is well.
    """
    problems: list[str] = []
    for label, obj in public_objects(module, skip_modules):
        problems += _check_class(label, obj) if inspect.isclass(obj) else _check_function(label, obj)
    return problems


def assert_no_public_any(module: types.ModuleType, skip_modules: AbstractSet[str] = frozenset()) -> None:
    """Fail with every annotation :func:`check_module` finds in ``module``.

    Parameters
    ----------
    module
        A module or package with an ``__all__``.
    skip_modules
        As for :func:`check_module`.
    """
    problems = check_module(module, skip_modules)
    assert not problems, f"{len(problems)} public annotations with Any:\n" + "\n".join(problems)


@pytest.mark.parametrize("package", PACKAGES)
def test_no_public_signature_uses_any(package):
    assert_no_public_any(importlib.import_module(package), frozenset(PENDING_MODULES))


@pytest.mark.parametrize("module", [
    pytest.param(name, marks=pytest.mark.xfail(reason=reason, strict=True, raises=AssertionError))
    for name, reason in PENDING_MODULES.items()])
def test_pending_modules_still_use_any(module):
    package = importlib.import_module(module.rsplit(".", 1)[0])
    importlib.import_module(module)
    others = frozenset(sys.modules) - {module}
    assert_no_public_any(package, others)


# The test of the test: a small fake module with each kind of offence, and what may stay.

_FAKE = '''
from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from somewhere_else import Hidden

__all__ = ["fine", "takes_any", "returns_any", "nested", "aliased", "qualified", "hidden",
           "hidden_alias", "Settings", "Tool"]

Rhs = Callable[[Any], float]


def fine(a: Mapping[str, object], _cache: Any = None, *rest: float) -> Sequence[int]:
    return ()


def takes_any(a: Any) -> None:
    pass


def returns_any() -> Any:
    pass


def nested(a: dict[str, list[Any]] | None) -> None:
    pass


def aliased(f: Rhs) -> None:
    pass


def qualified(a: typing.Any) -> None:
    pass


def hidden(a: Hidden) -> Hidden:
    pass


def hidden_alias(a: Hidden | Rhs) -> None:
    pass


@dataclasses.dataclass(frozen=True)
class Settings:
    speed_mps: float = 1.0
    extras: dict[str, Any] = dataclasses.field(default_factory=dict)
    _memo: Any = None


class _Base:
    def tune(self, gain: Any) -> None:
        pass


class Tool(_Base):
    def __init__(self, size: Any) -> None:
        self.size = size

    @property
    def weight(self) -> Any:
        return 1.0

    def _private(self, x: Any) -> Any:
        return x
'''


@pytest.fixture
def fake_module(tmp_path, monkeypatch):
    (tmp_path / "types_fake.py").write_text(_FAKE)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "types_fake", raising=False)
    return importlib.import_module("types_fake")


def test_the_check_finds_each_kind_of_offence(fake_module):
    assert check_module(fake_module) == [
        "types_fake.takes_any: parameter 'a' is annotated 'Any', which contains Any",
        "types_fake.returns_any: return is annotated 'Any', which contains Any",
        "types_fake.nested: parameter 'a' is annotated 'dict[str, list[Any]] | None', which contains Any",
        "types_fake.aliased: parameter 'f' is annotated 'Rhs', which contains Any",
        "types_fake.qualified: parameter 'a' is annotated 'typing.Any', which contains Any",
        "types_fake.hidden_alias: parameter 'a' is annotated 'Hidden | Rhs', which contains Any",
        "types_fake.Settings: field 'extras' is annotated 'dict[str, Any]', which contains Any",
        "types_fake.Tool.__init__: parameter 'size' is annotated 'Any', which contains Any",
        "types_fake.Tool.weight: return is annotated 'Any', which contains Any",
        "types_fake.Tool.tune: parameter 'gain' is annotated 'Any', which contains Any",
    ]


def test_the_package_test_fails_on_a_module_with_any(fake_module):
    with pytest.raises(AssertionError, match=r"10 public annotations with Any:\n.*takes_any"):
        assert_no_public_any(fake_module)


def test_skipped_modules_are_not_checked(fake_module):
    assert check_module(fake_module, frozenset({"types_fake"})) == []
