"""The frequency likelihood's systematic term: an error common to every block of one
mode and plane (the identification's bias) does not average out over blocks
(docs/diagnosis.md, *h/weekfp*)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import model.diagnosis.fit as fit
from model.diagnosis.features import stack_features
from model.diagnosis.fit import (
    FREQUENCY_SYSTEMATIC_FRACTION,
    fit_class,
    frequency_groups,
    systematic_whitening,
)
from tests.model.diag_helpers import closed_form_windows


def test_whitening_is_the_exact_marginal_of_a_shared_offset_per_group():
    # eᵀ(D + σ_g² 1 1ᵀ per group)⁻¹ e and ln det against the dense Gaussian, to roundoff
    rng = np.random.default_rng(3)
    inv = rng.integers(0, 3, 40)
    s = rng.uniform(0.5, 2.0, 40)
    e = rng.standard_normal(40) * s + np.array([0.3, -0.1, 0.0])[inv]
    sig = np.array([0.2, 0.05, 0.0])
    rw, logdet = systematic_whitening(e / s, s, inv, sig)
    cov = np.diag(s**2) + (sig[inv][:, None] * sig[inv][None, :]) * (inv[:, None] == inv[None, :])
    assert float(rw @ rw) == pytest.approx(float(e @ np.linalg.solve(cov, e)), rel=1e-12)
    ld_rel = np.linalg.slogdet(cov)[1] - float(np.sum(np.log(s**2)))
    assert logdet == pytest.approx(-0.5 * ld_rel, rel=1e-12)
    # no systematic error: the residuals unchanged
    r0, ld0 = systematic_whitening(e / s, s, inv, np.zeros(3))
    assert np.array_equal(r0, e / s) and ld0 == 0.0


def test_systematic_std_is_the_fraction_of_a_blocks_median_std_per_mode_and_plane():
    _, ws = closed_form_windows(n_windows=8, n_modes=3, f_rel_std=0.002)
    obs, _ = stack_features(ws)
    inv, sig = frequency_groups(obs)
    assert len(sig) == 6  # 3 modes x 2 planes
    assert np.allclose(sig, FREQUENCY_SYSTEMATIC_FRACTION * 0.002)
    key = obs.n * 2 + obs.plane_out.astype(int)
    for g in range(6):
        assert len(np.unique(key[inv == g])) == 1


def test_a_parameter_read_from_one_mode_is_known_no_better_than_its_systematic_error(
    monkeypatch,
):
    """κ is read from the in-plane first mode alone: its std after N blocks is
    ``σ_κ(N)·sqrt(1 + ε² N)`` (equal block stds), not ``σ_κ(N)`` — on 168 blocks, ε = 0.05,
    1.19× (within 5 %: the scale, fitted on every mode, adds a little to both)."""
    n_win = 168
    _, ws = closed_form_windows(
        "sag_extensibility", {"kappa": 1.5}, n_windows=n_win, n_modes=4, seed=5
    )
    ctx = closed_form_windows(n_windows=1, n_modes=4)[0]
    obs, _ = stack_features(ws)
    with_term = fit_class(ctx, obs, ["sag_extensibility"])
    monkeypatch.setattr(fit, "FREQUENCY_SYSTEMATIC_FRACTION", 0.0)
    without = fit_class(ctx, obs, ["sag_extensibility"])
    ratio = with_term.param_std["kappa"] / without.param_std["kappa"]
    eps = FREQUENCY_SYSTEMATIC_FRACTION
    assert ratio == pytest.approx(math.sqrt(1 + eps**2 * n_win), rel=0.05)
    # the estimate itself barely moves (the term reweights group means, not blocks)
    assert with_term.params["kappa"] == pytest.approx(without.params["kappa"], abs=0.1)


def test_a_shared_offset_of_the_in_plane_first_mode_is_not_named_sag_after_a_week(monkeypatch):
    """An in-plane first mode identified 0.035 % high in every one of 168 blocks (block std
    0.2 %, i.e. 0.175 of a block's std: a shared error a few times the systematic term's
    0.05) is named sag without the term and not with it; a real κ = 2 (+0.15 %) still is."""
    ctx, ws = closed_form_windows(n_windows=168, n_modes=4, seed=11)
    ws = [
        replace(
            w,
            modes=tuple(
                replace(m, frequency_hz=m.frequency_hz * 1.00035)
                if (m.n == 1 and m.axis == "y")
                else m
                for m in w.modes
            ),
        )
        for w in ws
    ]
    from model.diagnosis.fit import diagnose_features

    ans = diagnose_features(ctx, ws, n_folds=4, try_pairs=False)
    assert ans["verdict"]["effect"] == "none"
    with monkeypatch.context() as mp:
        mp.setattr(fit, "FREQUENCY_SYSTEMATIC_FRACTION", 0.0)
        before = diagnose_features(ctx, ws, n_folds=4, try_pairs=False)
    assert before["verdict"]["effect"] == "sag_extensibility"
    ctx, ws = closed_form_windows(
        "sag_extensibility", {"kappa": 2.0}, n_windows=168, n_modes=4, seed=11
    )
    ans = diagnose_features(ctx, ws, n_folds=4, try_pairs=False)
    assert ans["verdict"]["effect"] == "sag_extensibility"
