"""The harmonic-series constraint for overlapping modes (model/harmonic_series.py).

Closed-form checks of the series fit and of the score transform, the error paths,
and the identification of heavily damped records with a prior (ζ = 2 %), whose
frequencies come from the series jointly fitted to the axis's modes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from model.cable import preset
from model.errors import ModelInputError
from model.harmonic_series import (
    DETECTION_LR_SERIES,
    fit_series,
    series_covariance,
    series_frequencies,
    series_matrix,
    series_rejected,
    series_score,
)
from model.identification import DETECTION_LR, identify_modes
from model.synthetic import synthetic_windows

CABLE = preset("papaloapan-sh7-c12")


def test_exact_series_is_recovered_exactly():
    n = np.arange(1, 9)
    f = series_frequencies(n, 1.4684, 2.5e-5)
    fit = fit_series(n, f, np.full(n.size, 0.01))
    assert fit.f0 == pytest.approx(1.4684, rel=1e-12)
    assert fit.b == pytest.approx(2.5e-5, rel=1e-8)
    assert fit.chi2 == pytest.approx(0.0, abs=1e-12)
    assert fit.dof == 6
    np.testing.assert_allclose(fit.frequencies(n), f, rtol=1e-12)
    # without bending: f_n = n f0, B reported as 0 with no variance
    fit0 = fit_series(n, 1.5 * n, np.full(n.size, 0.01), bending=False)
    assert fit0.f0 == pytest.approx(1.5, rel=1e-12) and fit0.b == 0.0 and fit0.b_std == 0.0


def test_series_std_covers_noisy_harmonics():
    """Gaussian noise of known std on exact harmonics: the fitted f0 and every series
    frequency lie within ±2 of their propagated stds in 95 % ± 2.2 % (3 Monte-Carlo
    standard errors at 1000 draws) of the draws; the stds match the closed form."""
    rng = np.random.default_rng(3)
    n = np.arange(2, 8)
    sd = 0.02 * np.sqrt(n)
    truth = series_frequencies(n, 1.47, 1e-4)
    hits_f0, hits_f = [], []
    for _ in range(1000):
        fit = fit_series(n, truth + sd * rng.standard_normal(n.size), sd)
        hits_f0.append(abs(fit.f0 - 1.47) <= 2 * fit.f0_std)
        hits_f.append(np.abs(fit.frequencies(n) - truth) <= 2 * fit.frequency_std(n))
    assert abs(np.mean(hits_f0) - 0.954) < 0.022
    assert np.all(np.abs(np.mean(hits_f, axis=0) - 0.954) < 0.022)
    N = series_matrix(n)
    cov = np.linalg.inv(N.T @ (N / sd[:, None] ** 2))
    np.testing.assert_allclose(fit.cov_a, cov, rtol=1e-10)
    np.testing.assert_allclose(series_covariance(n, cov), N @ cov @ N.T)


def test_series_score_is_the_chain_rule():
    """A quadratic score in the frequencies, wrapped: gradient and Fisher in (a1, a3)
    agree with central differences of the wrapped NLL, and the a3 prior adds its term."""
    n = np.array([2.0, 3.0, 4.0, 5.0])
    A = np.diag([4.0, 3.0, 2.0, 1.0, 5.0])
    c = np.array([2.9, 4.5, 5.8, 7.4, 0.3])

    def score(r):
        d = r - c
        return 0.5 * float(d @ A @ d), A @ d, A

    for prior in (None, (1e-3, 5e-4)):
        wrapped, T = series_score(score, n, prior)
        p = np.array([1.46, 2e-3, 0.1])
        _, g, F = wrapped(p)
        h = 1e-6
        num = [(wrapped(p + h * e)[0] - wrapped(p - h * e)[0]) / (2 * h) for e in np.eye(3)]
        np.testing.assert_allclose(g, num, rtol=1e-6, atol=1e-8)
        assert T.shape == (4, 2)
        extra = np.zeros((3, 3))
        if prior is not None:
            extra[1, 1] = 1 / prior[1] ** 2
        N = series_matrix(n)
        Tf = np.zeros((5, 3))
        Tf[:4, :2], Tf[4, 2] = N, 1.0
        np.testing.assert_allclose(F, Tf.T @ A @ Tf + extra)


def test_series_rejected_by_the_likelihood_ratio():
    # χ²(6) 99.9 % quantile is 22.46: 2ΔNLL of 20 keeps the series, 25 rejects it
    assert not series_rejected(10.0, 0.0, 8)
    assert series_rejected(12.5, 0.0, 8)
    assert DETECTION_LR_SERIES == pytest.approx(13.8155, abs=1e-4)
    assert DETECTION_LR_SERIES < DETECTION_LR


@pytest.mark.parametrize(
    ("n", "f", "s", "kw", "field"),
    [
        ([1, 2], [1.0, 2.0, 3.0], [0.1, 0.1, 0.1], {}, "f_hz"),
        ([1, 2, 3], [1.0, np.nan, 3.0], [0.1, 0.1, 0.1], {}, "std_hz"),
        ([1, 2, 3], [1.0, 2.0, 3.0], [0.1, 0.0, 0.1], {}, "std_hz"),
        ([1, 2.5, 3], [1.0, 2.0, 3.0], [0.1, 0.1, 0.1], {}, "n"),
        ([1, 2, 2], [1.0, 2.0, 2.0], [0.1, 0.1, 0.1], {}, "n"),
        ([2], [2.0], [0.1], {"bending": False}, "n"),
    ],
)
def test_series_fit_refuses_bad_input(n, f, s, kw, field):
    with pytest.raises(ModelInputError) as e:
        fit_series(np.array(n), np.array(f), np.array(s), **kw)
    assert e.value.field == field


def _heavy(seeds, nw=1, zeta=0.02):
    """z-axis modes 2-5 of ζ = 2 % records with a prior 1 % off (common) and 0.2 % (per
    mode), as the bench's: (truth, mode) pairs and the number of cases."""
    rows, cases = [], 0
    for seed in seeds:
        r = synthetic_windows(CABLE, n_windows=nw, axes=("z",), damping=zeta, n_modes=8, seed=seed)
        tf = r.true_frequencies_hz["z"]
        rng = np.random.default_rng([seed, 20261213])
        prior = tf * (1 + rng.normal(0, 0.01)) * (1 + rng.normal(0, 0.002, tf.size))
        ident = identify_modes(
            r.windows, 60.0, r.axes, f_max_hz=13.0, start_s=r.start_s, prior_hz=prior
        )
        cases += 4
        rows += [(tf[m.n - 1], m) for m in ident.by_axis("z") if 2 <= m.n <= 5]
    return rows, cases


def test_heavily_damped_modes_with_a_prior_come_from_the_series_with_honest_stds():
    """ζ = 2 %, one 16-s window, z axis, 16 seeds (64 mode-seed cases): most modes'
    frequencies come from the series fitted jointly (frequency_source "series"), at
    least 60 % of the cases are found (measured 70 %; 69 % in the bench before the
    series, which also ended 30 % of the modes on their bound), and the truth lies
    within ±2 std in at least 80 % of the detected modes. Measured 87 % here (two
    records' f0 2.5 and 3.4 std off: the series' modes fail together, so 16 records
    carry a Monte-Carlo noise of ≈ 5 points), 94 % on seeds 8-23 and 93 % in the
    bench's 20 two-axis records; the limit is 80 %, not 90 %, for that noise."""
    rows, cases = _heavy(range(16))
    assert len(rows) >= 0.6 * cases
    assert sum(m.frequency_source == "series" for _, m in rows) >= 0.5 * len(rows)
    cover = np.mean([abs(m.frequency_hz - f) <= 2 * m.frequency_std_hz for f, m in rows])
    assert cover >= 0.8
    for _, m in rows:
        assert m.frequency_std_hz > 0 and math.isfinite(m.frequency_std_hz)


def test_lightly_damped_records_do_not_take_the_series_path():
    """ζ = 0.5 % with a prior: every mode is its own band's fit (the path is unchanged)."""
    r = synthetic_windows(CABLE, n_windows=1, axes=("y", "z"), n_modes=8, seed=4)
    ident = identify_modes(
        r.windows, 60.0, r.axes, f_max_hz=13.0, prior_hz=r.true_frequencies_hz["z"] * 1.01
    )
    assert ident.modes and all(m.frequency_source == "mode" for m in ident.modes)


def test_diagnosis_and_calibration_do_not_read_series_modes_as_per_mode_measurements():
    from model.calibration import _measured
    from model.diagnosis.features import features_from_identification
    from model.identification import Identification, IdentifiedMode

    def mode(n, src):
        return IdentifiedMode(
            n=n,
            frequency_hz=1.4684 * n,
            frequency_std_hz=0.01,
            damping_ratio=0.02,
            damping_std=0.01,
            axis="z",
            resolvable=True,
            frequency_source=src,
        )

    modes = (mode(2, "series"), mode(3, "series"), mode(4, "series"), mode(5, "mode"))
    ident = Identification(modes, "m", np.zeros(3), np.zeros(3), ("z",), 1, 16.0, 60.0, 1.47)
    feat = features_from_identification(ident, 0.0)
    assert [o.n for o in feat.modes] == [5]
    _, _, sd, _ = _measured(ident, "out", None)
    np.testing.assert_allclose(sd, [0.01 * math.sqrt(3)] * 3 + [0.01])


def _joint_statistics(monkeypatch, prior):
    """Every joint-path detection statistic of the ζ = 2 % two-axis record of seed 2
    (one window), split by path: the free joint fit's (``identification``) and the
    series fit's (``harmonic_series``), both :func:`model.harmonic_series._nested_lr`."""
    from model import harmonic_series as hs
    from model import identification as ident

    got = {"free": [], "series": []}
    nested = hs._nested_lr

    def spy(key):
        def f(*a, **k):
            v = nested(*a, **k)
            got[key].append(v)
            return v

        return f

    monkeypatch.setattr(ident, "_nested_lr", spy("free"))
    monkeypatch.setattr(hs, "_nested_lr", spy("series"))
    # the free fit's statistics are computed only where the series fit does not replace
    # that fit (h/speedL): reported as not replaced, so that they are computed here too
    # (the same numbers: the series fit reads nothing of them)
    series_instead = ident._series_instead

    def not_replaced(*a, **k):
        series_instead(*a, **k)
        return False

    monkeypatch.setattr(ident, "_series_instead", not_replaced)
    r = synthetic_windows(CABLE, n_windows=1, axes=("y", "z"), damping=0.02, n_modes=8, seed=2)
    identify_modes(r.windows, 60.0, r.axes, f_max_hz=13.0, start_s=r.start_s, prior_hz=prior)
    return {k: np.array(v) for k, v in got.items()}


def test_joint_path_statistics_are_nested_and_stable(monkeypatch):
    """ζ = 2 %, one window, the prior without a stated std (the ``"series"`` path) and
    the free joint fit under it: every statistic is the nested ratio (both hypotheses
    refitted on the same ordinates), so ≥ 0 (to 1e-6; the old one, a five-step null
    against the full-band fit, is not nested), and doubling the refits' steps changes
    no detection (20 free, 13.8 series) and moves no statistic below 25 by more than
    0.5 (measured with the converged refits, h/refit: 0.07, 15.64 → 15.57 free, 0
    series; with the plain refits before, 0.53, and the strong modes' statistics were
    not converged in 60 steps, 187.5 → 170.9; now the largest is 64.5 either way)."""
    from model import harmonic_series as hs

    tf = synthetic_windows(
        CABLE, n_windows=1, axes=("y", "z"), damping=0.02, n_modes=8, seed=2
    ).true_frequencies_hz["z"]
    rng = np.random.default_rng([2, 20261213])  # the bench's model prior
    prior = tf * (1 + rng.normal(0, 0.01)) * (1 + rng.normal(0, 0.002, tf.size))
    lr = _joint_statistics(monkeypatch, prior)
    assert lr["free"].size == 16 and lr["series"].size == 16  # 8 modes on each of 2 axes
    monkeypatch.setattr(hs, "NESTED_ITER", 2 * hs.NESTED_ITER)
    lr2 = _joint_statistics(monkeypatch, prior)
    for key, thr in (("free", DETECTION_LR), ("series", DETECTION_LR_SERIES)):
        assert np.all(lr[key] >= -1e-6) and np.all(lr2[key] >= -1e-6), key
        assert np.array_equal(lr2[key] > thr, lr[key] > thr), key
        low = lr[key] < 25.0
        assert low.sum() >= 3, key  # the weak modes, where the detection is decided
        np.testing.assert_allclose(lr2[key][low], lr[key][low], atol=0.5)


def _identify_peer_record(seed, n_windows, zeta):
    """``identify_modes`` on the peer table's record ``seed`` (axes y, z, eight modes) with
    the bench's model prior and its std (``bench/bench_identification.py``'s call)."""
    r = synthetic_windows(
        CABLE, n_windows=n_windows, axes=("y", "z"), damping=zeta, n_modes=8, seed=seed
    )
    rng = np.random.default_rng([seed, 20261213])  # the bench's model prior
    tf = r.true_frequencies_hz["z"]
    prior = tf * (1 + rng.normal(0, 0.01)) * (1 + rng.normal(0, 0.002, tf.size))
    return identify_modes(
        r.windows, 60.0, r.axes, f_max_hz=13.0, start_s=r.start_s, prior_hz=prior,
        prior_rel_std=0.0102,
    )  # fmt: skip


def test_nested_refits_converge_where_the_plain_ones_do_not(monkeypatch):
    """The detection statistic's four refits (``_nested_lr``) on the peer table's
    ζ = 7.8 % record of seed 20, four windows (two axes, the model prior with its std):
    each of its 16 ratios as the answer computes it (``_levenberg_marquardt(refit=True)``;
    only the two kept series fits' since the statistics are computed for the kept fit alone)
    against a reference (the same refit steps, no stop in nats, 400 steps a refit), and
    with the plain LM's steps (``refit=False``: scaled to their largest component's
    limit; the answer's statistic before h/refit). The refits: 90 % within 0.1 of the
    reference, at most two further than 0.5,
    none on the other side of 13.8 from it (measured: 90 % within 0.04, one at 4.5:
    9.18 against 4.66, a second optimum of a flat likelihood, which the reference itself
    reaches or not by rounding-level differences of its path). The plain ones are not
    converged: up to 399 above the reference (401.2 against 2.3), five of the 16 on the
    other side of 13.8 (59-401 against 1.2-6.5; asserted: > 50 and >= 3)."""
    from model import harmonic_series as hs
    from model import identification as ident

    calls = []
    orig = hs._nested_lr

    def grab(*a):
        calls.append(a)
        return orig(*a)

    monkeypatch.setattr(ident, "_nested_lr", grab)
    monkeypatch.setattr(hs, "_nested_lr", grab)
    _identify_peer_record(20, 4, 0.078)
    monkeypatch.setattr(ident, "_nested_lr", orig)
    monkeypatch.setattr(hs, "_nested_lr", orig)
    assert len(calls) == 16
    lm = ident._levenberg_marquardt

    def ratios(refit, iters, stop):
        monkeypatch.setattr(hs, "NESTED_ITER", iters)
        monkeypatch.setattr(
            ident, "_levenberg_marquardt",
            lambda sc, p, li, b, fr, it=60, rf=True: lm(sc, p, li, b, fr, it, refit, stop),
        )  # fmt: skip
        return np.array([orig(*a) for a in calls])

    plain = ratios(False, 60, ident.REFIT_STOP_NATS)
    refit = ratios(True, 60, ident.REFIT_STOP_NATS)
    ref = ratios(True, 400, 0.0)
    thr = DETECTION_LR_SERIES
    d = np.abs(refit - ref)
    assert np.quantile(d, 0.9) <= 0.1 and np.sum(d > 0.5) <= 2
    assert np.array_equal(refit > thr, ref > thr)
    assert np.all(refit >= 0.0) and np.all(ref >= 0.0)
    assert np.max(plain - ref) > 50.0
    assert np.sum((plain > thr) != (ref > thr)) >= 3


def _profile_calls(monkeypatch, seeds, zeta, n_windows):
    """The arguments of every ``_profile_f0`` call of ``identify_modes`` on the peer
    table's records (axes y, z, eight modes, the model prior with its std)."""
    from model import harmonic_series as hs

    calls = []
    orig = hs._profile_f0

    def grab(*a):
        calls.append(a)
        return orig(*a)

    monkeypatch.setattr(hs, "_profile_f0", grab)
    for s in seeds:
        _identify_peer_record(s, n_windows, zeta)
    monkeypatch.setattr(hs, "_profile_f0", orig)
    return calls


def test_f0_profile_std_matches_a_dense_converged_reference(monkeypatch):
    """The f0 profile's std (``_profile_f0``: walks out from the optimum, converged
    warm-started refits, ends read in the signed root) against the long reference
    (``_profile_f0_dense``: 49 points over ±6 Fisher stds and 61 over the range, each
    refit converged in up to 400 steps from its neighbour and from the optimum) on the
    peer records of ζ = 7.8 %, one window, seeds 100-103 (eight calls). Where the
    reference's profile stays within 0.05 of the optimum's NLL (five calls), within 2 %
    of it (measured 0.993-1.011); where it found another basin of the nuisance
    parameters lower still (0.10-0.53 below; a narrow dip the walk does not visit),
    never narrower than it by more than 5 % and at most 15 % wider (measured
    1.009-1.138). The grid before h/profile (a1 ± 1-4 Fisher stds and a 1 % grid, ten
    plain LM steps a point; ``old_profile_f0`` of bench/f0_profile_study.py) fails both:
    0.917 and 0.974 where the reference is clean (its 10-step refits stop above the
    profile, whose crossings are then read too close) and 0.841 where it is not."""
    from model import harmonic_series as hs

    calls = _profile_calls(monkeypatch, range(100, 104), 0.078, 1)
    assert len(calls) == 8
    clean = 0
    for a in calls:
        sd = hs._profile_f0(*a)[3]
        ref, ref_min = hs._profile_f0_dense(*a)
        assert math.isfinite(ref) and math.isfinite(sd)
        if a[2] - ref_min < 0.05:
            clean += 1
            assert abs(sd / ref - 1.0) < 0.02, (sd, ref)
        else:
            assert 0.95 < sd / ref < 1.15, (sd, ref)
    assert clean >= 5
