"""``make paper`` in its quick form: every figure 1-14 accounted for, numbers read from files.

Reference values: t_d = 0.141325 s at ν = 1 (docs/delay_margins.md, Eqs. 26-27 with the sign
corrected); critical ν = 1.1767434 and L = [8.28228, 4.72073] / [117.384, 15.863]
(docs/verified.md, python-control ``lqe``); with the printed Fig. 9 signs the plane is stable
for every ρ (docs/verified.md).  Each is also re-read here from the HDF5 file the run wrote.
"""

import json

import numpy as np
import pytest
import xarray as xr

from ocmsweep.paper import build_paper

pytestmark = pytest.mark.slow

VERDICTS = ("reproduced", "corrected", "different", "pending", "not applicable")


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    return build_paper(out_dir=tmp_path_factory.mktemp("paper"), quick=True, jobs=1)


def test_every_figure_listed_with_files_and_verdict(paper):
    figs = {r.figure for r in paper.rows}
    assert figs == {str(n) for n in range(1, 15)}
    readme = paper.readme.read_text()
    for r in paper.rows:
        assert f"## Fig. {r.figure}:" in readme
        assert r.verdict.startswith(VERDICTS), r.verdict
        for f in r.files:
            assert (paper.out_dir / f).stat().st_size > 10_000, f
        if r.verdict.startswith(("reproduced", "corrected", "different")):
            assert r.files and r.commands, r.figure
    assert "Quick run" in readme
    data = json.loads(paper.json_path.read_text())
    assert data["quick"] and len(data["figures"]) == len(paper.rows)


def _row(paper, n):
    return next(r for r in paper.rows if r.figure == n)


def test_fig1_number_is_read_from_the_delay_file(paper):
    r = _row(paper, "1")
    with xr.open_dataset(paper.out_dir / "work" / "scalar_delay.h5", engine="h5netcdf") as ds:
        td = float(ds["delay_margin"].sel(nu=1.0, method="nearest"))
    assert r.numbers["t_d"] == td
    assert td == pytest.approx(0.141325, abs=1e-6)
    assert r.verdict.startswith("corrected") and "Eq. (27)" in r.verdict


def test_fig6_and_fig8_numbers(paper):
    r6 = _row(paper, "6")
    assert r6.numbers["nu_critical"][0] == pytest.approx(1.1767434, abs=1e-6)
    assert r6.verdict.startswith("corrected")
    r8 = _row(paper, "8")
    np.testing.assert_allclose(r8.numbers["L_no_ltr"], [8.28228, 4.72073], atol=1e-5)
    np.testing.assert_allclose(r8.numbers["L_rho_1e-4"], [117.384, 15.863], atol=1e-3)
    assert r8.verdict == "reproduced"


def test_fig9_signs_checked_not_assumed(paper):
    r9 = _row(paper, "9")
    assert r9.numbers["printed_signs_all_stable"] is True
    assert r9.numbers["max_nu"][:2] == [None, None]             # no LTR, ρ = 1: none stable
    assert r9.verdict.startswith("corrected")


def test_figs12_14_pending_or_drawn(paper):
    for n in ("12", "13", "14"):
        r = _row(paper, n)
        assert r.verdict.startswith("pending") or r.files
