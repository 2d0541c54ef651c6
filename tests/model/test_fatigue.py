"""Fatigue: rainflow, S-N curves, Miner, anchorage stresses."""

from __future__ import annotations

import numpy as np
import pytest

from model.errors import ModelInputError
from model.fatigue import (
    EN1992_STRAND,
    EN1993_1_11_STRANDS,
    SNCurve,
    anchorage_fatigue,
    equivalent_stress_range,
    fatigue_damage,
    miner_damage,
    rainflow_cycles,
    sn_curve,
)


def test_curve_passes_its_detail_category_and_slopes():
    c = EN1993_1_11_STRANDS
    assert c.cycles_to_failure(160e6) == pytest.approx(2e6)
    # slope 4 above the knee
    assert c.cycles_to_failure(320e6) == pytest.approx(2e6 / 16)
    # slope 6 below it, continuous at the knee
    assert c.knee_pa == pytest.approx(160e6)
    assert c.cycles_to_failure(100e6) == pytest.approx(2e6 * 1.6**6)
    # cut-off at 1e8 cycles: 160 MPa·(2e6/1e8)^(1/6)
    assert c.cutoff_pa == pytest.approx(160e6 * (2e6 / 1e8) ** (1 / 6))
    assert np.isinf(c.cycles_to_failure(0.99 * c.cutoff_pa))
    assert np.isinf(c.cycles_to_failure(0.0))
    e2 = EN1992_STRAND
    assert e2.cycles_to_failure(185e6 / 1.15) == pytest.approx(1e6)
    assert sn_curve("en1992-strand") is EN1992_STRAND


def test_rainflow_of_a_constant_amplitude_sine():
    t = np.linspace(0, 10, 2001)
    x = 50e6 * np.sin(2 * np.pi * t)  # 10 periods, range 100 MPa
    r, n = rainflow_cycles(x)
    assert np.sum(n) == pytest.approx(10.0, abs=0.51)
    assert r.max() == pytest.approx(100e6, rel=1e-4)


def test_miner_sums_the_cycles():
    c = EN1993_1_11_STRANDS
    assert miner_damage([160e6, 320e6], [1000, 10], c) == pytest.approx(1000 / 2e6 + 10 / 1.25e5)
    t = np.linspace(0, 100, 20001)
    res = fatigue_damage(100e6 + 80e6 * np.sin(2 * np.pi * t), c, duration_s=100.0)
    expected = 100 / c.cycles_to_failure(160e6)
    assert res.damage == pytest.approx(expected, rel=0.01)
    assert res.damage_per_year == pytest.approx(res.damage * 365.25 * 86400 / 100.0)
    assert res.equivalent_range_pa == pytest.approx(160e6 * (100 / 2e6) ** 0.25, rel=0.01)
    assert res.stress_range_pa == pytest.approx(160e6, rel=1e-6)


def test_small_ranges_do_no_damage_but_keep_an_equivalent_range():
    t = np.linspace(0, 10, 2001)
    res = fatigue_damage(1e6 * np.sin(2 * np.pi * t))
    assert res.damage == 0.0
    assert res.equivalent_range_pa > 0
    assert equivalent_stress_range([], []) == 0.0


def test_anchorage_fatigue_uses_the_end_segments():
    nt = 500
    t = np.linspace(0, 5, nt)
    T = np.full((nt, 4), 2.7e6)
    T[:, 0] += 4e5 * np.sin(2 * np.pi * t)
    T[:, -1] += 1e5 * np.sin(2 * np.pi * t)
    out = anchorage_fatigue(T, 4.0e-3, duration_s=5.0)
    assert out["lower"].stress_range_pa == pytest.approx(2e8, rel=1e-3)
    assert out["upper"].stress_range_pa == pytest.approx(5e7, rel=1e-3)
    assert out["lower"].damage > out["upper"].damage >= 0
    assert set(out["lower"].to_dict()) >= {"damage", "equivalent_range_pa", "curve"}


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda: SNCurve("x", -1.0), "sn_curve.delta_sigma_c_pa"),
        (lambda: SNCurve("x", 1e8, N_l=1e3), "sn_curve.N_l"),
        (lambda: sn_curve("aisc"), "sn_curve"),
        (lambda: rainflow_cycles(np.array([0.0, np.nan])), "stress"),
        (lambda: rainflow_cycles(np.zeros((2, 2))), "stress"),
        (lambda: fatigue_damage(np.zeros(3), exposure=2.0), "exposure"),
        (lambda: fatigue_damage(np.zeros(3), duration_s=0.0), "duration_s"),
        (lambda: anchorage_fatigue(np.zeros(3), 1.0), "tension_n"),
        (lambda: anchorage_fatigue(np.zeros((3, 2)), 0.0), "A_m2"),
    ],
)
def test_errors_name_the_field(call, field):
    with pytest.raises(ModelInputError) as info:
        call()
    assert info.value.field == field
