"""Elastic catenary statics against the seed, OpenSees and closed forms."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from model.cable import KGF, cable_from_dict, cable_to_dict, preset
from model.errors import ModelInputError
from model.static import profile, static_state


@pytest.fixture
def cable():
    return preset("papaloapan-sh7-c12")


def test_preset_is_table2_in_si(cable):
    assert cable.name == "SH7-C12"
    assert_allclose(cable.E_pa, 1.97114e11, rtol=1e-5)
    assert_allclose(cable.A_m2, 4.04115e-3, rtol=1e-12)
    assert_allclose(cable.H_n, 2.47353e6, rtol=1e-5)
    assert_allclose(cable.V_n, 1.15732e6, rtol=1e-5)
    assert_allclose(cable.diameter_m, 0.0717, rtol=2e-3)


def test_static_matches_opensees_reference(cable):
    # DESIGN.md: OpenSees, 100 corotational trusses: H = 2 521 257 N,
    # V(upper) = 1 179 301 N, V(lower) = 1 145 626 N, T 2 769 331 / 2 783 431 N, sag 0.129 m.
    st = static_state(cable)
    assert_allclose(st.H_n, 2_521_257, rtol=1e-5)
    assert_allclose(st.V_upper_n, 1_179_301, rtol=1e-5)
    assert_allclose(st.V_lower_n, 1_145_626, rtol=1e-5)
    assert_allclose(st.T_lower_n, 2_769_331, rtol=1e-5)
    assert_allclose(st.T_upper_n, 2_783_431, rtol=1e-5)
    assert_allclose(st.sag_m, 0.129, atol=5e-4)
    assert_allclose(st.lambda2, 0.035, atol=5e-4)


def test_table2_tension_disagrees_with_its_geometry(cable):
    # Erratum (DESIGN.md): Table 2's H does not satisfy eqs. 2-3; solved H ≈ 257 100 kgf.
    st = static_state(cable)
    assert_allclose(st.H_n / KGF, 257_100, rtol=2e-4)
    assert_allclose(st.V_upper_n / KGF, 120_260, rtol=2e-4)
    assert 0.018 < st.H_n / cable.H_n - 1 < 0.021


def test_profile_closes_on_both_anchorages_and_satisfies_equilibrium(cable):
    st = static_state(cable)
    pr = profile(st, np.linspace(0, cable.L0_m, 4001))
    assert_allclose([pr.x_m[0], pr.y_m[0]], [0, 0], atol=1e-9)
    assert_allclose([pr.x_m[-1], pr.y_m[-1]], [cable.L_m, cable.R_m], atol=1e-9)
    # dy/dx from eq. 16 equals the numerical slope of the profile (eq. 19)
    slope = np.gradient(pr.y_m, pr.x_m)
    assert_allclose(slope[1:-1], pr.dydx[1:-1], rtol=1e-5)
    # the horizontal component of the tension is H everywhere (eq. 9)
    assert_allclose(pr.tension_n / np.sqrt(1 + pr.dydx**2), st.H_n, rtol=1e-12)
    # local stretch dp/ds = 1 + T/EA (eq. 13)
    ds = np.hypot(np.diff(pr.x_m), np.diff(pr.y_m))
    dp = np.diff(pr.p_m)
    t_mid = 0.5 * (pr.tension_n[1:] + pr.tension_n[:-1])
    assert_allclose(ds / dp, 1 + t_mid / cable.EA_n, rtol=1e-7)


def test_stiff_limit_is_the_taut_chord():
    # EA -> large and light: tension -> EA·strain along the chord
    c = preset("papaloapan-sh7-c12").with_(m_kg_per_m=1e-3)
    st = static_state(c)
    strain = c.chord_m / c.L0_m - 1
    assert_allclose(st.T_lower_n, c.EA_n * strain, rtol=1e-4)
    assert_allclose(st.V_upper_n / st.H_n, c.R_m / c.L_m, rtol=1e-4)


def test_slack_cable_converges():
    c = preset("papaloapan-sh7-c12")
    slack = c.with_(L0_m=c.chord_m * 1.01)
    st = static_state(slack)
    assert st.H_n > 0 and st.sag_m > 1.0


def test_impossible_geometry_names_the_field():
    c = preset("papaloapan-sh7-c12")
    with pytest.raises(ModelInputError, match="L0_m"):
        static_state(c.with_(L0_m=c.chord_m * 0.9))


@pytest.mark.parametrize(
    ("field", "value"), [("m_kg_per_m", -1.0), ("E_pa", 0.0), ("L_m", math.nan), ("nodes", 2)]
)
def test_invalid_cable_fields_are_refused(field, value):
    with pytest.raises(ModelInputError, match=field):
        preset("papaloapan-sh7-c12").with_(**{field: value})


def test_cable_dict_round_trip_and_errors():
    c = preset("papaloapan-sh7-c12")
    d = cable_to_dict(c)
    assert cable_from_dict(d) == c.with_(D_m=c.diameter_m)
    with pytest.raises(ModelInputError, match="m_kg_m"):
        cable_from_dict({**d, "m_kg_m": 3})
    bad = dict(d)
    del bad["L0_m"]
    with pytest.raises(ModelInputError, match="L0_m"):
        cable_from_dict(bad)
    with pytest.raises(ModelInputError, match="preset"):
        preset("nope")


def test_model_input_error_survives_pickling():
    # raised inside process-pool / Dask workers, it must come back whole
    import pickle

    err = pickle.loads(pickle.dumps(ModelInputError("L0_m", "too short")))
    assert isinstance(err, ModelInputError)
    assert (err.field, err.reason, str(err)) == ("L0_m", "too short", "L0_m: too short")
