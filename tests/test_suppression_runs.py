"""The three runs of Figs. 12-14 (ocmsweep.suppression.runs, plots.suppression, `--simulate`).

Reference values: the paper's claims (Section V): (a) tracking only diverges by flutter;
(b) with the nominal flutter LQR the loop is stable; (c) with OCM the gains converge over the
last 15 s and the accelerometers are quieter than in (b).  Every run must be converged: its
metrics within 1 % at half its step (each run is repeated at dt/2 in the same command).  The
size of (c)'s improvement is an independent measurement (sensors seeing the applied input,
steps 2.5e-4 / 1e-4 / 5e-5 s: (c)/(b) RMS = 0.71-0.73).
Independent cross-checks: the time-domain envelope growth of run (a) against the eigenvalue of
its linear loop, the Eq. (33) limits against the applied inputs stored in the HDF5.
"""

import json

import numpy as np
import pytest
from conftest import CONFIGS
from typer.testing import CliRunner

import ocmsweep as ocm
from ocmsweep.cli import app
from ocmsweep.errors import DesignError
from ocmsweep.suppression import runs as R

runner = CliRunner()


def test_envelope_growth_rate_of_a_known_signal():
    t = np.linspace(0.0, 15.0, 3001)
    for rate in (-0.3, 0.0, 0.185):
        a = np.exp(rate * t) * np.abs(np.sin(39.7 * t))
        assert R.envelope_growth_rate(t, a) == pytest.approx(rate, abs=5e-3)
    assert R.envelope_growth_rate(t, np.full_like(t, np.nan)) == np.inf


def test_unknown_case_is_rejected():
    with pytest.raises(DesignError) as e:
        R.run_case("bogus", None, None, None)
    assert e.value.key == "suppression.runs.case"


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    res = runner.invoke(app, ["flutter-suppression", str(CONFIGS / "gtm_suppression.yaml"),
                              "--simulate", "--json", "--out", str(out)])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout), out


@pytest.mark.slow
def test_json_layout_and_the_three_runs(simulated):
    """One test (one simulation even under pytest-xdist)."""
    s, out = simulated
    assert set(s) == {"open_loop", "cases", "files"}
    assert set(s["open_loop"]) == {"flutter_mach", "unstable_pair"}
    assert set(s["open_loop"]["unstable_pair"]) == {"re", "im"}
    assert [c["name"] for c in s["cases"]] == list(R.CASE_NAMES)
    keys = {"name", "diverged", "accel_rms_last_15s", "max_flap_command_deg",
            "saturated_fraction", "least_damped_elastic_pole", "gain_drift_last_15s", "dt",
            "convergence"}
    assert all(set(c) == keys for c in s["cases"])
    for c in s["cases"]:                        # converged by construction, each checked
        cv = c["convergence"]
        assert cv["dt_check"] == pytest.approx(2 * c["dt"]) and cv["converged"], c
        assert cv["max_relative_change"] <= 0.01
    assert 0.785 < s["open_loop"]["flutter_mach"] < 0.795             # calibration target
    _check_the_three_runs(s, out)
    _check_the_files_are_the_study(s)


def _check_the_files_are_the_study(s):
    """Both files open as the study the command computed: the runs file's summary is the
    printed JSON; the analysis file is the study without runs."""
    runs_h5, = [p for p in s["files"] if p.endswith("_suppression_runs.h5")]
    analysis_h5, = [p for p in s["files"] if p.endswith("_suppression.h5")]
    study, analysis = ocm.open(runs_h5), ocm.open(analysis_h5)
    assert isinstance(study, ocm.SuppressionStudy) and study.simulated
    assert study.summary()["runs"] == {k: v for k, v in s.items() if k != "files"}
    assert not analysis.simulated and "runs" not in analysis.summary()
    assert analysis.summary() == {k: v for k, v in study.summary().items() if k != "runs"}
    assert study.converged is True


def _check_the_three_runs(s, out):
    a, b, c = s["cases"]
    # (a) Fig. 12: diverges by flutter; envelope growth (time domain) = Re of the loop's pole
    assert a["diverged"] and a["least_damped_elastic_pole"]["re"] > 0
    assert 38 < a["least_damped_elastic_pole"]["im"] < 41
    runs_h5, = [p for p in s["files"] if p.endswith("_suppression_runs.h5")]
    ds = ocm.open(runs_h5).to_xarray()          # the file, through the one declaration
    rate = ds.growth_rate.sel(run="tracking_only").item()
    assert rate == pytest.approx(a["least_damped_elastic_pole"]["re"], abs=0.03)
    # Eq. (33) on what reached the plant, in every run
    for name in R.CASE_NAMES:
        ua = np.degrees(ds.u_applied.sel(run=name).values[:, 1:])
        assert np.abs(ua[:, 0]).max() <= 35 + 1e-9 and np.abs(ua[:, 1:]).max() <= 2 + 1e-9
    assert ds.time.attrs["units"] == "s" and ds.has_history.all()
    # (b) Fig. 13: stable
    assert not b["diverged"] and b["least_damped_elastic_pole"]["re"] < 0
    assert b["accel_rms_last_15s"] < 1e-2 * a["accel_rms_last_15s"]
    # (c) Fig. 14: bounded with the limits, gains converged over the last 15 s, and the
    # accelerometers quieter than (b)'s, by the margin measured independently (module docstring)
    assert not c["diverged"] and c["gain_drift_last_15s"] < 0.01
    assert c["least_damped_elastic_pole"]["re"] < 0                  # frozen final gain
    assert 0.65 < c["accel_rms_last_15s"] / b["accel_rms_last_15s"] < 0.8
    assert c["max_flap_command_deg"] < 35                            # inside the ±35° bound
    pngs = [p for p in s["files"] if p.endswith(".png")]
    assert len(pngs) >= 4 and all((out / p.split("/")[-1]).stat().st_size > 10_000 for p in pngs)


def test_transient_map_best_is_the_lowest_converged_cell():
    """``best``: the lowest RMS among converged cells, as a ratio to run (b)'s RMS (computed
    here by hand); a zero reference RMS (a run ending before the doublet) gives NaN, no
    warning."""
    import warnings
    from dataclasses import replace
    from ocmsweep.suppression.runs import TransientMap
    rms = np.array([[0.004, 0.002], [np.nan, 0.003]])
    tm = TransientMap(gamma_scale=np.array([0.1, 1.0]), nu_x=np.array([35.0, 350.0]),
                      accel_rms=rms, diverged=np.zeros((2, 2), bool), reference_rms=0.005,
                      converged=np.array([[True, False], [False, True]]))
    assert tm.best == (1.0, 350.0, 0.003 / 0.005)         # 0.002 is not converged
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        g, nu, ratio = replace(tm, reference_rms=0.0).best
    assert (g, nu) == (1.0, 350.0) and np.isnan(ratio)
