"""aerodynamic_damping: the censored damping likelihood and the detector on closed-form
features (the end-to-end check on time-domain truth is tests/model/test_diagnosis_benchmark.py).

The features mimic what 16-s windows give: the low modes (where ζ_a ∝ U/f is largest)
only a censored profile (``damping_ml`` and its 95 %/99 % upper ends), the higher modes
a resolved damping with a std of 0.1 pp (REFERENCES §1.7: σ_ζ ≈ sqrt(ζ/(ωT))).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from model.diagnosis.effects import EFFECTS
from model.diagnosis.features import stack_features
from model.diagnosis.fit import (
    CENSORED_OUTLIER_FRACTION,
    CENSORED_WIDTH_FACTOR,
    censored_damping_residuals,
    conditions_at_mean,
    diagnose_features,
)
from tests.model.diag_helpers import closed_form_windows

ZETA_STD = 0.001


def _censor_low_modes(windows, n_censored: int, seed: int):
    """Replace the resolved damping of modes 1..n_censored by a censored profile:
    ``ζ_ml`` = the noisy value clipped at IDENT's floor, ``u95 = ζ_ml + 1.96 σ``,
    ``u99 = ζ_ml + 2.58 σ`` with σ the resolved std (the profile of one block)."""
    rng = np.random.default_rng(seed)
    out = []
    for w in windows:
        modes = []
        for m in w.modes:
            if m.n <= n_censored:
                ml = max(m.damping_ratio + 0.3 * ZETA_STD * rng.standard_normal(), 2e-4)
                m = replace(
                    m,
                    damping_ratio=None,
                    damping_std=None,
                    damping_ml=ml,
                    damping_upper95=ml + 1.959964 * ZETA_STD,
                    damping_upper_bound=ml + 2.575829 * ZETA_STD,
                )
            modes.append(m)
        out.append(replace(w, modes=tuple(modes)))
    return out


def _mixture(r: float) -> float:
    eps = CENSORED_OUTLIER_FRACTION
    return math.sqrt(-2.0 * math.log((1 - eps) * math.exp(-0.5 * r * r) + eps))


def test_censored_residuals_follow_the_profile():
    ctx, ws = closed_form_windows(None, n_windows=2, n_modes=3, zeta_std=ZETA_STD)
    obs, _ = stack_features(_censor_low_modes(ws, 3, seed=1), n_max=ctx.n_max)
    assert obs.has_bound.all()
    ml, u95, u99 = obs.zeta_ml, obs.zeta_upper95, obs.zeta_upper
    # no cost at or below the profile's maximum (here the foot of the line through
    # u95 and u99): the record cannot tell lower damping
    assert np.all(censored_damping_residuals(ml * (1 - 1e-9), obs) == 0.0)
    assert np.all(censored_damping_residuals(0.5 * ml, obs) == 0.0)
    # the profile's 95 % and 99 % points, widened by the measured factor
    r95 = censored_damping_residuals(u95, obs)
    r99 = censored_damping_residuals(u99, obs)
    assert r95 == pytest.approx(np.full(len(r95), _mixture(1.959964 / CENSORED_WIDTH_FACTOR)))
    assert r99 == pytest.approx(np.full(len(r99), _mixture(2.575829 / CENSORED_WIDTH_FACTOR)))
    # monotone, and one outlying observation costs at most -ln ε
    r_far = censored_damping_residuals(u99 + 1.0, obs)
    assert np.all(r99 < r_far)
    assert np.all(0.5 * r_far**2 <= -math.log(CENSORED_OUTLIER_FRACTION) + 1e-9)


def test_censored_residuals_without_a_profile_start_at_the_bound():
    ctx, ws = closed_form_windows(None, n_windows=2, n_modes=2, zeta_std=ZETA_STD)
    ws = _censor_low_modes(ws, 2, seed=2)
    ws = [
        replace(w, modes=tuple(replace(m, damping_ml=None, damping_upper95=None) for m in w.modes))
        for w in ws
    ]
    obs, _ = stack_features(ws, n_max=ctx.n_max)
    ub = obs.zeta_upper
    assert np.all(censored_damping_residuals(ub, obs) == 0.0)
    r = censored_damping_residuals(1.25 * ub, obs)  # one BOUND_SOFTNESS above
    assert r == pytest.approx(np.full(len(r), _mixture(1.0)))


def _add_damping(ws, dz):
    """Add ``dz`` (in the order of :func:`stack_features`) to the windows' damping."""
    it = iter(dz)
    return [
        replace(
            w, modes=tuple(replace(m, damping_ratio=m.damping_ratio + next(it)) for m in w.modes)
        )
        for w in ws
    ]


def _diagnose(effect, params, *, seed, extra_zeta_low=0.0, still_air_cd=0.0):
    ctx, ws = closed_form_windows(
        effect, params, n_windows=40, n_modes=8, seed=seed, zeta_std=ZETA_STD
    )
    if still_air_cd:
        # the aerodynamic damping of the mean wind in every window: a damping excess of
        # aero's shape (∝ 1/f, along/across) that does not follow the wind speed
        obs, _ = stack_features(ws, n_max=ctx.n_max)
        _, dz = EFFECTS["aerodynamic_damping"].predict(
            ctx, conditions_at_mean(obs, ("wind_speed_ms",)), {"C_D": still_air_cd}
        )
        ws = _add_damping(ws, dz)
    if extra_zeta_low:
        # wind-independent damping ∝ 1/f (e.g. a soft dashpot's low modes): not aero
        f1 = ctx.f0_out[0]
        ws = [
            replace(
                w,
                modes=tuple(
                    replace(m, damping_ratio=m.damping_ratio + extra_zeta_low * f1 / m.frequency_hz)
                    for m in w.modes
                ),
            )
            for w in ws
        ]
    ws = _censor_low_modes(ws, 3, seed=seed)
    return diagnose_features(ctx, ws, n_folds=4, try_pairs=False)


@pytest.mark.parametrize("seed", [11, 12])
def test_aero_named_from_censored_low_modes_and_resolved_high_modes(seed):
    ans = _diagnose("aerodynamic_damping", {"C_D": 1.5}, seed=seed)
    assert ans["verdict"]["effect"] == "aerodynamic_damping"
    row = next(r for r in ans["effects"] if r["effect"] == "aerodynamic_damping")
    # C_D std ≈ 0.2 with these 40 windows: within 2.5 of them
    assert row["parameter_std"]["C_D"] < 0.3
    assert row["parameters"]["C_D"] == pytest.approx(1.5, abs=0.5)
    assert row["evidence"] >= 3.0


@pytest.mark.parametrize("seed", [11, 12])
def test_aero_not_named_without_wind_dependence(seed):
    # none, and a damping excess ∝ 1/f that does not follow the wind speed
    for extra in (0.0, 0.002):
        ans = _diagnose(None, None, seed=seed, extra_zeta_low=extra)
        assert ans["verdict"]["effect"] != "aerodynamic_damping"
        row = next(r for r in ans["effects"] if r["effect"] == "aerodynamic_damping")
        assert row["evidence"] < 3.0


def test_aero_damping_scales_with_wind_speed_and_inverse_frequency():
    ctx, ws = closed_form_windows(None, n_windows=6, n_modes=4)
    obs, _ = stack_features(ws, n_max=ctx.n_max)
    _, z = EFFECTS["aerodynamic_damping"].predict(ctx, obs, {"C_D": 1.0})
    f = ctx.f0(obs)
    # ζ_a f / U depends only on the direction and plane: constant per (window, plane)
    k = z * f / obs.wind_ms
    for w in range(obs.n_windows):
        for plane in (False, True):
            sel = (obs.window == w) & (obs.plane_out == plane)
            assert np.ptp(k[sel]) < 1e-12 * np.max(k[sel])


def test_aero_not_named_for_a_damping_excess_that_ignores_the_wind():
    # aero's own shape at the mean wind speed, C_D = 3.5 (an excess over the inherent
    # bound, like a damper's): aero fits it too (evidence > 3), but not better than its
    # twin at the mean wind, so it is flagged and not named (C_D = 3 until h/zbias, with
    # the censored profiles taken 1.5 times as wide: at CENSORED_WIDTH_FACTOR 1 that
    # excess gives evidence 2.5, below support, and would test nothing; 3.5: 4.7)
    ans = _diagnose(None, None, seed=11, still_air_cd=3.5)
    row = next(r for r in ans["effects"] if r["effect"] == "aerodynamic_damping")
    assert row["evidence"] > 3.0
    assert row["condition_evidence"] < 3.0
    assert "not_following_wind_speed_ms" in row["flags"]
    assert ans["verdict"]["effect"] != "aerodynamic_damping"


def test_conditions_at_mean_keeps_missing_and_other_conditions():
    ctx, ws = closed_form_windows(None, n_windows=5, n_modes=2)
    ws[2] = replace(ws[2], conditions=replace(ws[2].conditions, wind_speed_ms=math.nan))
    obs, _ = stack_features(ws, n_max=ctx.n_max)
    flat = conditions_at_mean(obs, ("wind_speed_ms",))
    logged = [w.conditions.wind_speed_ms for i, w in enumerate(ws) if i != 2]
    ok = np.isfinite(obs.wind_ms)
    assert np.all(np.isnan(flat.wind_ms[~ok]))
    assert flat.wind_ms[ok] == pytest.approx(np.full(ok.sum(), np.mean(logged)), rel=1e-12)
    assert np.array_equal(flat.temperature_c, obs.temperature_c)
    assert np.array_equal(flat.zeta, obs.zeta, equal_nan=True)
