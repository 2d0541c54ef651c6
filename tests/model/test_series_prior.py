"""The series fitted with a prior of stated uncertainty (``prior_rel_std``).

Closed form of two Gaussians on the series' f0, the compiled score's two priors
against the Python chain rule, coverage on generated ζ = 7.8 % records, the
consumers (calibration excludes ``"series_prior"`` modes, the diagnosis drops
them) and every validation error.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from model.cable import preset
from model.errors import ModelInputError
from model.harmonic_series import series_joint_fit, series_matrix, series_score
from model.identification import Identification, IdentifiedMode, _joint_score, identify_modes
from model.synthetic import synthetic_windows

CABLE = preset("papaloapan-sh7-c12")
N_MODES = np.array([2.0, 3.0, 4.0, 5.0])


def _quadratic(precision: float):
    """A Gaussian 'data' likelihood in the frequencies (r = [f (4), c]) of the given
    scale of precision: ``½ (r − c)ᵀ (precision · A) (r − c)``."""
    A = precision * np.diag([4.0, 3.0, 2.0, 1.0, 5.0])
    c = np.array([2.94, 4.41, 5.87, 7.34, 0.3])

    def score(r):
        d = r - c
        return 0.5 * float(d @ A @ d), A @ d, A

    return score


def _posterior(score, a1_prior, a3_prior=(0.0, 1e-3)):
    """MAP (one Newton step: the score is quadratic) and covariance of (a1, a3, c)."""
    wrapped, _ = series_score(score, N_MODES, a3_prior, a1_prior)
    p = np.array([1.47, 0.0, 0.0])
    _, g, F = wrapped(p)
    p = p - np.linalg.solve(F, g)
    return p, np.linalg.inv(wrapped(p)[2])


@pytest.mark.parametrize("precision", [1e-6, 1.0, 1e6])
@pytest.mark.parametrize("sd_prior", [1e-4, 0.015, 1e3])
def test_posterior_of_f0_is_the_product_of_two_gaussians(precision, sd_prior):
    """With the a1 prior N(m, s²) added to a Gaussian likelihood whose marginal in a1
    (the a3 prior included) is N(â, v), the posterior marginal of a1 is exactly
    N((â/v + m/s²)/(1/v + 1/s²), 1/(1/v + 1/s²)) (Sherman-Morrison on the precision
    matrix), to 1e-9; it tends to the prior's std where the data carry no information
    and to the data's where the prior is wide."""
    score = _quadratic(precision)
    m = 1.49
    p_d, cov_d = _posterior(score, None)
    p_b, cov_b = _posterior(score, (m, sd_prior))
    v, a_hat = cov_d[0, 0], p_d[0]
    v_post = 1.0 / (1.0 / v + 1.0 / sd_prior**2)
    assert cov_b[0, 0] == pytest.approx(v_post, rel=1e-9)
    assert p_b[0] == pytest.approx(v_post * (a_hat / v + m / sd_prior**2), rel=1e-9)
    ratio = math.sqrt(cov_b[0, 0])
    if v > 1e4 * sd_prior**2:  # no information in the data: the prior's
        assert ratio == pytest.approx(sd_prior, rel=1e-3)
        assert p_b[0] == pytest.approx(m, abs=1e-3 * sd_prior)
    if sd_prior**2 > 1e4 * v:  # a wide prior: the data's
        assert ratio == pytest.approx(math.sqrt(v), rel=1e-3)
        assert p_b[0] == pytest.approx(a_hat, abs=1e-3 * math.sqrt(v))


def test_compiled_score_with_two_priors_is_the_chain_rule():
    """The compiled joint score transformed with the a3 and a1 priors gives the NLL,
    gradient and information of the Python wrapper around the untransformed compiled
    score (to 1e-10 relative)."""
    rng = np.random.default_rng(0)
    K, dt, n = 4, 1 / 60.0, 960
    fj = np.arange(40, 140) / 16.0
    ph = np.broadcast_to(np.exp(1j * 2 * np.pi * fj * dt), (K, fj.size))
    xm = (fj - fj.mean()) / (0.5 * np.ptp(fj))
    y = rng.exponential(1.0, fj.size)
    L = np.stack([np.ones(K), np.log(N_MODES / 3.5)], axis=1)
    comp = _joint_score(L, ph, xm, y, 1, n, dt)
    priors = dict(a3_prior=(1e-4, 2e-4), a1_prior=(1.47, 0.015))
    fast, _ = series_score(comp, N_MODES, **priors)
    slow, _ = series_score(lambda r: comp(r), N_MODES, **priors)
    p = np.concatenate([[1.46, 1e-4], np.log([2.0, 1.5, 1.0, 0.8]), [-3.0, 0.1, -2.0, 0.05]])
    a, b = fast(p), slow(p)
    assert a[0] == pytest.approx(b[0], rel=1e-10)
    np.testing.assert_allclose(a[1], b[1], rtol=1e-10, atol=1e-10 * np.abs(b[1]).max())
    np.testing.assert_allclose(a[2], b[2], rtol=1e-10, atol=1e-10 * np.abs(b[2]).max())
    # and the priors' terms are there: without them the NLL is lower by ½ z² each
    bare, _ = series_score(comp, N_MODES)
    z1, z3 = (1.46 - 1.47) / 0.015, (1e-4 - 1e-4) / 2e-4
    assert a[0] - bare(p)[0] == pytest.approx(0.5 * (z1 * z1 + z3 * z3), rel=1e-9)
    assert series_matrix(N_MODES).shape == (4, 2)


def _broad(seeds, nw, rel, zeta=0.078):
    """z-axis modes 2-5 of ζ = 7.8 % records with the bench's prior (1 % common, 0.2 %
    per mode): (truth, mode, prior) rows and the number of cases."""
    rows, cases = [], 0
    for seed in seeds:
        r = synthetic_windows(
            CABLE, n_windows=nw, axes=("y", "z"), damping=zeta, n_modes=8, seed=seed
        )
        tf = r.true_frequencies_hz["z"]
        rng = np.random.default_rng([seed, 20261213])
        prior = tf * (1 + rng.normal(0, 0.01)) * (1 + rng.normal(0, 0.002, tf.size))
        ident = identify_modes(
            r.windows, 60.0, r.axes, f_max_hz=13.0, start_s=r.start_s, prior_hz=prior,
            prior_rel_std=rel,
        )  # fmt: skip
        cases += 4
        rows += [(tf[m.n - 1], m, prior) for m in ident.by_axis("z") if 2 <= m.n <= 5]
    return rows, cases


def test_broad_modes_with_a_prior_std_are_found_with_honest_posterior_stds():
    """ζ = 7.8 %, four 16-s windows, 12 seeds (48 mode-seed cases), the prior's own
    spread (1.02 %) as prior_rel_std: at least 40 % of the cases are found (measured
    48 % with the nested statistic and the detection over both axes; 31 % with the
    nested statistic on one axis; 65 % before, from a null refit left short of its
    optimum: ``_nested_lr``), at least 80 % of them from "series_prior" (measured 22
    of 23) with a data share strictly between 0 and 1 (measured 0.38-0.60), median
    |Δf| at most 30 mHz (measured 11.0; the prior alone is off by 29-73 mHz), and the
    truth within ±2 std in at least 80 % (measured 91 %; the series' modes of one
    record fail together, so 12 records carry a Monte-Carlo noise of ≈ 6 points: 95 %
    on the bench's 20)."""
    rows, cases = _broad(range(12), 4, 0.0102)
    rows = [(f, m) for f, m, _ in rows]
    assert len(rows) >= 0.4 * cases
    sp = [m for _, m in rows if m.frequency_source == "series_prior"]
    assert len(sp) >= 0.8 * len(rows)
    assert all(0.0 < m.frequency_data_share < 1.0 for m in sp)
    assert all(m.frequency_data_share is None for _, m in rows if m not in sp)
    err = np.array([abs(m.frequency_hz - f) for f, m in rows])
    assert np.median(err) <= 0.030
    cover = np.mean([abs(m.frequency_hz - f) <= 2 * m.frequency_std_hz for f, m in rows])
    assert cover >= 0.8


def test_a_tight_prior_std_gives_the_prior_back_with_its_std():
    """prior_rel_std 0.1 % (ten times tighter than the records' own 1 %): f0's
    information is ≥ 90 % the prior's (data share ≤ 0.1) and each mode's std lies
    between the a1 prior's part alone, ``n σ_a1 sqrt(1 − share)``, and the two priors'
    together, ``sqrt(n² σ_a1² + n⁶ σ_a3²)`` with ``σ_a3 = a1 hypot(SERIES_B_SD, B_p)``
    (the data can only narrow it)."""
    from model.harmonic_series import SERIES_B_SD, fit_series

    rows, _ = _broad(range(3, 7), 4, 0.001)
    sp = [(m, p) for _, m, p in rows if m.frequency_source == "series_prior"]
    assert len(sp) >= 4
    for m, prior in sp:
        assert m.frequency_data_share <= 0.1
        # the prior's series over modes 2-5 (the axis's fitted modes: the bench's band)
        fit = fit_series(N_MODES, prior[1:5], np.ones(4))
        s1 = 0.001 * fit.f0
        s3 = fit.f0 * math.hypot(SERIES_B_SD, fit.b)
        assert m.frequency_std_hz >= m.n * s1 * math.sqrt(1 - m.frequency_data_share) * 0.99
        assert m.frequency_std_hz <= math.hypot(m.n * s1, m.n**3 * s3) * 1.01


def test_without_a_prior_std_nothing_is_series_prior():
    """The same broad records without prior_rel_std: no "series_prior" mode, no data
    share (the path is the old one)."""
    rows = [(f, m) for f, m, _ in _broad(range(3, 7), 4, None)[0]]
    assert all(m.frequency_source in ("mode", "series") for _, m in rows)
    assert all(m.frequency_data_share is None for _, m in rows)


def _mode(n, src, share=None, axis="z"):
    return IdentifiedMode(
        n=n, frequency_hz=1.4684 * n, frequency_std_hz=0.01, damping_ratio=0.07,
        damping_std=0.01, axis=axis, resolvable=True, frequency_source=src,
        frequency_data_share=share,
    )  # fmt: skip


def _ident(modes, axes=("z",)):
    return Identification(tuple(modes), "m", np.zeros(3), np.zeros(3), axes, 1, 16.0, 60.0, 1.47)


def test_calibration_excludes_series_prior_modes():
    """Modes whose frequency contains the prior are not fitted (circular): the
    calibration's rows are the own-band ones only, and an axis with only
    "series_prior" modes is refused with the reason."""
    from model.calibration import _measured, calibrate_mass

    modes = [_mode(2, "series_prior", 0.4), _mode(3, "series_prior", 0.4), _mode(5, "mode")]
    n, f, sd, _ = _measured(_ident(modes), "out", None)
    assert n.tolist() == [5] and f.tolist() == [1.4684 * 5] and sd.tolist() == [0.01]
    # a series_prior mode of lower std does not replace the mode's own estimate
    both = [_mode(5, "mode"), _mode(5, "series_prior", 0.4)]
    both[1] = IdentifiedMode(**{**both[1].__dict__, "frequency_std_hz": 0.001})
    n, _, sd, _ = _measured(_ident(both), "out", None)
    assert n.tolist() == [5] and sd.tolist() == [0.01]
    only = _ident([_mode(2, "series_prior", 0.4), _mode(3, "series_prior", 0.4)])
    with pytest.raises(ModelInputError, match="circular") as e:
        _measured(only, "out", None)
    assert e.value.field == "identified"
    with pytest.raises(ModelInputError, match="circular"):
        calibrate_mass(CABLE, only)


def test_diagnosis_drops_series_prior_modes():
    from model.diagnosis.features import features_from_identification

    modes = [_mode(2, "series_prior", 0.4), _mode(3, "series"), _mode(5, "mode")]
    feat = features_from_identification(_ident(modes), 0.0)
    assert [o.n for o in feat.modes] == [5]


def _record():
    r = synthetic_windows(CABLE, n_windows=1, axes=("z",), damping=0.078, seed=1)
    return r, r.true_frequencies_hz["z"]


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"prior_rel_std": 0.01}, "needs prior_hz"),
        ({"prior_hz": "T", "prior_rel_std": 0.0}, r"\(0, 0.2\]"),
        ({"prior_hz": "T", "prior_rel_std": -0.01}, r"\(0, 0.2\]"),
        ({"prior_hz": "T", "prior_rel_std": 0.21}, r"\(0, 0.2\]"),
        ({"prior_hz": "T", "prior_rel_std": math.nan}, r"\(0, 0.2\]"),
        ({"prior_hz": "T", "prior_rel_std": math.inf}, r"\(0, 0.2\]"),
        ({"prior_hz": "T", "prior_rel_std": True}, r"\(0, 0.2\]"),
        ({"prior_hz": "T", "prior_rel_std": "1%"}, r"\(0, 0.2\]"),
    ],
)
def test_prior_rel_std_is_validated(kw, match):
    r, tf = _record()
    kw = {k: (tf if v == "T" else v) for k, v in kw.items()}
    with pytest.raises(ModelInputError, match=match) as e:
        identify_modes(r.windows, 60.0, r.axes, **kw)
    assert e.value.field == "prior_rel_std"


def test_prior_rel_std_at_its_upper_end_is_accepted():
    r, tf = _record()
    identify_modes(r.windows, 60.0, r.axes, prior_hz=tf, prior_rel_std=0.2)


def test_series_fit_with_a_prior_std_needs_the_prior_frequencies():
    f = 1.47 * N_MODES
    with pytest.raises(ModelInputError) as e:
        series_joint_fit(N_MODES, f, f, None, f, (2.0, 8.0), f, 1.0, 0.0625, (0.02,), None, 0.01)
    assert e.value.field == "f_prior"


def _series_prior_fits(monkeypatch, seed, nw=1):
    """The :class:`SeriesJointFit` of each axis fitted with the prior's f0 (``f_prior``
    given) on the bench's ζ = 7.8 % two-axis record ``seed``, with the bench's prior."""
    from model import identification as ident

    fits = []

    def spy(*a, **k):
        sj = series_joint_fit(*a, **k)
        if len(a) > 10 and a[10] is not None:
            fits.append(sj)
        return sj

    monkeypatch.setattr(ident, "series_joint_fit", spy)
    r = synthetic_windows(CABLE, n_windows=nw, axes=("y", "z"), damping=0.078, n_modes=8, seed=seed)
    tf = r.true_frequencies_hz["z"]
    rng = np.random.default_rng([seed, 20261213])
    prior = tf * (1 + rng.normal(0, 0.01)) * (1 + rng.normal(0, 0.002, tf.size))
    identify_modes(
        r.windows, 60.0, r.axes, f_max_hz=13.0, start_s=r.start_s, prior_hz=prior,
        prior_rel_std=0.0102,
    )  # fmt: skip
    return fits


def test_series_prior_detection_statistic_is_nested_and_never_negative(monkeypatch):
    """Seed 2, one window, ζ = 7.8 %: the old statistic (a five-step refit without the
    mode, on the ordinates between its neighbours, against the main fit as it stood)
    was −4.85 for mode 5 of y, −2.81 for mode 7 and −0.92 for mode 1, and 51.8 for
    mode 6 with the null 25 above its own optimum. Now both hypotheses are refitted on
    the same ordinates (:func:`model.harmonic_series._nested_lr`): the null's optimum
    is a point of the alternative, so every statistic is ≥ 0 (to 1e-6), and the refits
    are converged: doubling their steps changes no detection (13.8) and moves no
    statistic by more than 0.5 (measured 0.012 with the converged refits, h/refit;
    1.65 on a statistic of 6.5 with the plain ones, where the likelihood is flat as a
    neighbour's damping trades with the mode's amplitude; the old null's error was up
    to 25 in NLL, 50 in the statistic)."""
    from model import harmonic_series as hs

    fits = _series_prior_fits(monkeypatch, 2)
    assert len(fits) == 2  # both axes too broad for the series alone: refitted with the prior
    lr = np.concatenate([hs.series_ratios(f) for f in fits])
    assert lr.size == 16 and np.all(lr >= -1e-6)
    monkeypatch.setattr(hs, "NESTED_ITER", 2 * hs.NESTED_ITER)
    lr2 = np.concatenate([hs.series_ratios(f) for f in _series_prior_fits(monkeypatch, 2)])
    np.testing.assert_allclose(lr2, lr, atol=0.5)
    assert np.array_equal(lr2 > hs.DETECTION_LR_SERIES, lr > hs.DETECTION_LR_SERIES)


def test_detection_over_axes_sums_the_ratios_of_one_mode_number():
    """``_across_axes``: a "series_prior" candidate below its own threshold (13.8) but
    above the own-axis floor (5.99) gets the sum of its mode number's ratios and the
    χ²₄ threshold (18.47); one above its own threshold, one at or below the floor, a
    mode number on one axis only and the other candidates keep their own."""
    from model.identification import DETECTION_LR_AXIS_OWN, _across_axes, detection_lr_axes

    assert DETECTION_LR_AXIS_OWN == pytest.approx(5.9915, abs=1e-4)
    assert detection_lr_axes(1) == pytest.approx(13.8155, abs=1e-4)
    assert detection_lr_axes(2) == pytest.approx(18.4668, abs=1e-4)
    n = np.array([2, 2, 3, 3, 4, 4, 5, 6, 6])
    joint = np.array([1, 1, 1, 1, 1, 1, 1, 0, 0], dtype=bool)
    lr = np.array([8.0, 12.0, 20.0, 7.0, 5.99, 30.0, 9.0, 8.0, 12.0])
    thr = np.where(joint, 13.8155, 20.0)
    s, t = _across_axes(lr, thr, n, joint)
    np.testing.assert_allclose(s, [20.0, 20.0, 20.0, 27.0, 5.99, 30.0, 9.0, 8.0, 12.0])
    t2 = detection_lr_axes(2)
    np.testing.assert_allclose(t, [t2, t2, 13.8155, t2, 13.8155, 13.8155, 13.8155, 20.0, 20.0])
    assert lr[0] == 8.0 and thr[0] == 13.8155  # the inputs are not changed


def _without(seed, k, planes, nw=4):
    """Mode k's z candidates and the y ones of the bench's ζ = 7.8 % record ``seed``
    generated without mode k in ``planes`` ("out": z only; "in", "out": both), the prior
    (and prior_rel_std) still listing it."""
    from model.synthetic import string_frequencies_hz

    f8 = string_frequencies_hz(CABLE, 8)
    fh = {p: f8[p].copy() for p in ("in", "out")}
    for p in planes:
        fh[p][k - 1] = 1e3  # above the Nyquist frequency: not generated
    r = synthetic_windows(
        CABLE, n_windows=nw, axes=("y", "z"), damping=0.078, n_modes=8, seed=seed,
        frequencies_hz=fh,
    )  # fmt: skip
    rng = np.random.default_rng([seed, 20261213])
    prior = f8["out"] * (1 + rng.normal(0, 0.01)) * (1 + rng.normal(0, 0.002, 8))
    ident = identify_modes(
        r.windows, 60.0, r.axes, f_max_hz=13.0, start_s=r.start_s, prior_hz=prior,
        prior_rel_std=0.0102,
    )  # fmt: skip
    return [m for m in ident.modes if m.n == k]


@pytest.mark.parametrize(("seed", "k"), [(10, 4), (11, 3), (12, 4), (13, 3)])
def test_a_mode_missing_on_one_axis_is_not_reported_there(seed, k):
    """ζ = 7.8 %, mode k not generated on z (out of plane) but on y: not reported on z,
    reported on y, whose own ratio is above the two-axis threshold (18.47), so that
    without the own-axis floor the sum over the axes would report z as well (the plain
    sum reports 21 of 60 such four-window cases on z, 29 with the plain refits).
    Sixteen windows: the converged nested ratios of y from four windows are too close
    to 13.8 to show "present with enough signal" (seeds 10-11: 3.0, 1.6, 14.9, 9.8 for
    the cases the plain refits gave 146-189); from sixteen these cases' y ratios are
    35.0, 60.0, 35.5, 33.9, z's own 0-1.3 (seeds 10-13 × modes 2-5: 13 of 16 reported
    on y, mode 5 the three others, z never, its own ratio at most 2.4). And without
    mode k on either axis nothing is reported (bench/false_detections.py: none in 60
    cases from one and from four windows)."""
    from model.identification import detection_lr_axes

    found = _without(seed, k, ("out",), nw=16)
    assert [m.axis for m in found] == ["y"]
    assert found[0].likelihood_ratio > detection_lr_axes(2) + 5.0
    assert _without(seed, k, ("in", "out"), nw=16) == []
