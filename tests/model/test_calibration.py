"""Mass recalibration on the model's linearised modes: synthetic truth, Table 1, damping, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from model.cable import preset
from model.calibration import (
    calibrate_mass,
    fit_inherent_damping,
    model_frequencies_hz,
)
from model.errors import ModelInputError
from model.identification import identify_modes
from model.synthetic import synthetic_windows

CABLE = preset("papaloapan-sh7-c12")
TABLE1 = [(1, 1.4375, None), (2, 2.875, None), (3, 4.3125, None)]  # seed Table 1: FFT bins
BIN = 0.0625


def test_model_frequencies_follow_the_string_law_in_mass():
    """f ∝ m^-1/2 to first order (the static tension barely moves with m)."""
    f0 = model_frequencies_hz(CABLE, CABLE.m_kg_per_m, 3, "out")
    f1 = model_frequencies_hz(CABLE, CABLE.m_kg_per_m * 1.04, 3, "out")
    assert f1 / f0 == pytest.approx(1.04**-0.5, rel=2e-3)


@pytest.fixture(scope="module")
def table1():
    return calibrate_mass(CABLE, TABLE1, bin_width_hz=BIN)


def test_table1_reproduced_within_half_a_bin(table1):
    for m in table1.modes:
        assert abs(m.model_hz - m.measured_hz) < BIN / 2
    # DESIGN.md: 1.4375 Hz alone needs m ≈ 38.36 kg/m (OpenSees); all three modes agree
    assert table1.m_kg_per_m == pytest.approx(38.36, rel=0.005)
    assert table1.evaluations <= 6


def test_table1_range_is_the_bin_quantisation(table1):
    """Every m in the range puts every model frequency inside its bin; just outside, one leaves."""
    lo, hi = table1.m_range_kg_per_m
    assert lo < table1.m_kg_per_m < hi
    assert 0.01 < (hi - lo) / table1.m_kg_per_m < 0.06  # "several per cent" (DESIGN.md)
    for m_test, inside in (
        (lo * 1.001, True),
        (hi * 0.999, True),
        (lo * 0.99, False),
        (hi * 1.01, False),
    ):
        f = model_frequencies_hz(CABLE, m_test, 3, "out")
        ok = all(abs(fi - r[1]) <= BIN / 2 for fi, r in zip(f, TABLE1, strict=True))
        assert ok is inside
    # the quantisation std (bin/√12 per mode) gives an m std of the same order as the range
    assert table1.m_std_kg_per_m == pytest.approx((hi - lo) / math.sqrt(12), rel=0.6)


def test_table1_tension_at_nominal_mass(table1):
    """Same frequencies with the nominal mass need T' = T(m_cal) m0 / m_cal (f ∝ √(T/m))."""
    assert table1.tension_at_nominal_mass_n == pytest.approx(
        table1.tension_calibrated_n * CABLE.m_kg_per_m / table1.m_kg_per_m, rel=1e-12
    )
    assert table1.tension_at_nominal_mass_n < table1.tension_calibrated_n
    assert table1.cable.m_kg_per_m == table1.m_kg_per_m
    assert not table1.damping["resolvable"]


@pytest.mark.parametrize("seed", range(5))
def test_recovers_a_mass_two_percent_off_from_36_windows(seed):
    """Truth m = 1.02 × nominal, records from the model's own frequencies: error < 0.3 %,
    and the reported std covers the error (within 2.5 std)."""
    m_true = CABLE.m_kg_per_m * 1.02
    f_true = {p: model_frequencies_hz(CABLE, m_true, 8, p) for p in ("in", "out")}
    r = synthetic_windows(CABLE, n_windows=36, axes=("y", "z"), frequencies_hz=f_true, seed=seed)
    ident = identify_modes(r.windows, 60.0, r.axes, start_s=r.start_s, f_max_hz=13.0)
    cal = calibrate_mass(CABLE, ident)
    err = cal.m_kg_per_m / m_true - 1
    assert abs(err) < 0.003
    assert abs(err) * m_true <= 2.5 * cal.m_std_kg_per_m
    # residuals are noise: within 3.5 measurement std (8 modes)
    assert all(abs(m.measured_hz - m.model_hz) < 3.5 * m.measured_std_hz for m in cal.modes)
    # inherent damping: 0.5 % on every mode -> the constant form, near 0.5 %
    d = cal.damping
    assert d["resolvable"] and d["constant"]["zeta"] == pytest.approx(0.005, rel=0.2)
    cal_in = calibrate_mass(CABLE, ident, plane="in")
    assert cal_in.m_kg_per_m == pytest.approx(m_true, rel=0.004)


def test_fit_inherent_damping_recovers_each_form():
    f = np.array([1.47, 2.94, 4.40, 5.87])
    w = 2 * np.pi * f
    s = np.full(4, 1e-5)
    m_node = CABLE.m_kg_per_m * CABLE.L0_m / (CABLE.nodes - 1)
    # seed's nodal dashpot 7.8 kg/s: ζ = c/(2 m_node ω) -> the nodal form, c back
    z = 7.8 / m_node / (2 * w)
    d = fit_inherent_damping(CABLE, np.arange(1, 5), f, z, s)
    assert d["nodal"]["c_node_kg_per_s"] == pytest.approx(7.8, rel=1e-6)
    assert d["preferred"] == "nodal"
    assert z[0] == pytest.approx(0.0123, rel=0.01)  # DESIGN.md: ζ1 ≈ 1.2 %
    # Rayleigh α, β
    z = 0.02 / (2 * w) + 3e-4 * w / 2
    d = fit_inherent_damping(CABLE, np.arange(1, 5), f, z, s)
    assert d["rayleigh"]["alpha_per_s"] == pytest.approx(0.02, rel=1e-4)
    assert d["rayleigh"]["beta_s"] == pytest.approx(3e-4, rel=1e-4)
    # constant
    d = fit_inherent_damping(CABLE, np.arange(1, 5), f, np.full(4, 0.004), s)
    assert d["constant"]["zeta"] == pytest.approx(0.004) and d["preferred"] == "constant"
    assert fit_inherent_damping(CABLE, np.array([]), f[:0], f[:0], f[:0])["resolvable"] is False


def test_rows_with_std_and_birge_inflation():
    """Mutually inconsistent modes inflate the std by sqrt(χ²/(k-1))."""
    good = calibrate_mass(CABLE, [(1, 1.4375, 0.002), (2, 2.875, 0.002)])
    bad = calibrate_mass(CABLE, [(1, 1.4375, 0.002), (2, 2.95, 0.002)])
    assert bad.chi2 > 100 * max(good.chi2, 1e-3)
    assert bad.m_std_kg_per_m > 5 * good.m_std_kg_per_m


@pytest.mark.parametrize(
    ("rows", "kw", "field"),
    [
        ([], {}, "frequencies"),
        ([(1, 1.4, 0.0)], {}, "frequencies"),  # no std and no bins
        ([(0, 1.4, 0.01)], {}, "frequencies"),
        ([(1, -1.4, 0.01)], {}, "frequencies"),
        ([(1, 1.4, 0.01), (1, 1.5, 0.01)], {}, "frequencies"),
        ([(1, 0.5, 0.01)], {}, "frequencies"),  # would need 8.6x the mass
        ([(60, 88.0, 0.01)], {}, "frequencies"),  # beyond the 101-node model
        ([(1, 1.4, 0.01)], {"bin_width_hz": -1.0}, "bin_width_hz"),
        ([(1, 1.4, 0.01)], {"plane": "diagonal"}, "plane"),
        ([(1, 1.4)], {}, "frequencies"),
    ],
)
def test_bad_input_names_the_field(rows, kw, field):
    with pytest.raises(ModelInputError) as exc:
        calibrate_mass(CABLE, rows, **kw)
    assert exc.value.field == field


def test_identification_without_the_plane_is_refused():
    r = synthetic_windows(CABLE, n_windows=2, axes=("y",), seed=1)
    ident = identify_modes(r.windows, 60.0, r.axes, start_s=r.start_s)
    with pytest.raises(ModelInputError) as exc:
        calibrate_mass(CABLE, ident, plane="out")
    assert exc.value.field == "identified"
