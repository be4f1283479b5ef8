"""Every public parameter is documented (in the style of python-control's docstring test).

For each name in a package's ``__all__`` that is a function or a class, and for each public
method a public class defines, every parameter of the signature must be named in the numpydoc
``Parameters`` section, and every name there must be a parameter. A class's parameters are its
``__init__``'s, documented in the class docstring or in ``__init__``'s own. A dataclass field is
documented by the project's convention, the string literal right after the field, or by the
class's ``Parameters`` / ``Attributes`` section.

The sections are read by ``numpydoc.docscrape`` (the ``test`` extra), the parser Sphinx's
numpydoc extension uses, so what passes here renders as documented.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import itertools
import sys
import textwrap
import types
from collections.abc import Callable, Iterator
from collections.abc import Set as AbstractSet

import pytest

from tests.public_api import PACKAGES, public_methods, public_objects

docscrape = pytest.importorskip(
    "numpydoc.docscrape", reason='numpydoc reads the docstrings: pip install ".[test]"')

_SKIPPED_PARAMETERS = frozenset({"self", "cls"})


def _documented(doc: str | None, *sections: str) -> set[str]:
    """Names listed in the numpydoc ``sections`` of ``doc`` (``a, b : float`` names both)."""
    if not doc:
        return set()
    parsed = docscrape.NumpyDocString(inspect.cleandoc(doc))
    names: set[str] = set()
    for section in sections:
        for parameter in parsed[section]:
            names.update(part.strip().lstrip("*") for part in parameter.name.split(","))
    return names - {""}


def _signature_names(function: Callable[..., object]) -> list[str] | None:
    """Public parameter names of ``function`` (``*args`` as ``args``); None without a signature."""
    try:
        signature = inspect.signature(function)
    except (TypeError, ValueError):  # a builtin without a text signature
        return None
    # A leading underscore marks a parameter as private (an internal dataclass field, a cache
    # passed between the project's own calls): not part of the documented interface.
    return [name for name in signature.parameters
            if name not in _SKIPPED_PARAMETERS and not name.startswith("_")]


def _field_docstrings(cls: type) -> set[str]:
    """Fields of ``cls`` (and its dataclass bases) followed by a string literal in the source."""
    names: set[str] = set()
    for klass in cls.__mro__:
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            source = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        body = next(node for node in ast.parse(source).body if isinstance(node, ast.ClassDef)).body
        for field, after in itertools.pairwise(body):
            if (isinstance(field, ast.AnnAssign) and isinstance(field.target, ast.Name)
                    and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)):
                names.add(field.target.id)
    return names


def _problems(label: str, names: list[str], documented: set[str],
              also_documented: AbstractSet[str] = frozenset()) -> Iterator[str]:
    """One line per parameter without a description and per description without a parameter."""
    for name in names:
        if name not in documented and name not in also_documented:
            yield f"{label}: parameter {name!r} is not in the docstring's Parameters section"
    for name in sorted(documented - set(names)):
        yield f"{label}: {name!r} is documented but is not a parameter"


def _check_function(label: str, function: Callable[..., object]) -> Iterator[str]:
    names = _signature_names(inspect.unwrap(function))
    if names:
        yield from _problems(label, names, _documented(function.__doc__, "Parameters",
                                                       "Other Parameters"))


def _check_class(label: str, cls: type) -> Iterator[str]:
    init = cls.__dict__.get("__init__")
    is_protocol = getattr(cls, "_is_protocol", False)
    if init is not None and not is_protocol:
        names = _signature_names(init) or []
        documented = (_documented(cls.__doc__, "Parameters", "Other Parameters")
                      | _documented(init.__doc__, "Parameters", "Other Parameters"))
        fields: set[str] = set()
        if dataclasses.is_dataclass(cls):
            # The project's convention: a field's docstring follows it (or the class lists it).
            fields = _field_docstrings(cls) | _documented(cls.__doc__, "Attributes")
        yield from _problems(label, names, documented, fields)
    for name, member in public_methods(cls):
        yield from _check_function(f"{label}.{name}", member)


def check_module(module: types.ModuleType, skip_modules: AbstractSet[str] = frozenset()) -> list[str]:
    """Every problem with the parameter documentation of ``module.__all__``'s callables.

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
        One line per undocumented parameter or documented non-parameter, empty when all is well.
    """
    problems: list[str] = []
    for label, obj in public_objects(module, skip_modules):
        problems += _check_class(label, obj) if inspect.isclass(obj) else _check_function(label, obj)
    return problems


def assert_parameters_documented(module: types.ModuleType,
                                 skip_modules: AbstractSet[str] = frozenset()) -> None:
    """Fail with every problem :func:`check_module` finds in ``module``.

    Parameters
    ----------
    module
        A module or package with an ``__all__``.
    skip_modules
        As for :func:`check_module`.
    """
    problems = check_module(module, skip_modules)
    assert not problems, f"{len(problems)} undocumented:\n" + "\n".join(problems)


PENDING_MODULES: dict[str, str] = {}
"""Modules whose public parameters are not documented yet, and why. Each is checked on its own
and expected to fail (strictly: once documented, its entry must go)."""


@pytest.mark.parametrize("package", PACKAGES)
def test_every_public_parameter_is_documented(package):
    assert_parameters_documented(importlib.import_module(package), frozenset(PENDING_MODULES))


@pytest.mark.parametrize("module", [
    pytest.param(name, marks=pytest.mark.xfail(reason=reason, strict=True, raises=AssertionError))
    for name, reason in PENDING_MODULES.items()])
def test_pending_modules_still_lack_parameter_docs(module):
    package = importlib.import_module(module.rsplit(".", 1)[0])
    others = frozenset(sys.modules) - {module}
    assert_parameters_documented(package, others)


# The test of the test: a small fake module with each kind of defect.

_FAKE = '''
import dataclasses

__all__ = ["good", "missing", "extra", "Settings", "Tool", "Unlisted"]


def good(a, b=1, *rest, _cache=None, **options):
    """Fine (a private ``_cache`` needs no description).

    Parameters
    ----------
    a, b
        Two numbers.
    *rest
        More.
    **options
        Keywords.
    """


def missing(a, distance_m):
    """Forgets one.

    Parameters
    ----------
    a
        A number.
    """


def extra(a):
    """Names one too many.

    Parameters
    ----------
    a
        A number.
    b
        Not a parameter.
    """


@dataclasses.dataclass(frozen=True)
class Settings:
    """A dataclass with one field left undescribed."""

    speed_mps: float = 1.0
    """Documented by the convention."""
    limit_m: float = 2.0


class _Base:
    def tune(self, gain):
        """A public method a private base gives its subclasses."""


class Tool(_Base):
    """Documents its constructor, not its methods.

    Parameters
    ----------
    size
        How big.
    """

    def __init__(self, size):
        self.size = size

    def use(self, force_n):
        """Use it."""


class Unlisted:
    def __init__(self, anything):
        pass
'''


@pytest.fixture
def fake_module(tmp_path, monkeypatch):
    (tmp_path / "doc_fake.py").write_text(_FAKE)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "doc_fake", raising=False)
    return importlib.import_module("doc_fake")


def test_the_check_finds_each_kind_of_defect(fake_module):
    problems = check_module(fake_module)
    assert problems == [
        "doc_fake.missing: parameter 'distance_m' is not in the docstring's Parameters section",
        "doc_fake.extra: 'b' is documented but is not a parameter",
        "doc_fake.Settings: parameter 'limit_m' is not in the docstring's Parameters section",
        "doc_fake.Tool.use: parameter 'force_n' is not in the docstring's Parameters section",
        "doc_fake.Tool.tune: parameter 'gain' is not in the docstring's Parameters section",
        "doc_fake.Unlisted: parameter 'anything' is not in the docstring's Parameters section",
    ]


def test_the_package_test_fails_on_a_module_with_a_defect(fake_module):
    with pytest.raises(AssertionError, match=r"6 undocumented:\n.*'distance_m'"):
        assert_parameters_documented(fake_module)
