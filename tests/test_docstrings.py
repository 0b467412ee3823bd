"""Docstring test (in the manner of python-control's): numpydoc docstrings on the public API.

Two scopes:

* The public API — everything in ``ocmsweep.__all__`` (functions, classes and their public
  methods) and the ``__all__`` of ``ocmsweep.api.*``, ``ocmsweep.models.builtin`` and
  ``ocmsweep.models.linear_model``: a numpydoc docstring, every parameter under
  ``Parameters``, an ``Examples`` section, and the examples run (doctest).
* The house — every public function of every module's ``__all__``: every parameter is
  documented, and every module's examples run as doctests.
"""

from __future__ import annotations

import doctest
import importlib
import inspect
import pkgutil
import typing
from pathlib import Path
from typing import Annotated

import pytest
import typer

import ocmsweep

numpydoc = pytest.importorskip("numpydoc.docscrape")

ROOT = Path(__file__).resolve().parents[1]

API_MODULES = ("ocmsweep", "ocmsweep.api.studies", "ocmsweep.api.results",
               "ocmsweep.api.commands", "ocmsweep.api.configure", "ocmsweep.models.builtin",
               "ocmsweep.models.linear_model")

def _public_modules():
    names = []
    for info in pkgutil.walk_packages(ocmsweep.__path__, "ocmsweep."):
        if not info.name.endswith("__main__"):
            names.append(info.name)
    return sorted(names)


def _own_public(module):
    """Functions and classes a module defines and lists in ``__all__``."""
    out = []
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name, None)
        if (inspect.isfunction(obj) or inspect.isclass(obj)) \
                and getattr(obj, "__module__", None) == module.__name__:
            out.append((name, obj))
    return out


def _documented(doc) -> set:
    names = set()
    for p in list(doc["Parameters"]) + list(doc["Other Parameters"]):
        for n in p.name.split(","):
            n = n.strip().lstrip("*")
            if n:
                names.add(n)
    return names


def _declared_help(func) -> set:
    """Parameters of a typer command whose help is declared with the argument or option
    (``Annotated[..., typer.Option(help=...)]`` or a ``typer.Option(...)`` default).

    ``--help`` shows that text, so the command's docstring does not repeat it (the shared
    options are declared once, in ``ocmsweep.cli._common``).
    """
    import typer.models

    try:
        hints = typing.get_type_hints(func, include_extras=True)
    except Exception:                                   # not resolvable: nothing declared
        hints = {}
    out = set()
    for name, p in inspect.signature(func).parameters.items():
        infos = [m for m in getattr(hints.get(name), "__metadata__", ())] + [p.default]
        if any(isinstance(i, typer.models.ParameterInfo) and i.help for i in infos):
            out.add(name)
    return out


def _undocumented(func) -> list:
    doc = numpydoc.NumpyDocString(inspect.getdoc(func) or "")
    params = [n for n in inspect.signature(func).parameters if n not in ("self", "cls")]
    have = _documented(doc) | _declared_help(func)
    return [n for n in params if n not in have]


def _methods(cls):
    """Public methods defined on the class itself (not properties, not inherited, not
    dataclass field defaults such as a ``fmt: Callable = lambda v: ...`` field)."""
    pydantic_hook = lambda n: n.startswith("model_") and hasattr(cls, "model_fields")  # noqa: E731
    fields = getattr(cls, "__dataclass_fields__", {})
    return [(n, f) for n, f in vars(cls).items()
            if not n.startswith("_") and not pydantic_hook(n) and n not in fields
            and (inspect.isfunction(f) or isinstance(f, classmethod))]


def _api_items():
    items = []
    for modname in API_MODULES:
        mod = importlib.import_module(modname)
        if modname == "ocmsweep":
            objs = [(n, getattr(mod, n)) for n in mod.__all__
                    if inspect.isfunction(getattr(mod, n)) or inspect.isclass(getattr(mod, n))]
        else:
            objs = _own_public(mod)
        for name, obj in objs:
            items.append(pytest.param(obj, id=f"{modname}.{name}"))
            if inspect.isclass(obj) and not issubclass(obj, Exception):
                for mname, meth in _methods(obj):
                    f = meth.__func__ if isinstance(meth, classmethod) else meth
                    items.append(pytest.param(f, id=f"{modname}.{name}.{mname}"))
    return items


@pytest.mark.parametrize("obj", _api_items())
def test_public_api_docstring(obj):
    text = inspect.getdoc(obj)
    assert text, "no docstring"
    doc = numpydoc.NumpyDocString(text)
    assert doc["Summary"], "no summary line"
    if inspect.isfunction(obj):
        missing = _undocumented(obj)
        assert not missing, f"parameters not under 'Parameters': {missing}"
    is_exception = inspect.isclass(obj) and issubclass(obj, Exception)
    if not is_exception:
        assert doc["Examples"], "no 'Examples' section"
    if inspect.isclass(obj):
        for name, prop in vars(obj).items():
            if isinstance(prop, property) and not name.startswith("_"):
                assert prop.__doc__, f"property {name} has no docstring"


@pytest.mark.parametrize("modname", [m for m in API_MODULES if m != "ocmsweep"] + ["ocmsweep"])
def test_api_examples_run(modname, monkeypatch):
    """The Examples sections of the API modules are doctests and pass (from the repo root,
    where ``configs/`` resolves)."""
    monkeypatch.chdir(ROOT)
    mod = importlib.import_module(modname)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                          verbose=False, report=True)
    assert res.attempted > 0
    assert res.failed == 0


CORE_MODULES = ["ocmsweep.core.delay", "ocmsweep.core.integrator", "ocmsweep.core.kernels",
                "ocmsweep.core.lqg", "ocmsweep.core.lyapunov", "ocmsweep.core.norms",
                "ocmsweep.core.ocm", "ocmsweep.core.simulate", "ocmsweep.core.stability"]


@pytest.mark.parametrize("modname", CORE_MODULES)
def test_core_examples_run(modname):
    """The Examples sections of the numerical core are doctests and pass (their numbers are
    hand-checkable cases: the paper's scalar system, Eq. (29), Eq. (33) limits, ...)."""
    mod = importlib.import_module(modname)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                          verbose=False, report=True)
    assert res.failed == 0


@pytest.mark.parametrize("modname", _public_modules())
def test_house_parameters_documented(modname):
    mod = importlib.import_module(modname)
    bad = {}
    for name, obj in _own_public(mod):
        funcs = [(name, obj)] if inspect.isfunction(obj) else \
            [(f"{name}.{m}", (f.__func__ if isinstance(f, classmethod) else f))
             for m, f in _methods(obj)]
        for fname, f in funcs:
            missing = _undocumented(f)
            if missing:
                bad[fname] = missing
    assert not bad, f"undocumented public parameters (numpydoc 'Parameters'): {bad}"


@pytest.mark.parametrize("modname", [m for m in _public_modules()
                                     if m not in API_MODULES and m not in CORE_MODULES])
def test_house_examples_run(modname, monkeypatch):
    """The Examples of every other module (CLI, config, sweeps, io, plots, models, suppression,
    workflows) are doctests and pass from the repository root; slow ones (the GTM
    stable set, a whole flutter-suppression run) are marked ``+SKIP`` with the output of a
    real run."""
    monkeypatch.chdir(ROOT)
    mod = importlib.import_module(modname)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                          verbose=False, report=True)
    assert res.failed == 0


def test_dataclass_field_defaults_are_not_methods():
    """A callable dataclass field default (``fmt: Callable = lambda v: ...``) is data, not a
    method to document; real methods still are checked."""
    from dataclasses import dataclass

    @dataclass
    class C:
        fmt: object = lambda v: v                                   # noqa: E731

        def method(self, a):
            """M."""

    assert [n for n, _ in _methods(C)] == ["method"]


def test_checker_catches_an_undocumented_parameter():
    """The test can fail: a function with an undocumented parameter is reported."""
    def f(a, b):
        """Do something.

        Parameters
        ----------
        a : int
            First.

        Examples
        --------
        >>> 1
        1
        """
    assert _undocumented(f) == ["b"]

    def g(A, B, *, key="x"):
        """Do something.

        Parameters
        ----------
        A, B : array_like
            Matrices.
        key : str
            Key.
        """
    assert _undocumented(g) == []


def test_checker_takes_a_command_option_help_from_its_declaration():
    """A typer command's option is documented by its declared help (what ``--help`` shows);
    an option declared without help and not in the docstring is reported."""
    def cmd(a: Annotated[int, typer.Option("--a", help="A.")] = 1,
            b: Annotated[int, typer.Option("--b")] = 2,
            c: int = typer.Option(3, "--c", help="C.")):
        """Do something."""
    assert _undocumented(cmd) == ["b"]
