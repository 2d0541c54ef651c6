"""The free joint fit's damping model (``_free_joint_stage2``): the power law's damping
kept unless the data reject it against one ζ per mode (χ² with K − 2 dof, h/freepow)."""

from __future__ import annotations

import numpy as np
import pytest

from model import identification as ident

F_TRUE = np.array([2.0, 2.25, 2.5])  # three overlapping modes on one axis


def _fit(zetas, seed):
    """``_joint_fit`` (no prior) of one axis whose averaged periodogram (four 300-s
    windows at 40 Hz) is the modes' expected periodogram over a white background times
    Gamma(4)/4 noise; returns ln ζ and std(ln ζ) per mode."""
    rng = np.random.default_rng(seed)
    dt, n, M = 1.0 / 40.0, 12000, 4
    freq = np.arange(n // 2 + 1) / (n * dt)
    E = np.full(freq.size, 0.05)
    for f, z in zip(F_TRUE, zetas, strict=True):
        k = np.asarray(ident.expected_periodogram(freq, np.array([f]), np.array([z]), n, dt))
        E = E + 20.0 * k.reshape(-1) / k.max()
    y = E * rng.gamma(M, 1.0 / M, size=freq.size)
    g = ident._Group(n, M, freq, y[None, :], np.zeros((1, 1)), np.zeros((0, 0, 0)))
    c = F_TRUE.size
    th, _, var_u, _, _, _ = ident._joint_fit(
        g, np.array([8, 9, 10]), np.zeros(c, dtype=int), np.zeros((c, 5)), F_TRUE, 0.25, dt
    )
    return th[:, 1], np.sqrt(var_u)


def _off_power_law(u):
    """Largest residual of ln ζ from the least-squares line in ln f."""
    A = np.stack([np.ones(F_TRUE.size), np.log(F_TRUE)], axis=1)
    return float(np.abs(u - A @ np.linalg.lstsq(A, u, rcond=None)[0]).max())


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_constant_damping_keeps_the_power_law(seed):
    # ζ 2 % on every mode: the data do not reject the power law, so the reported ln ζ lie
    # on it (to rounding, 1e-9) with finite stds; per-mode damping would scatter them
    # off the line (these three tests fail without h/freepow)
    u, sd = _fit([0.02] * 3, seed)
    assert _off_power_law(u) < 1e-9
    assert np.all(np.isfinite(sd)) and np.all(sd > 0)
    # the power law's damping near the truth: within 3 std (ln ζ)
    assert np.all(np.abs(u - np.log(0.02)) < 3.0 * sd)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_damping_that_is_no_power_law_switches_to_per_mode(seed):
    # ζ 1 %, 6 %, 1 %: no power law fits it; the per-mode fit is kept (ln ζ more than 0.3
    # off any line) and the broad middle mode within 30 % of its ζ
    u, sd = _fit([0.01, 0.06, 0.01], seed)
    assert _off_power_law(u) > 0.3
    assert abs(np.exp(u[1]) / 0.06 - 1.0) < 0.3
    assert np.all(np.isfinite(sd))
