"""Closed forms: taut string, Irvine, clamped bending factor, Krenk, exact damped string."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from model import theory
from model.errors import ModelInputError

T, M, L = 2.776e6, 36.6, 93.7


def test_taut_string():
    f = theory.taut_string_hz(np.arange(1, 4), T, M, L)
    assert_allclose(f, np.arange(1, 4) / (2 * L) * math.sqrt(T / M), rtol=1e-14)


def test_irvine_limits():
    f1 = theory.taut_string_hz(1, T, M, L)[0]
    # λ² -> 0: the symmetric modes are the odd taut-string modes
    assert_allclose(
        theory.irvine_symmetric_hz(1e-8, T, M, L, 3), f1 * np.array([1, 3, 5]), rtol=1e-8
    )
    # crossover: at λ² = 4π² the first symmetric mode equals the first antisymmetric (2 f1)
    assert_allclose(theory.irvine_symmetric_hz(4 * math.pi**2, T, M, L)[0], 2 * f1, rtol=1e-10)
    # the root satisfies tan(x) = x - 4 x³/λ²
    lam2 = 0.035
    x = theory.irvine_symmetric_hz(lam2, T, M, L)[0] * 2 * math.pi * L / math.sqrt(T / M) / 2
    assert_allclose(math.tan(x), x - 4 * x**3 / lam2, rtol=1e-8)
    # small-λ² expansion of the shift: Δω/ω ≈ 4λ²/π⁴ ... monotone and small here
    shift = theory.irvine_symmetric_hz(lam2, T, M, L)[0] / f1 - 1
    assert 0.0013 < shift < 0.0016


def test_clamped_factor():
    xi = 310.0
    n = np.arange(1, 4)
    assert_allclose(
        theory.clamped_bending_factor(n, xi), 1 + 2 / xi + (4 + n**2 * math.pi**2 / 2) / xi**2
    )


def test_krenk_optimum_and_maximum():
    xc = 0.02 * L
    c_opt = theory.krenk_optimal_c(1, xc, L, T, M)
    assert_allclose(c_opt, math.sqrt(T * M) / (math.pi * 0.02), rtol=1e-14)
    z = theory.krenk_damping_ratio(1, c_opt, xc, L, T, M)[0]
    assert_allclose(z, 0.01, rtol=1e-12)  # x_c / (2L)
    cs = np.geomspace(c_opt / 10, c_opt * 10, 201)
    zs = [theory.krenk_damping_ratio(1, c, xc, L, T, M)[0] for c in cs]
    assert max(zs) <= 0.01 + 1e-15


def test_exact_damped_string_against_krenk():
    # REFERENCES.md §1.3 worked example: a/L = 2 %: ζ1,max ≈ 1.02 % near c ≈ 1.55e5 N s/m
    xc = 0.02 * L
    cs = np.geomspace(0.8e5, 3e5, 31)
    zs = np.array([theory.damped_string_exact(1, c, xc, L, T, M)[1] for c in cs])
    k = int(np.argmax(zs))
    assert_allclose(zs[k], 0.0102, atol=1e-4)
    assert_allclose(cs[k], 1.55e5, rtol=0.08)
    # for a small x_c/L the exact value tends to Krenk's asymptote
    xc = 0.002 * L
    c = theory.krenk_optimal_c(1, xc, L, T, M)
    assert_allclose(
        theory.damped_string_exact(1, c, xc, L, T, M)[1],
        theory.krenk_damping_ratio(1, c, xc, L, T, M)[0],
        rtol=0.01,
    )
    # no dashpot: the undamped string
    f, z = theory.damped_string_exact(2, 0.0, xc, L, T, M)
    assert_allclose(f, theory.taut_string_hz(2, T, M, L)[0], rtol=1e-8)
    assert abs(z) < 1e-10


def test_large_amplitude_shift():
    # ΔT = EA (π a / L)² / 4 at the peak; Δf/f = 3/8 of (ΔT/T)/(sin² mean) ...
    s = theory.large_amplitude_shift(np.array([1, 2]), 0.5, 8e8, T, L)
    assert_allclose(s, 3 * 8e8 * (np.array([1, 2]) * math.pi * 0.5) ** 2 / (32 * L**2 * T))
    assert theory.large_amplitude_shift(1, 0.0, 8e8, T, L)[0] == 0.0


@pytest.mark.parametrize(
    "call",
    [
        lambda: theory.taut_string_hz(1, -1.0, M, L),
        lambda: theory.taut_string_hz(0, T, M, L),
        lambda: theory.taut_string_hz(1.5, T, M, L),
        lambda: theory.irvine_symmetric_hz(0.0, T, M, L),
        lambda: theory.irvine_symmetric_hz(0.03, T, M, L, n_roots=0),
        lambda: theory.clamped_bending_factor(1, -3.0),
        lambda: theory.krenk_damping_ratio(1, -1.0, 1.0, L, T, M),
        lambda: theory.krenk_damping_ratio(1, 1.0, 2 * L, L, T, M),
        lambda: theory.krenk_optimal_c(1, 0.0, L, T, M),
        lambda: theory.damped_string_exact(1, 1.0, float("nan"), L, T, M),
        lambda: theory.large_amplitude_shift(1, -0.1, 8e8, T, L),
    ],
)
def test_bad_inputs(call):
    with pytest.raises(ModelInputError):
        call()
