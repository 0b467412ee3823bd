"""ASE model generator: atmosphere, beam modes, strip theory, Goland flutter, gtm_like."""

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from ocmsweep.errors import ConfigError
from ocmsweep.models.ase.aero import jones_c, prandtl_glauert, theodorsen_c
from ocmsweep.models.ase.aircraft import (GTMParams, flutter_mach, gtm_like,
                                          gtm_structural_eigenvalues)
from ocmsweep.models.ase.atmosphere import isa, isa_ft
from ocmsweep.models.ase.beam import beam_modes, uniform_beam
from ocmsweep.models.ase.wing import (Flap, flutter_speed, goland_wing, wing_modal, wing_model)

# Goland wing, SI data (Goland 1945; Goland & Luke 1948; docs/ase_model.md Sec. 5)
SPAN, CHORD, EI, GJ, MASS, I_ALPHA = 6.096, 1.8288, 9.77e6, 0.99e6, 35.71, 8.64
X_CG = 0.10 * CHORD                  # c.g. 43 % chord, EA 33 % chord
RHO_SL = 1.225                       # ISA sea level [kg/m^3]

REL_ISA = 1e-4          # vs printed standard-atmosphere tables (5 significant digits)
ABS_JONES = 0.02        # Jones vs exact Theodorsen function, |C_J - C| for 0 < k <= 2
REL_FREQ = 2e-3         # FE natural frequencies (20 elements) vs exact beam solutions
REL_FLUTTER = 0.03      # Goland flutter speed/frequency vs published (the brief: 3 %)
REL_DIVERGENCE = 5e-3   # strip-theory divergence vs closed form
REL_ROOT = 1e-6         # frequency-domain re-check of the flutter point


# --- atmosphere ---------------------------------------------------------------------------

R_EARTH = 6356766.0     # USSA 1976 effective Earth radius for geopotential altitude [m]


@pytest.mark.parametrize("h, T, p, rho, a", [
    # U.S. Standard Atmosphere 1976 (= ISA below 32 km), NOAA-S/T 76-1562: layer bases
    # (geopotential 0, 11, 20 km; Table 4) and Table I at geometric 5 km (geopotential
    # 4996.07 m, converted below)
    (0.0, 288.15, 101325.0, 1.2250, 340.29),
    (-5000.0, 255.676, 54048.0, 0.73643, 320.55),
    (11000.0, 216.65, 22632.0, 0.36392, 295.07),
    (20000.0, 216.65, 5474.9, 0.088035, 295.07),
])
def test_isa_against_standard_tables(h, T, p, rho, a):
    if h < 0:                       # geometric altitude -h
        h = R_EARTH * -h / (R_EARTH - h)
    atm = isa(h)
    assert atm.temperature == pytest.approx(T, rel=REL_ISA)
    assert atm.pressure == pytest.approx(p, rel=REL_ISA)
    assert atm.density == pytest.approx(rho, rel=REL_ISA)
    assert atm.speed_of_sound == pytest.approx(a, rel=REL_ISA)


def test_isa_feet_conversion_and_range():
    assert isa_ft(25000).density == pytest.approx(isa(7620.0).density, rel=1e-12)
    with pytest.raises(ConfigError) as e:
        isa_ft(-10)
    assert e.value.key == "altitude_ft"


# --- strip theory -------------------------------------------------------------------------

def test_jones_approximates_theodorsen():
    """R. T. Jones (1938) fit: C(0) = 1, C(inf) = 1/2, within 0.02 of the Hankel form."""
    k = np.linspace(0.005, 2.0, 400)
    assert np.max(np.abs(jones_c(k) - theodorsen_c(k))) < ABS_JONES
    assert jones_c(0.0) == pytest.approx(1.0)
    assert jones_c(1e9) == pytest.approx(0.5, abs=1e-6)


def test_prandtl_glauert_rejects_supersonic():
    assert prandtl_glauert(0.6) == pytest.approx(1.25)
    for bad in (1.0, 1.2, -0.1):
        with pytest.raises(ConfigError) as e:
            prandtl_glauert(bad, key="model.wing.mach")
        assert e.value.key == "model.wing.mach"


# --- beam modes ---------------------------------------------------------------------------

def test_uncoupled_goland_frequencies_match_closed_forms():
    """x_cg = 0: cantilever bending (1.8751^2 sqrt(EI/(m L^4)) = 49.49 rad/s) and
    torsion ((pi/2) sqrt(GJ/I_alpha)/L = 87.22 rad/s), Blevins, Formulas for Natural
    Frequency and Mode Shape, Tables 8-1 and 8-19."""
    modes = beam_modes(uniform_beam(SPAN, EI, GJ, MASS, I_ALPHA, 0.0), 2, 20)
    bend = 1.87510407 ** 2 * math.sqrt(EI / (MASS * SPAN ** 4))
    tors = math.pi / 2 * math.sqrt(GJ / I_ALPHA) / SPAN
    assert bend == pytest.approx(49.49, abs=0.01)
    assert tors == pytest.approx(87.22, abs=0.01)
    np.testing.assert_allclose(modes.frequencies, [bend, tors], rtol=REL_FREQ)
    assert modes.torsion_fraction[0] < 1e-9 and modes.torsion_fraction[1] > 1 - 1e-9


def _coupled_exact(n):
    """Independent exact coupled frequencies: roots of the clamped-free boundary
    determinant of EI w'''' = w^2 (m w - S theta), GJ theta'' = -w^2 (I theta - S w)."""
    S = MASS * X_CG

    def det(om):
        A = np.zeros((6, 6))           # state (w, w', w'', w''', theta, theta')
        A[0, 1] = A[1, 2] = A[2, 3] = A[4, 5] = 1.0
        A[3, 0], A[3, 4] = om ** 2 * MASS / EI, -om ** 2 * S / EI
        A[5, 4], A[5, 0] = -om ** 2 * I_ALPHA / GJ, om ** 2 * S / GJ
        T = scipy.linalg.expm(A * SPAN)[:, [2, 3, 5]]   # free root coordinates w'', w''', th'
        return np.linalg.det(T[[2, 3, 5]])              # tip: w'' = w''' = theta' = 0
    grid = np.linspace(5.0, 400.0, 4000)
    d = np.array([det(o) for o in grid])
    roots = [scipy.optimize.brentq(det, grid[i], grid[i + 1])
             for i in np.nonzero(np.sign(d[:-1]) != np.sign(d[1:]))[0]]
    return np.array(roots[:n])


def test_coupled_goland_frequencies_match_exact_beam_solution():
    exact = _coupled_exact(3)
    # derived here (not cited): 48.16, 95.84, 244.0 rad/s; sanity-check the root finder
    np.testing.assert_allclose(exact, [48.16, 95.84, 244.0], rtol=2e-3)
    modes = beam_modes(uniform_beam(SPAN, EI, GJ, MASS, I_ALPHA, X_CG), 3, 20)
    np.testing.assert_allclose(modes.frequencies, exact, rtol=REL_FREQ)


def test_beam_rejects_bad_parameters():
    with pytest.raises(ConfigError) as e:
        uniform_beam(SPAN, -EI, GJ, MASS, I_ALPHA)
    assert e.value.key == "model.wing.EI"
    with pytest.raises(ConfigError) as e:
        goland_wing(GJ=0.0)
    assert e.value.key == "model.wing.GJ"
    with pytest.raises(ConfigError) as e:
        wing_model(goland_wing(), 100.0, RHO_SL, mach=1.0)
    assert e.value.key == "model.wing.mach"


# --- Goland flutter -----------------------------------------------------------------------

@pytest.fixture(scope="module")
def goland_sea_level():
    return flutter_speed(goland_wing(), RHO_SL, n_modes=6, speed_range=(5.0, 300.0))


def test_goland_flutter_at_sea_level(goland_sea_level):
    """Goland (1945) / Goland & Luke (1948): 137.2 m/s at 70.7 rad/s; strip-theory codes
    135-141 m/s, 69-71 rad/s (docs/ase_model.md Sec. 5).  The strip-theory numbers are for sea-level
    density: strip-theory codes of the Goland example after Bisplinghoff, Ashley & Halfman
    use rho = 0.002378 slug/ft^3 (docs/ase_model.md, Sec. 5).
    """
    r = goland_sea_level
    assert r.speed == pytest.approx(137.2, rel=REL_FLUTTER)
    assert r.frequency == pytest.approx(70.7, rel=REL_FLUTTER)
    assert 135.0 <= r.speed <= 141.0 and 69.0 <= r.frequency <= 71.0


def test_goland_flutter_at_1_02_is_not_the_strip_theory_number(goland_sea_level):
    """rho = 1.02 kg/m^3 is the density of 3-D (UVLM, finite-state inflow) Goland studies,
    e.g. SHARPy's Goland test case; with strip theory it gives a speed outside 135-141 m/s."""
    r = flutter_speed(goland_wing(), 1.02, n_modes=6, speed_range=(5.0, 300.0))
    assert r.speed > 141.0
    assert r.speed == pytest.approx(goland_sea_level.speed * math.sqrt(RHO_SL / 1.02),
                                    rel=0.05)


def test_goland_divergence_matches_torsional_closed_form(goland_sea_level):
    """Uniform clamped wing, strip theory: q_D = pi^2 GJ / (4 L^2 c e a0), e = (0.33 -
    0.25) c the aerodynamic-centre-to-EA distance (Bisplinghoff, Ashley & Halfman, 8-2)."""
    q_d = math.pi ** 2 * GJ / (4 * SPAN ** 2 * CHORD * 0.08 * CHORD * 2 * math.pi)
    assert goland_sea_level.divergence_speed == pytest.approx(math.sqrt(2 * q_d / RHO_SL),
                                                              rel=REL_DIVERGENCE)


def test_goland_flutter_point_is_a_root_of_the_frequency_domain_equation(goland_sea_level):
    """Independent of the lag-state realization: at (U_f, omega_f) the n x n flutter matrix
    -w^2 I + Omega^2 - Q(i w), with Q from Theodorsen strip loads and Jones' C(p), is
    singular."""
    r = goland_sea_level
    modal = wing_modal(goland_wing(), 6)
    U, om = r.speed, r.frequency

    def flutter_matrix(s):
        b, a, dy, Wm, Tm = modal.b, modal.a, modal.dy, modal.Wm, modal.Tm
        p = s * b / U
        cp = 1 - 0.165 * p / (p + 0.0455) - 0.335 * p / (p + 0.3)
        # complex amplitudes per unit modal coordinate: w, theta; s-derivatives
        w34 = U * Tm - s * Wm + (s * b * (0.5 - a))[:, None] * Tm
        pib2 = (math.pi * RHO_SL * b * b)[:, None]
        Lc = (2 * math.pi * RHO_SL * U * b * cp)[:, None] * w34
        L = pib2 * (-s * s * Wm + U * s * Tm - (s * s * b * a)[:, None] * Tm) + Lc
        M = pib2 * (-(s * s * b * a)[:, None] * Wm - (U * s * b * (0.5 - a))[:, None] * Tm
                    - (s * s * b * b * (0.125 + a * a))[:, None] * Tm) \
            + (b * (a + 0.5))[:, None] * Lc
        Q = (Wm * dy[:, None]).T @ L + (Tm * dy[:, None]).T @ M
        return (s * s) * np.eye(6) + np.diag(modal.modes.frequencies ** 2) - Q

    sv = np.linalg.svd(flutter_matrix(1j * om), compute_uv=False)
    sv_off = np.linalg.svd(flutter_matrix(1j * om * 1.01), compute_uv=False)
    assert sv[-1] / sv[0] < REL_ROOT * 1e2
    assert sv_off[-1] / sv_off[0] > 1e3 * sv[-1] / sv[0]


def test_goland_flutter_converges_with_modes_and_elements():
    wing = goland_wing()
    by_modes = [flutter_speed(wing, RHO_SL, n_modes=n, n_elements=20).speed
                for n in (2, 3, 5, 8)]
    by_elems = [flutter_speed(wing, RHO_SL, n_modes=6, n_elements=e).speed
                for e in (3, 6, 12, 24)]
    for seq in (by_modes, by_elems):
        diffs = np.abs(np.diff(seq))
        assert np.all(diffs[1:] < diffs[:-1]), seq
        assert diffs[-1] < 2e-3 * seq[-1]


def test_wing_model_with_flaps_has_tip_acceleration_feedthrough():
    wing = goland_wing(flaps=(Flap(4.0, 5.5, 0.2),))
    wm = wing_model(wing, 100.0, RHO_SL, n_modes=4)
    m = wm.model
    assert m.n_states == 4 * 2 + 4 * 2 and m.n_inputs == 1 and m.n_outputs == 3
    assert np.all(m.D[:2] == 0) and m.D[2, 0] != 0
    # the tip-acceleration row is the tip-shape combination of the eta'' rows of (A, B)
    assert np.allclose(m.C[2], m.C[0, :4] @ m.A[4:8])
    assert np.allclose(m.D[2], m.C[0, :4] @ m.B[4:8])


# --- gtm_like -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def gtm_flutter():
    return flutter_mach(25000.0, 0.8)


def test_gtm_like_has_the_papers_structure():
    """Paper Sec. IV.A: 3 rigid-body states + 10 modes x 6 states = 63; outputs gamma and
    two accelerometers (Eq. 32: no feed-through to gamma, D terms for the accelerometers)."""
    ac = gtm_like(0.78, 25000.0, 0.8)
    m = ac.model
    assert m.n_states == 63 and ac.n_modes == 10
    assert m.n_inputs == 1 + GTMParams().n_flaps and m.n_outputs == 3
    assert ac.state_names[:3] == ("alpha", "q", "theta")
    assert np.all(m.D[0] == 0) and np.all(m.D[1:] != 0)
    assert np.allclose(m.C[0, :3], [-1.0, 0.0, 1.0]) and np.all(m.C[0, 3:] == 0)


def test_gtm_like_flutter_boundary_at_25000_ft(gtm_flutter):
    """Paper Sec. V.A / Fig. 11: at 25,000 ft the model is stable at Mach 0.78 and unstable
    at Mach 0.80 (80 % fuel)."""
    mf = gtm_flutter.mach
    assert 0.78 <= mf <= 0.80
    below = gtm_like(mf - 0.01, 25000.0, 0.8)
    above = gtm_like(mf + 0.01, 25000.0, 0.8)
    assert gtm_structural_eigenvalues(below).real.max() < 0
    assert gtm_structural_eigenvalues(above).real.max() > 0
    # all other roots are stable apart from the pitch-attitude integrator at 0
    ev = np.linalg.eigvals(below.model.A)
    assert np.sum(np.abs(ev) < 1e-9) == 1 and np.all(ev[np.abs(ev) >= 1e-9].real < 0)
    ev = np.linalg.eigvals(above.model.A)
    assert np.sum(ev.real > 1e-9) == 2     # one unstable complex pair: flutter


def test_gtm_like_rejects_bad_parameters():
    with pytest.raises(ConfigError) as e:
        gtm_like(1.0, 25000.0)
    assert e.value.key == "model.gtm.mach"
    with pytest.raises(ConfigError) as e:
        gtm_like(0.78, 25000.0, params=GTMParams(GJ_root=-1.0))
    assert e.value.key == "model.gtm.GJ_root"
    with pytest.raises(ConfigError) as e:
        gtm_like(0.78, 25000.0, fuel_fraction=1.5)
    assert e.value.key == "model.gtm.fuel_fraction"


def test_build_wing_takes_flaps_and_point_masses_as_yaml_mappings():
    """A config's ``flaps``/``point_masses`` lists of mappings become Flap/PointMass (once a
    traceback: the mappings reached Wing.from_stations unconverted); bad entries are one-line
    ConfigErrors naming the list entry."""
    from ocmsweep.errors import ConfigError
    from ocmsweep.models.ase.beam import PointMass
    from ocmsweep.models.ase.wing import Flap
    from ocmsweep.models.sources import build_wing
    key = "model.parameters.wing"
    a = build_wing({"preset": "goland", "flaps": [{"y_start": 1.0, "y_end": 2.0}]}, key=key)
    b = build_wing({"preset": "goland", "flaps": [Flap(1.0, 2.0)]}, key=key)
    assert a.flaps == b.flaps == (Flap(1.0, 2.0, 0.25),)
    stations = {"y": [0.0, 6.0], "EI": [9.77e6, 9.77e6], "GJ": [0.99e6, 0.99e6],
                "mass": [35.71, 35.71], "I_alpha": [8.64, 8.64]}
    w = build_wing({"stations": stations, "chord": [1.8288, 1.8288], "ea_fraction": [0.33, 0.33],
                    "point_masses": [{"y": 3.0, "mass": 50.0}]}, key=key)
    assert w.point_masses == (PointMass(3.0, 50.0),)
    with pytest.raises(ConfigError, match="point_masses") as exc:     # uniform wings: none
        build_wing({"preset": "goland", "point_masses": [{"y": 3.0, "mass": 50.0}]}, key=key)
    assert exc.value.key == key
    for bad, msg in (([{"y_start": 1.0, "y_end": 2.0, "foo": 1}], "unknown keys"),
                     ([{"y_start": "abc", "y_end": 2.0}], "could not convert"),
                     ({"y_start": 1.0}, "must be a list"), ([3.0], "must be a mapping")):
        with pytest.raises(ConfigError, match=msg) as exc:
            build_wing({"preset": "goland", "flaps": bad}, key=key)
        assert exc.value.key.startswith(f"{key}.flaps")


def test_isa_refuses_a_non_number_with_a_config_error():
    """``isa("x")`` is a ConfigError on its key, as ``isa_ft`` already was (was ValueError)."""
    with pytest.raises(ConfigError, match="must be a number") as exc:
        isa("x", key="model.parameters.altitude")
    assert exc.value.key == "model.parameters.altitude"


def test_goland_overrides_report_the_config_key():
    """A bad override of the goland preset names the config key (as the uniform form does),
    not the library default ``model.wing``."""
    from ocmsweep.models.sources import build_wing
    with pytest.raises(ConfigError) as exc:
        build_wing({"preset": "goland", "GJ": -1.0}, key="model.parameters.wing")
    assert exc.value.key == "model.parameters.wing.GJ"
