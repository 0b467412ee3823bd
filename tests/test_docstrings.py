"""Docstring test (in the manner of python-control's): numpydoc docstrings on the public API.

Two scopes:

* The public API — everything in ``ocmsweep.__all__`` (functions, classes and their public
  methods) and the ``__all__`` of ``ocmsweep.api.*``, ``ocmsweep.models.builtin`` and
  ``ocmsweep.models.linear_model``: a numpydoc docstring, every parameter under
  ``Parameters``, an ``Examples`` section, and the examples run (doctest).
* The house — every public function of every module's ``__all__``: every parameter is
  documented.  Functions that predate this test and are not yet documented are listed in
  ``HOUSE_DEBT`` (a ratchet: a function not on the list fails as soon as one of its public
  parameters is undocumented, so new code cannot add debt; shorten the list as you fix).
"""

from __future__ import annotations

import doctest
import importlib
import inspect
import pkgutil
from pathlib import Path

import pytest

import ocmsweep

numpydoc = pytest.importorskip("numpydoc.docscrape")

ROOT = Path(__file__).resolve().parents[1]

API_MODULES = ("ocmsweep", "ocmsweep.api.studies", "ocmsweep.api.results",
               "ocmsweep.api.commands", "ocmsweep.api.configure", "ocmsweep.models.builtin",
               "ocmsweep.models.linear_model")

# Public functions with undocumented parameters when this test was written (issue 11).
HOUSE_DEBT = {
    "ocmsweep.cli._common": {"fmt_interval", "print_json", "progress_bar"},
    "ocmsweep.cli._errors": {"OneLineErrors.main", "usage_error_line"},
    "ocmsweep.cli._output": {"Column.fmt", "emit", "num_text", "param_text", "resolve_format",
        "scenario_columns"},
    "ocmsweep.cli._progress": {"Reporter.status", "reporter"},
    "ocmsweep.cli.delay_margin": {"delay_margin_cli", "delay_tables"},
    "ocmsweep.cli.export": {"export_cli", "export_mat_cli", "schema_cli"},
    "ocmsweep.cli.flutter": {"flutter_cli", "flutter_tables", "model_export_cli"},
    "ocmsweep.cli.lyapunov": {"lyapunov_cli", "lyapunov_tables"},
    "ocmsweep.cli.region": {"region_cli", "region_tables"},
    "ocmsweep.cli.simulate": {"simulate_cli", "simulate_tables", "transient_cli",
        "transient_tables", "verify_cli", "verify_tables"},
    "ocmsweep.cli.suppression": {"flutter_suppression_cli", "suppression_run_tables",
        "suppression_tables"},
    "ocmsweep.config.simulation": {"merge_runs"},
    "ocmsweep.config.spec": {"config_to_yaml", "resolve_axes", "resolve_matrix",
        "resolve_named_models"},
    "ocmsweep.errors": {"OcmSweepError.with_key"},
    "ocmsweep.flutter.runs": {"case_gamma_x"},
    "ocmsweep.flutter.servo": {"FlutterClosedLoop.matrix", "FlutterClosedLoop.reduced",
        "NuStableSet.contains", "adaptation_mask", "doublet", "elastic_poles", "elastic_weight",
        "flap_channel_map", "reference_model_at", "servo_augmentation", "simulate_adaptive",
        "stable_nu_x", "tracking_lqr"},
    "ocmsweep.io.hdf5": {"atomic_path", "config_hash", "ensure_out_dir", "remove_stale_temps",
        "write_common_attrs", "write_delay", "write_flutter", "write_region", "write_scale",
        "write_suppression", "write_variable"},
    "ocmsweep.io.jsonenc": {"complex_number", "dumps", "interval", "intervals", "number",
        "optional", "to_jsonable", "upper"},
    "ocmsweep.io.matlab": {"export_result_mat", "mat_name", "write_mat"},
    "ocmsweep.io.simulation": {"write_simulation", "write_transient"},
    "ocmsweep.models.ase.aero": {"flap_t_functions", "jones_c", "lift_curve_slope",
        "prandtl_glauert", "theodorsen_c"},
    "ocmsweep.models.ase.aircraft": {"flutter_mach", "gtm_like", "gtm_params",
        "gtm_structural_eigenvalues", "gtm_wing"},
    "ocmsweep.models.ase.atmosphere": {"isa", "isa_ft"},
    "ocmsweep.models.ase.beam": {"BeamModes.at", "BeamProperties.at",
        "BeamProperties.from_stations", "beam_matrices", "beam_modes", "uniform_beam"},
    "ocmsweep.models.ase.wing": {"Wing.from_stations", "WingModal.lag_poles", "flutter_speed",
        "goland_wing", "structural_eigenvalues", "uniform_wing", "wing_modal", "wing_model"},
    "ocmsweep.models.files": {"resolve_groups", "select_trim", "write_model"},
    "ocmsweep.models.sources": {"build_wing", "names_to_mask", "select_channels"},
    "ocmsweep.paper": {"main"},
    "ocmsweep.plots.common": {"common_and_varying", "fmt", "linear_edges", "log_edges",
        "save_figure", "scenario_label", "stability_handles"},
    "ocmsweep.plots.flutter": {"flutter_figure"},
    "ocmsweep.plots.region": {"ltr_trend_figure", "max_nu_vs_norm_figure"},
    "ocmsweep.plots.simulation": {"case_figure", "case_title", "is_baseline", "transient_figure"},
    "ocmsweep.sweeps.chunkstore": {"check_complete_result"},
    "ocmsweep.sweeps.delay": {"DelayResult.stacked", "run_delay"},
    "ocmsweep.sweeps.engine": {"iter_chunks", "make_chunks", "n_workers", "run_chunks"},
    "ocmsweep.sweeps.flutter": {"run_flutter", "validate_flutter"},
    "ocmsweep.sweeps.region": {"RegionResult.stacked", "build_region_task",
        "evaluate_region_scenario", "scenario_grid", "validate_region"},
    "ocmsweep.sweeps.resumable": {"make_backend", "run_resumable", "write_then_summary"},
    "ocmsweep.sweeps.simulation": {"ResolvedRun.with_", "case_summary", "evaluate_point",
        "evaluate_transient_batch", "frozen_delay_margin", "resolve_cases", "resolve_run",
        "run_cases", "run_transient", "run_verify", "transient_metrics"},
    "ocmsweep.workflows.delay_margin": {"delay_summary"},
    "ocmsweep.workflows.flutter": {"flutter", "flutter_summary"},
    "ocmsweep.workflows.lyapunov": {"lyapunov_summary"},
    "ocmsweep.workflows.model_export": {"config_design", "export_mat", "model_export"},
    "ocmsweep.workflows.region": {"region", "region_summary"},
    "ocmsweep.workflows.simulate": {"simulate_cases", "transient", "transient_summary", "verify",
        "verify_summary"},
    "ocmsweep.workflows.suppression": {"flutter_suppression"},
}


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


def _undocumented(func) -> list:
    doc = numpydoc.NumpyDocString(inspect.getdoc(func) or "")
    params = [n for n in inspect.signature(func).parameters if n not in ("self", "cls")]
    have = _documented(doc)
    return [n for n in params if n not in have]


def _methods(cls):
    """Public methods defined on the class itself (not properties, not inherited)."""
    pydantic_hook = lambda n: n.startswith("model_") and hasattr(cls, "model_fields")  # noqa: E731
    return [(n, f) for n, f in vars(cls).items()
            if not n.startswith("_") and not pydantic_hook(n)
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


CORE_MODULES = ["ocmsweep.core.delay", "ocmsweep.core.integrator", "ocmsweep.core.lqg",
                "ocmsweep.core.lyapunov", "ocmsweep.core.norms", "ocmsweep.core.ocm",
                "ocmsweep.core.simulate", "ocmsweep.core.stability"]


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
    debt = HOUSE_DEBT.get(modname, set())
    bad = {}
    for name, obj in _own_public(mod):
        funcs = [(name, obj)] if inspect.isfunction(obj) else \
            [(f"{name}.{m}", (f.__func__ if isinstance(f, classmethod) else f))
             for m, f in _methods(obj)]
        for fname, f in funcs:
            if fname in debt:
                continue
            missing = _undocumented(f)
            if missing:
                bad[fname] = missing
    assert not bad, f"undocumented public parameters (numpydoc 'Parameters'): {bad}"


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
