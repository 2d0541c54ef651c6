"""Mass recalibration on the model's linearised modes: synthetic truth, Table 1, damping, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from model.cable import preset
from model.calibration import (
    FREQUENCY_DRIFT_REL,
    calibrate_mass,
    continuum_frequencies_hz,
    fit_inherent_damping,
    model_frequencies_hz,
    model_frequency_rel_std,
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
        f, _ = continuum_frequencies_hz(CABLE, m_test, 3, "out")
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
    """Truth m = 1.02 × nominal, records from the continuum model's frequencies: error < 0.3 %,
    and the reported std covers the error (within 3.5 std per seed: over seeds 0-29 of the
    true-acceleration records the error is −0.11 ± 0.2 std on average with an RMS of 1.07 std,
    so the std is honest, and seed 2 lands at −3.1 std; 3.5 std over 5 seeds is a 0.2 %
    family-wise false alarm, 2.5 std was 6 %)."""
    m_true = CABLE.m_kg_per_m * 1.02
    f_true = {p: continuum_frequencies_hz(CABLE, m_true, 8, p)[0] for p in ("in", "out")}
    r = synthetic_windows(CABLE, n_windows=36, axes=("y", "z"), frequencies_hz=f_true, seed=seed)
    ident = identify_modes(r.windows, 60.0, r.axes, start_s=r.start_s, f_max_hz=13.0)
    cal = calibrate_mass(CABLE, ident)
    err = cal.m_kg_per_m / m_true - 1
    assert abs(err) < 0.003
    assert abs(err) * m_true <= 3.5 * cal.m_std_kg_per_m
    # residuals are noise: within 3.5 measurement std (8 modes)
    assert all(abs(m.measured_hz - m.model_hz) < 3.5 * m.measured_std_hz for m in cal.modes)
    # inherent damping: 0.5 % on every mode -> the constant form, near 0.5 %
    d = cal.damping
    assert d["resolvable"] and d["constant"]["zeta"] == pytest.approx(0.005, rel=0.2)
    cal_in = calibrate_mass(CABLE, ident, plane="in")
    assert cal_in.m_kg_per_m == pytest.approx(m_true, rel=0.004)
    # the calibrated model's frequencies as a prior: its stated relative std (without the
    # drift allowance, which covers what these records do not have) covers its error
    # against the truth on every mode, within 3.5 std as the mass above
    r_rel = np.log([m.measured_hz / m.model_hz for m in cal.modes])
    s_rel = np.array([m.measured_std_hz / m.measured_hz for m in cal.modes])
    sd_lnm = cal.m_std_kg_per_m / cal.m_kg_per_m
    own = model_frequency_rel_std(np.full(r_rel.size, -0.5), sd_lnm, r_rel, s_rel, drift=0.0)
    f_model = np.array([m.model_hz for m in cal.modes])
    f_truth = f_true["out"][[m.n - 1 for m in cal.modes]]
    assert np.all(np.abs(f_model / f_truth - 1) <= 3.5 * own)
    assert cal.frequency_rel_std == pytest.approx(math.hypot(own, FREQUENCY_DRIFT_REL), rel=0.02)


def _string_chain_pct(n: np.ndarray, segments: int) -> np.ndarray:
    """Lumped-chain dispersion of a taut string, 100 (f_FD/f − 1) (REFERENCES §1.9)."""
    x = n * np.pi / (2 * segments)
    return 100 * (np.sin(x) / x - 1)


@pytest.fixture(scope="module", params=[1.0, 1.02], ids=["nominal", "plus2pct"])
def continuous_truth(request):
    """Calibrations on records of a continuous string (synthetic default truth, 8 modes,
    24 contiguous windows) at mass factor × nominal, seeds 1..7."""
    m_true = CABLE.m_kg_per_m * request.param
    truth = CABLE.with_(m_kg_per_m=m_true)
    cals = {}
    for seed in range(1, 8):
        r = synthetic_windows(truth, n_windows=24, axes=("y", "z"), contiguous=True, seed=seed)
        ident = identify_modes(r.windows, r.sample_rate_hz, r.axes, start_s=r.start_s)
        cals[seed] = calibrate_mass(CABLE, ident)
    return m_true, cals


def test_continuous_cable_records_calibrate_without_mesh_bias(continuous_truth):
    """The FD model alone put m 0.3 % low (seed 7: 36.646 ± 0.033, 3.4 std below the truth);
    extrapolated to the continuum: every seed within 0.3 % and 2.5 std, and no systematic
    offset across seeds (mean z within ±1, 2.6 std of a mean of 7; it was ≈ −3). (Seed 7
    within 1 std was asserted on the displacement-shaped records; on the true accelerations
    of 77ec65a it is at +2.0 std at 1.02 × nominal, a 1-std check of one seed failing 32 %
    of the time for an honest std.)"""
    m_true, cals = continuous_truth
    z = []
    for cal in cals.values():
        err = cal.m_kg_per_m - m_true
        assert abs(err) / m_true < 0.003
        assert abs(err) <= 2.5 * cal.m_std_kg_per_m
        assert cal.evaluations <= 7
        z.append(err / cal.m_std_kg_per_m)
    assert abs(np.mean(z)) < 1.0


def test_discretisation_correction_is_the_chain_dispersion(continuous_truth):
    """The reported correction is the lumped chain's dispersion (string: sin x / x, x = nπ/2N_s),
    growing with n: −0.10 % at n = 5 for 100 segments (REFERENCES §1.9)."""
    _, cals = continuous_truth
    cal = cals[7]
    n = np.array([m.n for m in cal.modes])
    disc = np.array([m.discretisation_pct for m in cal.modes])
    assert disc == pytest.approx(_string_chain_pct(n, CABLE.nodes - 1), abs=2e-3)
    assert np.all(np.diff(disc) < 0)
    assert disc[n == 5][0] == pytest.approx(-0.10, abs=0.005)


def test_richardson_extrapolation_is_second_order_with_sag_ei_and_damping():
    """FD frequencies converge as h² (nodal dashpot rescaled with h; bending stiffness;
    sag in-plane), and (h, h/2) Richardson agrees with the one from the finer pair."""
    for cable in (CABLE.with_(nodes=26), CABLE.with_(nodes=26, EI_nm2=1.2e5)):
        for plane in ("out", "in"):
            f = {
                nn: model_frequencies_hz(cable, cable.m_kg_per_m, 6, plane, nodes=nn)
                for nn in (26, 51, 101)
            }
            order = np.log2((f[51] - f[26]) / (f[101] - f[51]))
            assert order == pytest.approx(2.0, abs=0.05)
            coarse, f26 = continuum_frequencies_hz(cable, cable.m_kg_per_m, 6, plane)
            fine = (4 * f[101] - f[51]) / 3
            # what is left after (h, h/2) extrapolation is < 2 % of the mesh's own error
            rich_err = np.abs(coarse / fine - 1)
            mesh_err = np.abs(f26 / fine - 1)
            assert np.all(rich_err < 0.02 * mesh_err)
    # the per-node dashpot is a property of the mesh: rescaled, the damping ratio is the same
    from model.modes import modes

    a = modes(CABLE, 2).damping("out")
    b = modes(CABLE, 2, nodes=201, c_node_kg_per_s=CABLE.c_node_kg_per_s / 2).damping("out")
    assert b == pytest.approx(a, rel=1e-3)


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


def test_model_frequency_rel_std_closed_forms():
    """σ² = (|∂ln f/∂ln m| σ_ln m)² + d² + drift², d² = max(0, Σr²/(k − 1) − mean σ²)."""
    J = np.full(3, -0.5)
    # residuals no larger than their noise: the mass term and the drift only
    assert model_frequency_rel_std(J, 0.01, np.zeros(3), np.full(3, 1e-3)) == pytest.approx(
        math.hypot(0.005, FREQUENCY_DRIFT_REL)
    )
    # one mode: its residual is 0 by construction, no dispersion term
    assert model_frequency_rel_std(J[:1], 0.01, np.array([0.02]), np.array([1e-3]), drift=0) == (
        pytest.approx(0.005)
    )
    # scatter of 1 % the noise (0.1 %) does not explain: d² = 3e-4/2 − 1e-6
    r = np.array([0.01, -0.01, 0.01])
    d2 = 3e-4 / 2 - 1e-6
    got = model_frequency_rel_std(J, 0.0, r, np.full(3, 1e-3), drift=0.0)
    assert got == pytest.approx(math.sqrt(d2), rel=1e-12)


def test_table1_states_the_model_frequencies_std(table1):
    """From Table 1's bins: the mass's std carried to f (½ σ_m/m: f ∝ m^-1/2) and the drift."""
    half = 0.5 * table1.m_std_kg_per_m / table1.m_kg_per_m
    assert table1.frequency_rel_std >= math.hypot(half, FREQUENCY_DRIFT_REL) * 0.98
    assert table1.frequency_rel_std < 0.02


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
