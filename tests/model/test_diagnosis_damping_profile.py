"""The diagnosis's damping likelihood: IDENT's profile through its knots, not a posterior.

Each block brings its profile likelihood of ζ as IDENT summarises it (maximum ``ζ_ml``,
95 % interval, 99 % upper end); :class:`model.diagnosis.fit.DampingProfiles`
interpolates the profile's signed root through those knots, and both the fit and the
held-out gap use it.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from model.diagnosis.features import ModeObservation, WindowFeatures, stack_features
from model.diagnosis.fit import (
    CENSORED_OUTLIER_FRACTION,
    CENSORED_WIDTH_FACTOR,
    DampingProfiles,
    _profile_group_offsets,
)

Z95, Z99 = 1.959964, 2.575829


def _obs(modes):
    ws = [WindowFeatures(start_s=float(i), modes=(m,)) for i, m in enumerate(modes)]
    return stack_features(ws)[0]


def _resolved(ml, lo, u95, u99):
    return ModeObservation(1, "z", 1.5, 0.001, ml, (u95 - lo) / (2 * Z95), u99, ml, u95, lo)


def _censored(ml, u95, u99):
    return ModeObservation(1, "z", 1.5, 0.001, None, None, u99, ml, u95, None)


def test_a_resolved_profile_is_reproduced_at_its_knots_on_either_side():
    # a skewed profile: the upper side 2.5x the lower one (a symmetric Gaussian about
    # ζ_ml with the interval's mean half-width would put its 95 % points elsewhere)
    ml, lo, u95, u99 = 0.003, 0.002, 0.0055, 0.0068
    prof = DampingProfiles.of(_obs([_resolved(ml, lo, u95, u99)]))
    pred = np.array([lo, ml, u95, u99, 0.5 * (ml + u95), ml - 0.5 * (ml - lo)])
    r = np.array([prof.residuals(np.array([p]))[0][0] for p in pred])
    # residual = (observation − prediction)/σ: +1.96 at the lower end, −1.96 at the upper
    expect = [Z95, 0.0, -Z95, -Z99, -0.5 * Z95, 0.5 * Z95]
    assert r == pytest.approx(expect, abs=1e-9)
    # beyond the 99 % end the last segment's slope continues
    r_far = prof.residuals(np.array([u99 + (u99 - u95)]))[0][0]
    assert r_far == pytest.approx(-Z99 - (Z99 - Z95), abs=1e-9)


def test_without_knots_a_resolved_damping_is_gaussian_with_its_std():
    m = ModeObservation(1, "z", 1.5, 0.001, 0.003, 0.0005)
    prof = DampingProfiles.of(_obs([m]))
    r, slope = prof.residuals(np.array([0.004]))
    assert r[0] == pytest.approx(-2.0, rel=1e-12)
    assert slope[0] == pytest.approx(-1.0 / 0.0005, rel=1e-12)


def test_a_profile_flat_towards_zero_is_one_sided():
    ml, u95, u99 = 0.001, 0.003, 0.0038
    prof = DampingProfiles.of(_obs([_censored(ml, u95, u99)]))
    assert prof.censored.all()
    # nothing below the maximum costs anything, however low
    for p in (1e-6, 0.5 * ml, ml):
        r, slope = prof.residuals(np.array([p]))
        assert r[0] == 0.0 and slope[0] == 0.0
    # above it: the upper side, widened, in the outlier mixture
    eps = CENSORED_OUTLIER_FRACTION
    x = Z95 / CENSORED_WIDTH_FACTOR
    r95 = -prof.residuals(np.array([u95]))[0][0]
    assert r95 == pytest.approx(np.sqrt(-2 * np.log((1 - eps) * np.exp(-0.5 * x * x) + eps)))


def test_the_slope_is_the_derivative_of_the_residual():
    obs = _obs([_resolved(0.003, 0.002, 0.0055, 0.0068), _censored(0.001, 0.003, 0.0038)])
    prof = DampingProfiles.of(obs)
    for p in (0.0025, 0.004, 0.006, 0.0075):
        z = np.full(2, p)
        _, s = prof.residuals(z)
        h = 1e-9
        num = (prof.residuals(z + h)[0] - prof.residuals(z - h)[0]) / (2 * h)
        assert s == pytest.approx(num, rel=1e-5, abs=1e-3)


def test_a_poorly_resolved_mode_no_longer_offsets_the_group_from_its_truth():
    """A mode at the resolution limit: each block's profile is Gaussian in ζ about a noisy
    maximum x ~ N(ζ, σ²), σ = 0.6 ζ; it closes below (two-sided) only where x > 1.96 σ.
    Those blocks alone sit well above the truth (selection, ≈ +0.6 ζ here): that was the
    held-out gap's "constant offset" at the low modes (the gap took only resolved blocks).
    The one-sided profiles are made CENSORED_WIDTH_FACTOR times too narrow, as measured
    on IDENT's (the truth above their 95 % end in 10-19 % of them). With every block's
    profile, the censored ones included, the group's maximum-likelihood offset from the
    truth is within 0.1 ζ of zero (its standard error is 0.03 ζ; seeds 0-7: −0.05 … +0.06 ζ)."""
    rng = np.random.default_rng(3)
    zeta, sigma = 0.003, 0.6 * 0.003
    modes = []
    for x in zeta + sigma * rng.standard_normal(400):
        if x - Z95 * sigma > 0:
            modes.append(_resolved(x, x - Z95 * sigma, x + Z95 * sigma, x + Z99 * sigma))
        else:
            ml = max(x, 2e-4)
            w = sigma / CENSORED_WIDTH_FACTOR
            modes.append(_censored(ml, ml + Z95 * w, ml + Z99 * w))
    obs = _obs(modes)
    prof = DampingProfiles.of(obs)
    assert 0.5 < prof.censored.mean() < 0.75  # P(x < 1.96 σ) = 0.62
    pred = np.full(len(modes), zeta)
    groups = np.zeros(len(modes), dtype=int)
    two = ~prof.censored
    off_two, _ = _profile_group_offsets(
        pred[two], DampingProfiles.of(obs, obs.has_damping), groups[two], np.ones(two.sum(), bool)
    )
    off_all, sd_all = _profile_group_offsets(pred, prof, groups, np.ones(len(modes), bool))
    assert off_two[0] > 0.5 * zeta
    assert abs(off_all[0]) < 0.1 * zeta
    assert sd_all[0] < 0.1 * zeta


def _selected_blocks(seed: int, zeta: float, sigma: float) -> list[ModeObservation]:
    """Blocks of one mode at the resolution limit (see the test above)."""
    rng = np.random.default_rng(seed)
    modes = []
    for x in zeta + sigma * rng.standard_normal(400):
        if x - Z95 * sigma > 0:
            modes.append(_resolved(x, x - Z95 * sigma, x + Z95 * sigma, x + Z99 * sigma))
        else:
            ml, w = max(x, 2e-4), sigma / CENSORED_WIDTH_FACTOR
            modes.append(_censored(ml, ml + Z95 * w, ml + Z99 * w))
    return modes


def test_where_reports_the_damping_offset_over_every_block():
    """The *where* breakdown's damping row of a mode is its offset over every block's
    profile: at the truth it is within 0.1 ζ of zero and not significant, while the mean
    of the resolved blocks alone (the row before) stands 0.6 ζ high at z > 10."""
    from model.diagnosis.fit import damping_offsets_by_mode
    from model.diagnosis.where import Residuals, breakdown

    zeta = 0.003
    obs = _obs(_selected_blocks(3, zeta, 0.6 * zeta))
    pred = np.full(len(obs.n), zeta)
    off = damping_offsets_by_mode(obs, pred)
    assert set(off) == {("z", 1)}
    mean, _se, _chi2, n_obs = off[("z", 1)]
    assert abs(mean) < 0.1 * zeta and n_obs == len(obs.n)
    kw = dict(
        obs=obs,
        r_f=np.zeros(len(obs.n)),
        s_f=np.full(len(obs.n), 1e-3),
        r_z=np.where(obs.has_damping, obs.zeta - pred, np.nan),
        s_z=np.where(obs.has_damping, obs.zeta_std, np.nan),
        f_model_hz=obs.f_hz,
        zeta_model=pred,
    )
    row = next(
        r for r in breakdown(Residuals(**kw, damping_offset=off)) if r["quantity"] == "damping"
    )
    old = next(r for r in breakdown(Residuals(**kw)) if r["quantity"] == "damping")
    assert row["residual_pct"] == pytest.approx(100 * mean, rel=1e-12)
    assert not row["significant"]
    assert old["residual_pct"] > 100 * 0.5 * zeta and old["z"] > 10


def test_group_offsets_of_gaussian_observations_are_the_weighted_means():
    rng = np.random.default_rng(5)
    z = 0.003 + 0.0005 * rng.standard_normal(12)
    sd = rng.uniform(3e-4, 8e-4, 12)
    modes = [
        ModeObservation(1, "z", 1.5, 0.001, float(a), float(b)) for a, b in zip(z, sd, strict=True)
    ]
    obs = _obs(modes)
    groups = np.repeat([0, 1, 2], 4)
    pred = np.full(12, 0.0028)
    m, s = _profile_group_offsets(pred, DampingProfiles.of(obs), groups, np.ones(12, bool))
    w = 1 / sd**2
    for g in range(3):
        k = groups == g
        assert m[g] == pytest.approx(np.sum(w[k] * (z[k] - pred[k])) / np.sum(w[k]), rel=1e-8)
        assert s[g] == pytest.approx(1 / np.sqrt(np.sum(w[k])), rel=1e-8)


def test_the_benchmark_maps_every_knot_of_the_profile_back_like_the_pole():
    from model.diagnosis.benchmark import dewarp_features, dewarp_pole

    dt, f = 1.0 / 240.0, 20.0  # ζ of a 20-Hz pole is 4.7 % low through the trapezoidal rule
    ml, lo, u95, u99 = 0.003, 0.002, 0.0045, 0.005
    w = WindowFeatures(start_s=0.0, modes=(_resolved(ml, lo, u95, u99),))
    m = replace(w.modes[0], frequency_hz=f)
    out = dewarp_features(replace(w, modes=(m,)), dt).modes[0]
    for got, raw in (
        (out.damping_ratio, ml),
        (out.damping_ml, ml),
        (out.damping_lower95, lo),
        (out.damping_upper95, u95),
        (out.damping_upper_bound, u99),
    ):
        assert got == pytest.approx(dewarp_pole(f, raw, dt)[1], rel=1e-12)
        assert got / raw == pytest.approx(1.047, abs=0.002)
    # a censored observation keeps no value but its profile is mapped too
    c = replace(_censored(0.001, 0.003, 0.0038), frequency_hz=f)
    oc = dewarp_features(WindowFeatures(start_s=0.0, modes=(c,)), dt).modes[0]
    assert oc.damping_ratio is None and oc.damping_lower95 is None
    assert oc.damping_upper95 == pytest.approx(dewarp_pole(f, 0.003, dt)[1], rel=1e-12)


def test_a_group_offsets_z_is_its_likelihood_ratio_whichever_side_the_prediction_lies():
    """One skewed profile (lower side 20x narrower than the upper, as IDENT's profile on aero
    case 65 of seed 0: ml 0.097 %, lo 0.089 %, u95 0.292 %): the group's offset is the
    maximum minus the prediction and (offset/std)² is its signed root squared — the
    likelihood-ratio statistic — on either side. Before, the std was the slope of the side
    the last Gauss-Newton step left it on (here the narrow one: z² ≈ 760 for a prediction
    at 1.1 of the upper side's 95 % point)."""
    ml, lo, u95, u99 = 0.00097, 0.00089, 0.00292, 0.0036
    prof = DampingProfiles.of(_obs([_resolved(ml, lo, u95, u99)]))
    one = np.ones(1, bool)
    for pred in (0.0021, 0.0009, 0.0040, 0.0005):
        r = prof.residuals(np.array([pred]))[0][0]
        m, s = _profile_group_offsets(np.array([pred]), prof, np.zeros(1, int), one)
        assert m[0] == pytest.approx(ml - pred, abs=1e-9)
        assert (m[0] / s[0]) ** 2 == pytest.approx(r * r, rel=1e-8)
    # prediction at the maximum: no offset, the std is the curvature's (finite)
    m, s = _profile_group_offsets(np.array([ml]), prof, np.zeros(1, int), one)
    assert abs(m[0]) < 1e-9 and 0 < s[0] < np.inf


def test_group_offsets_of_skewed_profiles_minimise_the_profile_cost():
    """Several two-piece profiles in one group: the offset is the minimum of
    ½ Σ r_i(pred + δ)² (checked on a fine grid) and its z² the cost's drop from δ = 0."""
    rng = np.random.default_rng(11)
    modes = []
    for _ in range(5):
        ml = rng.uniform(0.002, 0.004)
        dl, du = rng.uniform(0.0002, 0.002, 2)
        modes.append(_resolved(ml, ml - dl, ml + du, ml + 1.4 * du))
    obs = _obs(modes)
    prof = DampingProfiles.of(obs)
    pred = np.full(5, 0.0015)
    m, s = _profile_group_offsets(pred, prof, np.zeros(5, int), np.ones(5, bool))

    def cost(d):
        r = prof.residuals(pred + d)[0]
        return 0.5 * float(r @ r)

    grid = np.linspace(-0.002, 0.006, 8001)  # 1e-6 apart
    best = grid[np.argmin([cost(d) for d in grid])]
    assert m[0] == pytest.approx(best, abs=1.5e-6)
    assert (m[0] / s[0]) ** 2 == pytest.approx(2 * (cost(0.0) - cost(m[0])), rel=1e-8)


def _gaussian_blocks(rng, n_modes, per_mode, zeta, width_factor, offsets=None):
    """Resolved blocks whose profiles are Gaussian in ζ about a maximum that scatters by
    σ but whose stated width is σ/width_factor[n] (profiles too narrow by that factor)."""
    modes, groups = [], []
    for n in range(1, n_modes + 1):
        sigma = 0.2 * zeta
        for b in range(per_mode):
            g = b // 6  # groups of 6 blocks (a fold)
            x = zeta + (offsets[n - 1][g] if offsets is not None else 0.0)
            x += sigma * rng.standard_normal()
            w = sigma / width_factor[n - 1]
            ends = (x + Z99 * w, x, x + Z95 * w, x - Z95 * w)
            modes.append(ModeObservation(n, "z", 1.5 * n, 0.001, x, w, *ends))
            groups.append(n * 100 + g)
    return modes, np.array(groups)


def test_damping_noise_scale_is_the_profiles_own_scatter_per_mode():
    """Profiles too narrow by 1.6 at mode 2, right at mode 1: the scale is 1.6 and 1.0
    within 0.12 (≈ 2 standard errors of 240 blocks per mode); a constant offset per group
    (an effect, a condition) leaves it unchanged — only the scatter about each group's
    own maximum-likelihood value enters."""
    from model.diagnosis.fit import damping_noise_by_mode

    rng = np.random.default_rng(2)
    modes, groups = _gaussian_blocks(rng, 2, 240, 0.004, [1.0, 1.6])
    wi = [WindowFeatures(start_s=float(i), modes=(m,)) for i, m in enumerate(modes)]
    obs = stack_features(wi)[0]
    tau = damping_noise_by_mode(obs, groups)
    assert tau[1] == pytest.approx(1.0, abs=0.12)
    assert tau[2] == pytest.approx(1.6, abs=0.12)
    shifted = replace(
        obs,
        zeta=obs.zeta + 0.001 * (groups % 100 % 3),
        zeta_ml=obs.zeta_ml + 0.001 * (groups % 100 % 3),
        zeta_lower95=obs.zeta_lower95 + 0.001 * (groups % 100 % 3),
        zeta_upper95=obs.zeta_upper95 + 0.001 * (groups % 100 % 3),
        zeta_upper=obs.zeta_upper + 0.001 * (groups % 100 % 3),
    )
    tau_s = damping_noise_by_mode(shifted, groups)
    assert tau_s[1] == pytest.approx(tau[1], rel=1e-6)
    assert tau_s[2] == pytest.approx(tau[2], rel=1e-6)


def test_damping_noise_scale_without_resolved_blocks_is_empty():
    from model.diagnosis.fit import damping_noise_by_mode

    none_at_all = _obs([ModeObservation(1, "z", 1.5, 0.001, None, None)])
    assert damping_noise_by_mode(none_at_all, np.zeros(1, int)) == {}
    censored = _obs([_censored(0.001, 0.003, 0.0038)] * 3)
    assert damping_noise_by_mode(censored, np.zeros(3, int)) == {}
    # one resolved block per group: no degrees of freedom
    single = _obs([_resolved(0.003, 0.002, 0.004, 0.0045)] * 3)
    assert damping_noise_by_mode(single, np.arange(3)) == {}


def test_the_held_out_gap_of_the_truth_vanishes_with_the_profiles_noise_scale():
    """Group means (groups of 6 blocks) of blocks whose profiles are 1.4x too narrow,
    scored at the truth: without the scale the excess Σ(r̄/σ̄)² − n over the noise is
    (1.4² − 1) n ≈ 0.96 n, > 10 of its null sd √(2n) (n = 400 groups); with the scale
    measured from the blocks' own scatter it is within 3 null sd of 0. A real offset of
    mode 1 (0.5 of a group mean's true std) still stands out with the scale: its gap is
    within 30 % of that offset's RMS over the two modes."""
    from model.diagnosis.fit import HeldOut, damping_noise_by_mode

    zeta = 0.004
    modes, groups = _gaussian_blocks(np.random.default_rng(4), 2, 1200, zeta, [1.4, 1.4])
    obs = _obs(modes)
    tau = damping_noise_by_mode(obs, groups)
    prof = DampingProfiles.of(obs)
    keys = (((groups % 100 * 100 + obs.n) * 2 + 1) * 10).reshape(-1, 1).repeat(3, axis=1)

    def excess(h):
        mean, sd = h._group_means("damping", 0)
        return (np.sum((mean / sd) ** 2) - len(mean)) / np.sqrt(2 * len(mean))

    h_plain, h_scaled = HeldOut(), HeldOut(scale=tau)
    for h in (h_plain, h_scaled):
        h.add_profiles("damping", np.full(len(obs.n), zeta), prof, keys)
    assert excess(h_plain) > 10
    assert abs(excess(h_scaled)) < 3
    sd_mean = 0.2 * zeta / np.sqrt(6)  # the true std of a group mean
    off = 0.5 * sd_mean
    modes2, _ = _gaussian_blocks(
        np.random.default_rng(4), 2, 1200, zeta, [1.4, 1.4], offsets=[[off] * 200, [0.0] * 200]
    )
    h_off = HeldOut(scale=tau)
    h_off.add_profiles("damping", np.full(len(obs.n), zeta), DampingProfiles.of(_obs(modes2)), keys)
    assert h_off.gap("damping") == pytest.approx(100 * off / np.sqrt(2), rel=0.3)


def test_group_offsets_with_a_bound_only_observation_stay_finite():
    """A group with a resolved profile and an observation that brings only a 99 % bound
    (no usable profile, its maximum missing): the offset is finite and the bound, lying
    above the resolved maximum, leaves it at that maximum."""
    bound_only = ModeObservation(1, "z", 1.5, 0.001, None, None, 0.006, None, None, None)
    obs = _obs([_resolved(0.003, 0.002, 0.004, 0.0045), bound_only])
    prof = DampingProfiles.of(obs)
    assert prof.bound_only.tolist() == [False, True]
    m, s = _profile_group_offsets(np.full(2, 0.001), prof, np.zeros(2, int), np.ones(2, bool))
    assert np.isfinite(m[0]) and np.isfinite(s[0])
    assert m[0] == pytest.approx(0.002, abs=1e-9)


def test_group_offset_is_the_global_minimum_of_a_non_convex_profile_cost():
    """Groups of resolved and censored blocks drawn at random (censored ones with narrow
    upper sides: their outlier mixture caps their cost, so a group's cost can have
    several local minima): the offset's cost is within 0.1 nats of the global minimum
    on a dense grid (2e-6 apart in ζ) in every one of 60 groups (:data:`OFFSET_GRID`
    cells: a narrow well between two grid points can be missed by that much; 2 of 600
    random groups, by ≤ 0.07 nats), not whichever root a search from inside the
    bracket meets first (a local search from the bracket's middle, 4a61a30, missed one
    group's by 2.8 nats)."""
    rng = np.random.default_rng(7)
    modes, groups = [], []
    for g in range(60):
        for _ in range(rng.integers(1, 4)):
            ml, w = rng.uniform(0.001, 0.004), rng.uniform(0.0002, 0.001)
            modes.append(_resolved(ml, ml - Z95 * w, ml + Z95 * w, ml + Z99 * w))
            groups.append(g)
        for _ in range(rng.integers(1, 5)):
            ml, w = rng.uniform(0.0002, 0.003), rng.uniform(0.00003, 0.0003)
            modes.append(_censored(ml, ml + Z95 * w, ml + Z99 * w))
            groups.append(g)
    obs = _obs(modes)
    prof = DampingProfiles.of(obs)
    groups = np.array(groups)
    pred = np.zeros(len(groups))
    m, _ = _profile_group_offsets(pred, prof, groups, np.ones(len(groups), bool))
    grid = np.linspace(-0.001, 0.006, 3501)  # 2e-6 apart
    for g in range(60):
        k = groups == g
        sub = DampingProfiles(*(getattr(prof, f)[k] for f in DampingProfiles.__dataclass_fields__))
        c = [float(np.sum(sub.residuals(np.full(k.sum(), d))[0] ** 2)) for d in grid]
        got = float(np.sum(sub.residuals(np.full(k.sum(), m[g]))[0] ** 2))
        assert got <= min(c) + 0.2, g  # Σr² within 0.2 (0.1 nats) of the global minimum
