"""The ``calibration="paper"`` preset of gtm_like (ocmsweep.models.ase.aircraft, docs/ase_model.md §4).

Targets (from the paper, Section V.A and Fig. 11; 25,000 ft, 80 % fuel, 10 modes):
flutter Mach in [0.785, 0.795]; at Mach 0.80 exactly one unstable elastic pair with real part
in [0.15, 0.22] 1/s and imaginary part in [38, 41] rad/s (paper: 0.1848 ± 39.69j); stable at
Mach 0.78; the 10-mode boundary agrees with a 20-mode one.  Every number is computed here.
"""

import numpy as np
import pytest

from ocmsweep.errors import ConfigError
from ocmsweep.models.ase.aircraft import (CALIBRATIONS, GTMParams, flutter_mach, gtm_like,
                                          gtm_params, gtm_structural_eigenvalues)


@pytest.fixture(scope="module")
def fm10():
    return flutter_mach(25000.0, 0.8, n_modes=10, calibration="paper")


def _elastic(mach, n_modes=10):
    return gtm_structural_eigenvalues(gtm_like(mach, 25000.0, 0.8, n_modes=n_modes,
                                               calibration="paper"))


def test_flutter_mach_in_paper_band(fm10):
    assert 0.785 < fm10.mach < 0.795
    # independent bracket by plain eigenvalues either side of the Brent root
    assert _elastic(fm10.mach - 0.002).real.max() < 0 < _elastic(fm10.mach + 0.002).real.max()


def test_one_unstable_pair_at_mach_080():
    st = _elastic(0.80)
    unstable = st[st.real > 0]
    assert unstable.size == 2 and np.isclose(unstable[0], unstable[1].conjugate())
    z = unstable[unstable.imag > 0][0]
    assert 0.15 <= z.real <= 0.22 and 38.0 <= z.imag <= 41.0
    # the rest of the 63-state spectrum (rigid short period, lags) is stable too; one root
    # at 0 is the theta integrator
    ev = np.linalg.eigvals(gtm_like(0.80, calibration="paper").model.A)
    others = np.delete(ev, np.argmin(np.abs(ev)))
    assert np.sum(others.real > 0) == 2


@pytest.mark.parametrize("mach", [0.70, 0.78])
def test_stable_below_the_boundary(mach):
    ev = np.linalg.eigvals(gtm_like(mach, calibration="paper").model.A)
    others = np.delete(ev, np.argmin(np.abs(ev)))
    assert others.real.max() < 0


def test_ten_modes_agree_with_twenty(fm10):
    fm20 = flutter_mach(25000.0, 0.8, n_modes=20, calibration="paper")
    assert abs(fm20.mach - fm10.mach) < 1e-3                  # Fig. 11: 10 modes suffice
    assert abs(fm20.frequency - fm10.frequency) < 0.1


def test_default_parameters_unchanged():
    # the preset is opt-in: gtm_like() and the Goland/other wing results keep their defaults
    assert gtm_params() == GTMParams() == CALIBRATIONS["default"]
    a = gtm_like(0.78).model.A
    np.testing.assert_array_equal(a, gtm_like(0.78, calibration="default").model.A)
    assert not np.array_equal(a, gtm_like(0.78, calibration="paper").model.A)


def test_bad_calibration():
    with pytest.raises(ConfigError) as e:
        gtm_like(0.78, calibration="nope")
    assert e.value.key == "model.gtm.calibration"
    with pytest.raises(ConfigError):
        gtm_like(0.78, calibration="paper", params=GTMParams())
