"""The diagnosis's parameter uncertainty: the posterior covariance of the MAP fit.

``fit.posterior_covariance`` is ``(JᵀJ + P)⁻¹`` with P the uniform priors' Gaussian
equivalents (12/width²); the old ``pinv(JᵀJ)`` dropped the near-null direction of a
parameter aliased with the calibration and reported a std of ~0 for it
(docs/diagnosis.md, *Fit*).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import model.diagnosis.fit as fit
from model.diagnosis.effects import EFFECTS
from model.diagnosis.features import stack_features
from model.diagnosis.fit import diagnose_features, fit_class, posterior_covariance
from tests.model.diag_helpers import L, T, closed_form_windows


def _pinv(J: np.ndarray, prior_precision: np.ndarray) -> np.ndarray:
    return np.linalg.pinv(J.T @ J)


def _prior_sd(effect: str, name: str) -> float:
    p = next(q for q in EFFECTS[effect].parameters if q.name == name)
    return p.width / math.sqrt(12.0)


def _std_u(f, effect: str, name: str) -> float:
    """The std in fit coordinates (ln for log parameters)."""
    p = next(q for q in EFFECTS[effect].parameters if q.name == name)
    sd = f.param_std[name]
    return sd / f.params[name] if p.log else sd


@pytest.fixture(scope="module")
def aliased():
    """End fixity with EI known: a uniform +2χℓ/L on every mode, the free scale's."""
    EI, chi = 1.25e5, 0.9
    shift = -math.log(1 - 2 * chi * math.sqrt(EI / T) / L)
    ctx, ws = closed_form_windows(None, n_windows=24, seed=7, scale=math.exp(shift))
    return replace(ctx, EI_nm2=EI), ws


def test_posterior_covariance_is_the_regularised_inverse_and_never_exceeds_the_prior():
    rng = np.random.default_rng(0)
    J = rng.standard_normal((40, 5)) * np.array([1e4, 3e2, 1.0, 1e-2, 5.0])
    P = 12.0 / np.array([1.0, 0.02, 0.02, 3.0, 9.9]) ** 2
    S = posterior_covariance(J, P)
    np.testing.assert_allclose(S, np.linalg.inv(J.T @ J + np.diag(P)), rtol=1e-8)
    # Σ ⪯ P⁻¹ (JᵀJ ⪰ 0): every direction, not only the diagonal
    assert np.linalg.eigvalsh(np.diag(1 / P) - S).min() > -1e-12 * (1 / P).max()
    # an exactly aliased pair (column 4 = 0.01 × column 0, like the fixity's uniform shift
    # against the scale's: a full range of it is a small scale change): the data fix only their
    # combination, the prior the rest, so the std stays finite and near the prior's
    Ja = J.copy()
    Ja[:, 4] = 0.01 * Ja[:, 0]
    Sa = posterior_covariance(Ja, P)
    sd_prior = 1 / math.sqrt(P[4])
    assert 0.9 * sd_prior < math.sqrt(Sa[4, 4]) <= sd_prior * (1 + 1e-12)
    assert math.sqrt(np.linalg.pinv(Ja.T @ Ja)[4, 4]) < 0.1 * sd_prior  # what pinv said


def test_a_parameter_aliased_with_the_scale_gets_the_priors_std_not_zero(aliased, monkeypatch):
    ctx, ws = aliased
    obs, _ = stack_features(ws)
    f = fit_class(ctx, obs, ["boundary_restraint"])
    sd_prior = _prior_sd("boundary_restraint", "fixity")  # 1/√12 = 0.289
    assert "fixity" in f.inseparable
    assert f.param_std["fixity"] >= 0.8 * sd_prior
    for name in f.params:  # no std above its prior's
        assert _std_u(f, "boundary_restraint", name) <= _prior_sd("boundary_restraint", name) * (
            1 + 1e-9
        )
    assert "fixity" in f.prior_limited
    # the old covariance: pinv drops the direction the data do not see (std ~1e-4)
    monkeypatch.setattr(fit, "posterior_covariance", _pinv)
    old = fit_class(ctx, obs, ["boundary_restraint"])
    assert old.param_std["fixity"] < 0.01 * sd_prior


def test_a_well_identified_parameter_keeps_its_std_and_covers_the_truth(monkeypatch):
    EI = 2.0e5
    ctx, ws = closed_form_windows("bending_stiffness", {"EI_nm2": EI}, n_windows=16)
    obs, _ = stack_features(ws)
    f = fit_class(ctx, obs, ["bending_stiffness"])
    monkeypatch.setattr(fit, "posterior_covariance", _pinv)
    old = fit_class(ctx, obs, ["bending_stiffness"])
    assert f.params["EI_nm2"] == pytest.approx(old.params["EI_nm2"], rel=1e-12)
    # a clear n² signature: the prior (precision 12/ln(2e4)² in ln EI) barely matters
    assert f.param_std["EI_nm2"] == pytest.approx(old.param_std["EI_nm2"], rel=0.03)
    assert abs(f.params["EI_nm2"] - EI) <= 3 * f.param_std["EI_nm2"]
    assert f.prior_limited == ()
    # and the evidence's Ockham factor with it (same covariance, same fit)
    assert f.log_evidence == pytest.approx(old.log_evidence, abs=0.05)


def test_the_answer_says_what_each_std_means(aliased):
    from service.cli.diag_cmds import format_diagnosis

    ctx, ws = aliased
    ans = diagnose_features(ctx, ws, n_folds=4, candidates=["boundary_restraint"])
    row = next(r for r in ans["effects"] if r["effect"] == "boundary_restraint")
    assert row["parameter_status"]["fixity"] == "not_separable"
    assert row["parameter_std"]["fixity"] >= 0.8 * _prior_sd("boundary_restraint", "fixity")
    assert "fixity_prior_limited" in row["flags"]
    assert set(ans["verdict"]) >= {"parameter_std", "parameter_status"}
    text = format_diagnosis({**ans, "n_windows": len(ws), "folds": 4})
    line = next(ln for ln in text.splitlines() if ln.startswith("boundary_restraint"))
    assert f"fixity={row['parameters']['fixity']:.3g} ± " in line
    assert "[not_separable]" in line
    # a measured parameter carries no bracket
    ctx2, ws2 = closed_form_windows("bending_stiffness", {"EI_nm2": 2.5e5}, n_windows=24, seed=3)
    ans2 = diagnose_features(ctx2, ws2, n_folds=4, candidates=["bending_stiffness"])
    assert ans2["verdict"]["effect"] == "bending_stiffness"
    assert ans2["verdict"]["parameter_status"] == {"EI_nm2": "identified"}
    text2 = format_diagnosis({**ans2, "n_windows": len(ws2), "folds": 4})
    assert "[" not in text2.splitlines()[0]


def test_an_unidentified_parameter_costs_the_evidence_only_the_gaussian_constant(aliased):
    # the fixity adds nothing the free scale cannot do: boundary_restraint's likelihood is
    # bending's, and with the posterior covariance its Ockham factor for the fixity is
    # ½ ln(2π · (1/12)) − ln 1 = −0.32 (the prior's own Laplace volume); pinv's near-zero
    # variance charged it as if the data had pinned the fixity (−13 nats on this case)
    ctx, ws = aliased
    obs, _ = stack_features(ws)
    fb = fit_class(ctx, obs, ["boundary_restraint"])
    fe = fit_class(ctx, obs, ["bending_stiffness"])
    assert fb.log_lik == pytest.approx(fe.log_lik, abs=0.05)
    assert fb.log_evidence - fe.log_evidence == pytest.approx(
        0.5 * math.log(2 * math.pi / 12), abs=0.1
    )


def test_temperature_alpha_std_covers_a_mass_error_in_the_scale():
    """Features whose +2 % frequency scale is a mass error (the temperature effect at the
    nominal tension, every frequency × 1.02): the fit reads the scale as tension, so α
    comes out high by ≈ 2s (4 %), many statistical stds; the scale's other reading in α's
    systematic std (|α_m − α|/√3) covers it within √3 of it, and the verdict and the
    table for a person carry it."""
    from service.cli.diag_cmds import format_diagnosis

    alpha = 8e-6
    ctx, ws = closed_form_windows(
        "temperature_tension",
        {"alpha_eff_per_k": alpha},
        n_windows=40,
        seed=5,
        f_rel_std=5e-4,
        scale=1.02,
    )
    ans = diagnose_features(ctx, ws, n_folds=4, candidates=["temperature_tension"])
    v = ans["verdict"]
    assert v["effect"] == "temperature_tension"
    got = v["parameters"]["alpha_eff_per_k"]
    sys_a = v["parameter_std_systematic"]["alpha_eff_per_k"]
    stat = math.sqrt(v["parameter_std"]["alpha_eff_per_k"] ** 2 - sys_a**2)
    err = got - alpha
    assert err / alpha == pytest.approx(2 * math.log(1.02), rel=0.15)
    assert err > 5 * stat  # the statistical std alone does not cover it
    assert err <= math.sqrt(3) * sys_a + 2 * stat
    row = next(r for r in ans["effects"] if r["effect"] == "temperature_tension")
    assert row["parameter_std_systematic"] == v["parameter_std_systematic"]
    text = format_diagnosis({**ans, "n_windows": len(ws), "folds": 4})
    assert f"alpha_eff_per_k={got:.3g} ± " in text.splitlines()[0]
    assert f"(systematic {sys_a:.2g})" in text.splitlines()[0]
