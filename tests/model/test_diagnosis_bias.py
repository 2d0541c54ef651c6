"""The effect models against the benchmark's truth model, noise-free (issue 6: the
fitted parameters' biases on a week).

The truth is CORE's lumped-mass model (:func:`model.dynamics.build_model`) on the
benchmark's 51-node cable, its linearised poles from :func:`model.modes.modes` (the
benchmark dewarps its identified poles back to exactly these). The effect models are
predicted through the fit's own context (:func:`model.diagnosis.model_context` on the
same mesh) and the fit's own class (:func:`model.diagnosis.fit.fit_class`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from model.diagnosis import fit as fit_module
from model.diagnosis import model_context
from model.diagnosis.benchmark import BenchmarkConfig, benchmark_cable
from model.diagnosis.effects import (
    BENDING_SIGNATURE_DISCREPANCY,
    EFFECTS,
    irvine_symmetric_ratio,
    thermal_tension_change,
)
from model.diagnosis.features import Conditions, ModeObservation, WindowFeatures, stack_features
from model.diagnosis.fit import NC, SCALE_READING_FACTOR, _Problem, fit_class, scale_reading_std
from model.dynamics import build_model
from model.modes import modes
from model.static import static_state
from tests.model.diag_helpers import closed_form_windows, string_context

N_MODES = 8
ALPHA_FRACTION = 1.0  # the rigid-support bound: α_eff = the strand's α (largest bias)


@pytest.fixture(scope="module")
def bench_cable():
    return benchmark_cable(BenchmarkConfig())


@pytest.fixture(scope="module")
def heated_poles(bench_cable):
    """Truth frequencies per plane at cable temperatures Θ (the benchmark's truth:
    ``temperature_delta_k = fraction (Θ − 20)``, the design tension at 20 °C)."""
    out = {}
    for theta in (14.0, 20.0, 26.0, 32.0):
        md = modes(
            bench_cable,
            N_MODES,
            model=build_model(bench_cable, temperature_delta_k=ALPHA_FRACTION * (theta - 20.0)),
        )
        out[theta] = {pl: np.asarray(md.frequencies(pl)) for pl in ("in", "out")}
    return out


def test_thermal_tension_change_matches_the_elastic_catenary(bench_cable):
    """ΔT = −(EA + T) α ΔΘ/(1 + λ²/12) against CORE's elastic catenary re-solved with
    the unstretched length heated by ±10 °C: within 0.05 % (the strain's ``T/EA``,
    0.35 %, is what the ``−EA α ΔΘ`` form missed)."""
    st = static_state(bench_cable)
    T0, a = st.mean_tension_n, bench_cable.alpha_per_k
    for dtheta in (-10.0, 10.0):
        grow = 1.0 + a * dtheta
        heated = bench_cable.with_(
            L0_m=bench_cable.L0_m * grow, m_kg_per_m=bench_cable.m_kg_per_m / grow
        )
        exact = static_state(heated).mean_tension_n - T0
        got = float(thermal_tension_change(a, dtheta, bench_cable.EA_n, T0, st.lambda2))
        assert got == pytest.approx(exact, rel=5e-4)
        old = -bench_cable.EA_n * a * dtheta / (1.0 + st.lambda2 / 12.0)
        assert abs(old / exact - 1.0) > 3e-3  # the bias this removes


def test_irvine_ratio_takes_one_lambda2_per_mode():
    k = np.array([1, 2, 3])
    lam = np.array([0.03, 0.5, 0.0])
    got = irvine_symmetric_ratio(k, lam)
    for i in range(3):
        assert got[i] == pytest.approx(irvine_symmetric_ratio(k[i : i + 1], float(lam[i]))[0])


def _observations(thetas, n_modes):
    ws = []
    for w, theta in enumerate(thetas):
        ms = tuple(
            ModeObservation(n, axis, 1.0, 1e-4)
            for axis in ("y", "z")
            for n in range(1, n_modes + 1)
        )
        ws.append(WindowFeatures(3600.0 * w, ms, Conditions(temperature_c=theta)))
    return stack_features(ws)[0]


def test_temperature_slope_per_mode_matches_the_truth(bench_cable, heated_poles):
    """d ln f/dΘ of every mode and plane, about the records' mean 26 °C with the
    baseline's tension at 20 °C (the benchmark's setting): the effect model through the
    fit's context at the truth's own scale, against the truth's central difference
    (32 − 14 °C): within 0.1 % of the slope per mode. (The previous closed form,
    −EA α ΔΘ/(1 + λ²/12) with the baseline's T, was +2.3 % off out of plane and +1.4 %
    on in-plane mode 1.)"""
    ref = 26.0
    ctx = model_context(bench_cable, n_modes=N_MODES, reference_temperature_c=ref, continuum=False)
    s = float(np.log(heated_poles[ref]["out"][0] / ctx.f0_out[0]))  # the truth's scale at ref
    eff = EFFECTS["temperature_tension"]
    assert eff.tension_at_scale
    obs = _observations([14.0, 32.0], N_MODES)
    alpha = ALPHA_FRACTION * bench_cable.alpha_per_k
    dl, _ = eff.predict(ctx.at_frequency_scale(s), obs, {"alpha_eff_per_k": alpha})
    dl_old, _ = eff.predict(ctx, obs, {"alpha_eff_per_k": alpha})
    w0, w1 = obs.window == 0, obs.window == 1
    for plane_out, pl in ((False, "in"), (True, "out")):
        m0, m1 = w0 & (obs.plane_out == plane_out), w1 & (obs.plane_out == plane_out)
        model = dl[m1] - dl[m0]
        truth = np.log(heated_poles[32.0][pl] / heated_poles[14.0][pl])
        assert np.max(np.abs(model / truth - 1.0)) < 1e-3, pl
        old = dl_old[m1] - dl_old[m0]
        assert np.max(np.abs(old / truth - 1.0)) > 1e-2, pl


def test_noise_free_fit_recovers_alpha(bench_cable, heated_poles):
    """The fit on noise-free features from the truth's poles over a day's temperatures
    (14-32 °C, mean 23 °C; baseline at 20 °C): α_eff within 0.1 % of the truth
    (the previous model's fit: +1.4 %)."""
    thetas = [14.0, 20.0, 26.0, 32.0] * 3
    obs = _observations(thetas, N_MODES)
    f = np.array(
        [
            heated_poles[t]["out" if po else "in"][n - 1]
            for t, po, n in zip(obs.temperature_c, obs.plane_out, obs.n, strict=True)
        ]
    )
    rel = 1e-4 * (1.0 + 0.3 * np.sin(np.arange(f.size)))  # unequal weights, no noise
    obs = type(obs)(
        **{**obs.__dict__, "f_hz": f, "f_std_hz": f * rel},
    )
    ctx = model_context(
        bench_cable,
        n_modes=N_MODES,
        reference_temperature_c=float(np.mean(thetas)),
        continuum=False,
    )
    fit = fit_class(ctx, obs, ["temperature_tension"])
    truth = ALPHA_FRACTION * bench_cable.alpha_per_k
    assert fit.params["alpha_eff_per_k"] == pytest.approx(truth, rel=1e-3)
    assert math.isfinite(fit.param_std["alpha_eff_per_k"])


def _bending_fit(n_windows: int, EI: float = 1.0e5):
    ctx, ws = closed_form_windows(
        "bending_stiffness", {"EI_nm2": EI}, n_windows=n_windows, n_modes=8, f_rel_std=5e-4
    )
    obs, _ = stack_features(ws, n_max=ctx.n_max)
    return ctx, obs, fit_class(ctx, obs, ["bending_stiffness"])


def test_bending_signature_discrepancy_is_the_signature_at_its_top_mode():
    """EI's systematic std is σ/|∂ln f/∂EI| at the highest mode, σ =
    BENDING_SIGNATURE_DISCREPANCY × its block std: for the pinned beam
    ``∂ ln f/∂EI = ½ k²/(T + EI k²)`` (k = nπ/L, n = 8); the reported std is the root sum
    of squares with the statistical one."""
    ctx, _obs, fit = _bending_fit(40)
    EI = fit.params["EI_nm2"]
    k2 = (8 * math.pi / ctx.length_m) ** 2
    sigma = BENDING_SIGNATURE_DISCREPANCY * 5e-4
    want = sigma * 2.0 * (ctx.tension_n + EI * k2) / k2
    assert fit.param_std_systematic["EI_nm2"] == pytest.approx(want, rel=0.01)
    total = fit.param_std["EI_nm2"]
    assert total > fit.param_std_systematic["EI_nm2"]
    assert EI == pytest.approx(1.0e5, abs=3 * total)


def test_bending_signature_discrepancy_does_not_shrink_with_blocks():
    """Four times the windows: the statistical part halves, the systematic one stays."""
    _, _, few = _bending_fit(40)
    _, _, many = _bending_fit(160)
    sys_few, sys_many = few.param_std_systematic["EI_nm2"], many.param_std_systematic["EI_nm2"]
    assert sys_many == pytest.approx(sys_few, rel=0.02)
    stat_few = math.sqrt(few.param_std["EI_nm2"] ** 2 - sys_few**2)
    stat_many = math.sqrt(many.param_std["EI_nm2"] ** 2 - sys_many**2)
    assert stat_many == pytest.approx(0.5 * stat_few, rel=0.25)


def test_other_effects_have_no_signature_discrepancy():
    ctx, ws = closed_form_windows("sag_extensibility", {"kappa": 1.5}, n_windows=20)
    obs, _ = stack_features(ws, n_max=ctx.n_max)
    fit = fit_class(ctx, obs, ["sag_extensibility"])
    assert fit.param_std_systematic == {}
    assert [n for n, e in EFFECTS.items() if e.signature_discrepancy > 0] == ["bending_stiffness"]
    # the frequency scale's two readings: only the effect that reads it as a tension
    assert [n for n, e in EFFECTS.items() if e.tension_at_scale] == ["temperature_tension"]


# ---------------------------------------------------------------------------
# temperature_tension: the frequency scale read as tension (fitted) or as mass (in α's std)


def test_the_two_readings_of_the_scale_give_the_same_frequencies():
    """``f ∝ sqrt(T/m)``: ``T e^{2s}`` (tension reading) and ``m e^{−2s}`` (mass reading)
    both move the string's frequency by ``e^s``; Irvine's λ² ∝ m²/T³ moves by ``e^{−6s}``
    and ``e^{−4s}``."""
    ctx = string_context(6)
    s = 0.03
    t, m = ctx.at_frequency_scale(s), ctx.at_mass_scale(s)
    for c in (t, m):
        assert c.string_f1_hz == pytest.approx(ctx.string_f1_hz * math.exp(s), rel=1e-12)
    assert (t.m_kg_per_m, m.tension_n) == (ctx.m_kg_per_m, ctx.tension_n)
    assert t.lambda2 == pytest.approx(ctx.lambda2 * math.exp(-6 * s), rel=1e-12)
    assert m.lambda2 == pytest.approx(ctx.lambda2 * math.exp(-4 * s), rel=1e-12)
    assert ctx.at_mass_scale(0.0) is ctx


def _temperature_observations(ctx, s, alpha, n_windows=24, n_modes=6, rel=1e-3):
    """Noise-free features from the temperature effect itself at frequency scale ``s``
    read as tension (the fit's own model): 12-28 °C, both planes, unequal weights."""
    eff = EFFECTS["temperature_tension"]
    out = []
    for w in range(n_windows):
        hour = 0.5 * w
        cond = Conditions(temperature_c=20.0 + 8.0 * math.sin(2 * math.pi * hour / 12))
        probe = WindowFeatures(
            hour * 3600.0,
            tuple(
                ModeObservation(n, a, 1.0, 1.0) for a in ("y", "z") for n in range(1, n_modes + 1)
            ),
            cond,
        )
        obs, _ = stack_features([probe])
        dl, _ = eff.predict(ctx.at_frequency_scale(s), obs, {"alpha_eff_per_k": alpha})
        f = ctx.f0(obs) * math.exp(s) * np.exp(dl)
        r = rel * (1.0 + 0.3 * np.sin(np.arange(f.size) + w))
        ms = tuple(
            ModeObservation(int(n), str(a), float(fi), float(fi * ri), 0.003, 0.001)
            for n, a, fi, ri in zip(obs.n, obs.axis, f, r, strict=True)
        )
        out.append(WindowFeatures(hour * 3600.0, ms, cond))
    return stack_features(out, n_max=ctx.n_max)[0]


def _alpha_mass_reading(ctx, s, alpha):
    """Closed form: the α whose ``ΔT/T`` under the mass reading (T, λ² e^{−4s}) equals
    the tension reading's (T e^{2s}, λ² e^{−6s}) at every temperature:
    ``α_m = α (EA + T_t)/(T_t (1 + λ_t²/12)) · T (1 + λ_m²/12)/(EA + T)``."""
    T, EA, lam2 = ctx.tension_n, ctx.EA_n, ctx.lambda2
    Tt, lt, lm = T * math.exp(2 * s), lam2 * math.exp(-6 * s), lam2 * math.exp(-4 * s)
    return alpha * (EA + Tt) / (Tt * (1 + lt / 12)) * T * (1 + lm / 12) / (EA + T)


@pytest.mark.parametrize("s", [0.02, -0.05])
def test_scale_reading_std_is_the_closed_form_without_sag(s):
    """λ² = 0: the two readings' predictions coincide at α_m exactly (the same ΔT/T at
    every temperature), so (a) the fit returns the α and s it was made from and (b) α's
    systematic std is |α_m − α|/√3 to 1e-6, ≈ 2|s| α/√3 (α ∝ T/(EA + T) through ΔT)."""
    ctx = string_context(8, lambda2=0.0)
    alpha = 8e-6
    fit = fit_class(ctx, _temperature_observations(ctx, s, alpha), ["temperature_tension"])
    a, s_fit = fit.params["alpha_eff_per_k"], float(fit.x[0])
    assert a == pytest.approx(alpha, rel=1e-6)
    assert s_fit == pytest.approx(s, abs=1e-9)
    want = SCALE_READING_FACTOR * abs(_alpha_mass_reading(ctx, s_fit, a) - a)
    got = fit.param_std_systematic["alpha_eff_per_k"]
    assert got == pytest.approx(want, rel=1e-6)
    assert got == pytest.approx(2 * abs(s) * alpha / math.sqrt(3), rel=0.1)


def test_scale_reading_std_with_sag_and_its_zero_at_no_scale():
    """With sag (λ² = 0.035) the closed form's ``1 + λ²/12`` factors hold to within the
    sag term's change on the odd in-plane modes (2e-3 of the difference); (c) at s = 0
    the two readings are one: zero (exactly, for the scale at 0)."""
    ctx = string_context(8, lambda2=0.035)
    alpha = 8e-6
    fit = fit_class(ctx, _temperature_observations(ctx, 0.02, alpha), ["temperature_tension"])
    a, s_fit = fit.params["alpha_eff_per_k"], float(fit.x[0])
    want = SCALE_READING_FACTOR * abs(_alpha_mass_reading(ctx, s_fit, a) - a)
    assert fit.param_std_systematic["alpha_eff_per_k"] == pytest.approx(want, rel=2e-3)
    obs0 = _temperature_observations(ctx, 0.0, alpha)
    fit0 = fit_class(ctx, obs0, ["temperature_tension"])
    assert fit0.params["alpha_eff_per_k"] == pytest.approx(alpha, rel=1e-6)
    assert fit0.param_std_systematic["alpha_eff_per_k"] < 1e-9 * alpha
    prob = _Problem(ctx, [EFFECTS["temperature_tension"]], None)
    x = fit0.x.copy()
    x[0] = 0.0
    assert scale_reading_std(prob, x, obs0, NC) == 0.0


def test_scale_reading_std_moves_nothing_but_the_std(monkeypatch):
    """The systematic std is not in the fit, its evidence or its flags: without it every
    fitted number is the same to the bit, only α's reported std differs."""
    ctx = string_context(8)
    obs = _temperature_observations(ctx, 0.03, 5e-6)
    with_sys = fit_class(ctx, obs, ["temperature_tension"])
    monkeypatch.setattr(fit_module, "scale_reading_std", lambda *a, **k: 0.0)
    without = fit_class(ctx, obs, ["temperature_tension"])
    assert np.array_equal(with_sys.x, without.x)
    assert with_sys.log_evidence == without.log_evidence
    assert (with_sys.at_bound, with_sys.prior_limited) == (without.at_bound, without.prior_limited)
    sys_a = with_sys.param_std_systematic["alpha_eff_per_k"]
    assert sys_a > 3 * without.param_std["alpha_eff_per_k"]
    assert with_sys.param_std["alpha_eff_per_k"] == pytest.approx(
        math.hypot(without.param_std["alpha_eff_per_k"], sys_a), rel=1e-12
    )
