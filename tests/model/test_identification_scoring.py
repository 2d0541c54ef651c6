"""The compiled Fisher-scoring loop against the batched (numpy-summed) likelihoods.

Bands of two window groups of different lengths (16 s and 20 s: padded to the
wider band inside the loop), modes 3-5 of the seed's cable. At the loop's
result the batched scores (:func:`_score_whittle`, :func:`_score_exact`,
:func:`_score_background`) must give the NLL and information the loop
returned, and one more scoring step must be below 5 % of each std (the loop
stops at 2 %). The background-only fit (the detection's null model) holds f, ζ
and A fixed, so its convergence test looks at the background's own parameters;
it used to stop after one step, which inflated the detection statistic to
1e7-1e10 on strong peaks. It must end within 0.05 of its limiting NLL.
"""

from __future__ import annotations

import numpy as np
import pytest

from model.cable import preset
from model.identification import (
    _build_bands,
    _fisher_scoring,
    _grid_start,
    _groups,
    _inverse,
    _masked_median,
    _score_background,
    _score_exact,
    _score_whittle,
)
from model.synthetic import synthetic_windows

CABLE = preset("papaloapan-sh7-c12")
DT = 1.0 / 60.0


def _setup():
    a = synthetic_windows(CABLE, n_windows=2, axes=("z",), seed=3, contiguous=False)
    b = synthetic_windows(CABLE, n_windows=1, axes=("z",), seed=4, duration_s=20.0)
    groups = _groups(a.windows + b.windows, DT)
    fc = np.asarray(a.true_frequencies_hz["z"][2:5])
    c = fc.size
    bands = _build_bands(groups, np.zeros(c, dtype=int), fc, np.full(c, 0.6), DT)
    assert len(bands.n) == 2 and bands.m[0].shape[1] != bands.m[1].shape[1]
    bin0 = 1.0 / (groups[0].n * DT)
    th = _grid_start(bands, fc, _masked_median(bands.y[0], bands.m[0]), DT, bin0)
    return th, bands, np.full(c, bin0)


@pytest.mark.parametrize(
    ("kind", "score", "iterations", "tol"),
    [
        ("whittle", _score_whittle, 30, 0.02),
        ("exact", _score_exact, 30, 0.02),
        ("background", _score_background, 10, 0.02),
    ],
)
def test_compiled_loop_converges_to_the_batched_likelihood(kind, score, iterations, tol):
    th0, bands, bins = _setup()
    free = np.ones(th0.shape, dtype=bool)
    if kind == "background":
        th0[:, 2] = -60.0
        free[:, :3] = False
    th, nll, F = _fisher_scoring(th0, bands, DT, bins, free, iterations, kind, tol)
    nll_b, g_b, F_b = score(th, bands, DT, free)
    np.testing.assert_allclose(nll, nll_b, rtol=1e-10)
    np.testing.assert_allclose(F, F_b, rtol=1e-8, atol=1e-12 * np.abs(F_b).max())
    assert np.all(th[~free] == th0[~free])
    Fi = _inverse(F_b)
    step = np.einsum("cij,cj->ci", Fi, g_b)
    sd = np.sqrt(np.einsum("cii->ci", Fi))
    if kind == "background":
        # the null misfits a peak, so scoring converges linearly in the slope; what
        # detection needs is its NLL: within 0.05 of the limit (the statistic to 0.1)
        nll_lim = _fisher_scoring(th0, bands, DT, bins, free, 200, kind, 1e-6)[1]
        assert np.all(nll - nll_lim < 0.05)
        assert np.all(nll - nll_lim > -1e-9)
    else:
        # the loop's convergence test looks at the mode's f, ζ, A. Where the mode's own
        # tails and mass line fill the band (true accelerations since 77ec65a: in these
        # three bands the background's log-level std is 5-12), the likelihood is far
        # from quadratic along the background: the second candidate's Fisher step and
        # its quarter both raised the NLL, and with one quartering the loop stopped ζ
        # and A 0.17 and 0.09 std short. Up to three quarterings (1/4, 1/16, 1/64) and
        # convergence on full steps only leave one more step below 5 % of each std
        assert np.all(np.abs(step[:, :3]) < 0.05 * sd[:, :3])
    assert np.all(nll_b < score(th0, bands, DT, free)[0])


def test_detection_statistic_is_a_likelihood_ratio_of_converged_fits():
    """On one 16-s window with modes 1-4 only, the statistic of the absent modes
    5-8 stays near its null (χ² of a few degrees of freedom: below the threshold
    in ≥ 97 % of 40 places), and that of strong modes is of the order of the
    band's ordinates (tens to hundreds), not the 1e7 of an unconverged null."""
    import model.identification as ident

    null, real = [], []
    for seed in range(5):
        r = synthetic_windows(CABLE, n_windows=1, axes=("y", "z"), n_modes=4, seed=seed)
        saved = ident.DETECTION_LR
        try:
            ident.DETECTION_LR = -1e12  # report every candidate with its statistic
            out = ident.identify_modes(r.windows, 60.0, r.axes, start_s=r.start_s, f_max_hz=13.0)
        finally:
            ident.DETECTION_LR = saved
        for m in out.modes:
            (real if m.n <= 4 else null).append(m.likelihood_ratio)
    null, real = np.array(null), np.array(real)
    assert null.size >= 30 and real.size >= 30
    assert np.mean(null > ident.DETECTION_LR) <= 0.03
    assert np.median(null) < 3.0
    assert np.median(real) > ident.DETECTION_LR
    assert real.max() < 1e5


def _timing_record_stages():
    """The Whittle and background-only stages' inputs of one 16-s three-axis window (the
    bench's timing record), captured from identify_modes."""
    import model.identification as ident

    cap = {}
    orig = ident._fisher_scoring

    def spy(th, bands, dt, bins, free, iterations, score="whittle", tol=0.02, stacked=None):
        cap.setdefault(score, (th.copy(), bands, bins.copy(), free.copy(), iterations, stacked))
        return orig(th, bands, dt, bins, free, iterations, score, tol, stacked)

    r = synthetic_windows(CABLE, n_windows=1, axes=("x", "y", "z"), seed=1)
    ident._fisher_scoring = spy
    try:
        ident.identify_modes(r.windows, 60.0, r.axes, start_s=r.start_s)
    finally:
        ident._fisher_scoring = orig
    return cap


def test_background_only_fit_converges_within_its_cap():
    """The detection's null (log-linear background, no mode) takes Newton steps on its
    observed information (the NLL is convex in the background's level and slope); on the
    timing record every candidate converges within the cap of 10 steps (measured: 1-4
    steps, 177 evaluations for 48 candidates), to within 0.01 of the limiting NLL. With
    scoring on the expected information (``observed=False``, before h/speedC) 13 of the
    48 stopped at the cap."""
    th0, bands, bins, free, it, st = _timing_record_stages()["background"]
    c = th0.shape[0]
    stats = np.zeros((c, 3), dtype=np.int64)
    _, nll, _ = _fisher_scoring(
        th0, bands, DT, bins, free, it, "background", stacked=st, stats=stats
    )
    assert it == 10 and np.all(stats[:, 2] == 0) and np.all(stats[:, 1] < it)
    nll_lim = _fisher_scoring(th0, bands, DT, bins, free, 200, "background", 1e-8, st)[1]
    assert np.all(np.abs(nll - nll_lim) < 0.01)
    old = np.zeros((c, 3), dtype=np.int64)
    _fisher_scoring(
        th0, bands, DT, bins, free, it, "background", stacked=st, stats=old, observed=False
    )
    assert old[:, 2].sum() >= 5  # the test fails for the loop it replaced


def test_whittle_nll_first_trials_keep_the_path():
    """The Whittle stage evaluates the trials that the last accepted step's quarterings
    predict to be rejected for their NLL alone first (``nll_first``, h/speedF): on the
    timing record the parameters, NLLs and informations are bit for bit those of the
    loop without it, the steps and cap hits the same, and fewer full evaluations are
    made (measured: 849 → 562 full plus 328 NLL-only). The NLL-only evaluation equals
    the full one's NLL to rounding at the loop's start and end points."""
    from model.identification import _candidate_nll, _candidate_score, _exact_work

    th0, bands, bins, free, it, st = _timing_record_stages()["whittle"]
    c = th0.shape[0]
    runs = []
    for nll_first in (False, True):
        s = np.zeros((c, 4), dtype=np.int64)
        out = _fisher_scoring(
            th0, bands, DT, bins, free, it, stacked=st, stats=s, nll_first=nll_first
        )
        runs.append((out, s))
    (a, sa), (b, sb) = runs
    for u, v in zip(a, b, strict=True):
        assert np.array_equal(u, v)
    assert np.array_equal(sa[:, 1:3], sb[:, 1:3]) and np.all(sa[:, 3] == 0)
    assert sb[:, 3].sum() > 0 and sb[:, 0].sum() < sa[:, 0].sum()
    # every trial point is evaluated once, fully, or first for its NLL (and again if accepted)
    assert sb[:, 0].sum() + sb[:, 3].sum() >= sa[:, 0].sum()
    ph, x, y, m, ph_e, x_e, Y, lo, hi, n, count = st
    wk, ea, eb, ec = _exact_work(1, 1), np.zeros(1), np.zeros((1, 5)), np.zeros((1, 5, 5))
    for pts in (th0, a[0]):
        for i in range(c):
            t = np.ascontiguousarray(pts[i : i + 1])
            full = _candidate_score(
                0, t, i, np.ones(5), ph, x, y, m, ph_e, x_e, Y, lo, hi, n, count, DT, wk,
                ea, eb, ec, np.zeros(5), np.zeros((5, 5)),
            )  # fmt: skip
            alone = _candidate_nll(t, i, ph, x, y, m, lo, hi, n, count, DT)
            assert abs(alone - full) <= 1e-12 * max(1.0, abs(full))


@pytest.mark.parametrize("kind", [0, 1, 2, 3])
def test_candidate_score_is_the_sum_over_groups_with_fixed_rows(kind):
    """The scoring loop's evaluation (:func:`_candidate_score` and the per-likelihood
    forms it calls, h/speedI) is each group's term (:func:`_whittle_one`,
    :func:`_background_one`, :func:`_exact_one` on the group's cut band) times its window
    count, summed over the groups in order, with identity rows for the fixed parameters;
    with one group the terms go straight into g and F (``0 + M x = M x``). The NLL, the
    gradient and information to 1e-14 of the sum below, for two groups
    (windows 2 and 1, bands of different widths) and for each group alone."""
    from model.identification import (
        _background_one,
        _candidate_score,
        _exact_one,
        _exact_work,
        _stacked,
        _whittle_one,
    )

    th0, bands, _ = _setup()
    st = _stacked(bands, True)
    ph, x, y, m, ph_e, x_e, Y, lo, hi, n, count = st
    wk = _exact_work(m.shape[2], Y.shape[3])
    c = th0.shape[0]
    fixed = np.ones((c, 5))
    fixed[0, 1] = 0.0  # ζ fixed for the first candidate, the mode for the second
    fixed[1, :3] = 0.0
    for groups in ([0, 1], [0], [1]):
        sel = np.array(groups)
        sub = (*(a[sel] for a in (ph, x, y, m, ph_e, x_e, Y, lo, hi)), n[sel], count[sel])
        for i in range(c):
            t = np.ascontiguousarray(th0[i : i + 1])
            g, F = np.full(5, np.nan), np.full((5, 5), np.nan)
            got = _candidate_score(
                kind, t, i, fixed[i], *sub, DT, wk, np.zeros(1), np.zeros((1, 5)),
                np.zeros((1, 5, 5)), g, F,
            )  # fmt: skip
            nll, g_ref, F_ref = 0.0, np.zeros(5), np.zeros((5, 5))
            for gi in sel:
                j0, j1 = lo[gi, i], hi[gi, i]
                b, cc = np.zeros(5), np.zeros((5, 5))
                if kind == 0:
                    a = _whittle_one(
                        t[0], ph[gi, i, j0:j1], x[gi, i, j0:j1], y[gi, i, j0:j1],
                        m[gi, i, j0:j1], n[gi], DT, b, cc,
                    )  # fmt: skip
                elif kind == 2:
                    a = _exact_one(
                        t[0], ph_e[gi, i, j0 : j1 + 2].copy(), x_e[gi, i, j0 : j1 + 2].copy(),
                        m[gi, i, j0:j1].copy(), Y[gi, i, j0:j1].copy(), n[gi], DT, wk, b, cc,
                    )  # fmt: skip
                else:
                    a = _background_one(
                        t[0], x[gi, i, j0:j1], y[gi, i, j0:j1], m[gi, i, j0:j1], b, cc, kind == 3
                    )
                nll += count[gi] * a
                g_ref += count[gi] * b
                F_ref += count[gi] * cc
            fr = fixed[i]
            g_ref *= fr
            F_ref *= np.outer(fr, fr)
            F_ref[np.diag_indices(5)] += 1.0 - fr
            # the compiled sums may fuse a multiply-add (1 ulp seen in g and F with two
            # groups) and, since h/speedK, the Whittle kernel's ordinate loop is vectorised
            # (its sums reassociated by lane: 1 ulp seen in the NLL against the kernel
            # compiled alone; and the result depends on the process's earlier allocations:
            # h/speedL saw 7.2e-14 in the exact kind's g after the other
            # test_identification*.py files, 0 with this file alone)
            # (so all three to 1e-12 of their scale: a wrong row or group is O(1) off)
            assert abs(got - nll) <= 1e-12 * abs(nll)
            assert np.max(np.abs(g - g_ref)) <= 1e-12 * np.max(np.abs(g_ref))
            assert np.max(np.abs(F - F_ref)) <= 1e-12 * np.max(np.abs(F_ref))


def _whittle_numpy(th, f_grid, x, y, m, n):
    """The Whittle NLL, gradient and expected information of one band in plain numpy:
    ``E = A K + exp(b0 + b1 x)`` with K from :func:`expected_periodogram`, its
    derivatives in f and log ζ by central differences; also the sum of the gradient's
    terms' moduli (its scale where the terms cancel, at an optimum)."""
    from model.identification import expected_periodogram

    f, u, la, b0, b1 = th

    def K(f_, u_):
        return expected_periodogram(f_grid, f_, np.exp(u_), n, DT)

    hf, hu = 1e-6 * f, 1e-5
    K0 = K(f, u)
    dKf = (K(f + hf, u) - K(f - hf, u)) / (2 * hf)
    dKu = (K(f, u + hu) - K(f, u - hu)) / (2 * hu)
    A, bg = np.exp(la), np.exp(b0 + b1 * x)
    E = A * K0 + bg
    dE = np.array([A * dKf, A * dKu, A * K0, bg, bg * x])
    nll = np.sum(m * (np.log(E) + y / E))
    r = m * (1.0 / E - y / E**2)
    g = dE @ r
    F = (dE * (m / E**2)) @ dE.T
    return nll, g, F, E, np.abs(dE) @ np.abs(r)


def test_whittle_kernel_against_its_numpy_form():
    """The Whittle evaluation of the scoring loop (:func:`_whittle_at`, the kernel in real
    arithmetic in one branch-free, vectorised loop over the ordinates, h/speedK) against
    the plain numpy form (:func:`expected_periodogram`, derivatives by central
    differences): on the timing record's 48 bands at the stage's start and end points,
    also with fractional weights and with a product of E below 1e-300 (the logs then
    summed), the NLL to 1e-11 relative (measured 3e-12: the numpy form's ordinates from
    the phases' angles), the gradient to 1e-6 of the sum of its terms' moduli (each
    entry; at the end points the terms cancel; measured 3.8e-7) and the information to 1e-5
    of its largest entry (measured 2.1e-6): the differences' truncation (the kernel before
    h/speedK the same at the start points).
    The NLL-only form (:func:`_whittle_nll`) equals the full one's NLL to 1e-12 (measured
    1.3e-13: the two vectorised loops sum in different orders)."""
    from model.identification import _whittle_nll, _whittle_one

    th0, bands, bins, free, it, st = _timing_record_stages()["whittle"]
    ph, x, y, m, _, _, _, lo, hi, n, _ = st
    th1 = _fisher_scoring(th0, bands, DT, bins, free, it, stacked=st)[0]
    nn = int(n[0])
    worst = np.zeros(4)
    for pts in (th0, th1):
        for i in range(th0.shape[0]):
            j0, j1 = lo[0, i], hi[0, i]
            band = [np.ascontiguousarray(a[0, i, j0:j1]) for a in (ph, x, y, m)]
            f_grid = np.angle(band[0]) / (2 * np.pi * DT)
            cases = [(pts[i], band[3])]
            half = band[3].copy()
            half[::3] *= 0.5  # weights neither 0 nor 1
            low = pts[i].copy()
            low[2:4] -= 40.0  # E ≈ e^-40 per ordinate: the product underflows
            cases += [(pts[i], half), (low, band[3])]
            for k, (t, w) in enumerate(cases):
                g, F = np.zeros(5), np.zeros((5, 5))
                nll = _whittle_one(t, band[0], band[1], band[2], w, nn, DT, g, F)
                nll_r, g_r, F_r, E, g_abs = _whittle_numpy(t, f_grid, band[1], band[2], w, nn)
                if k == 2:
                    assert np.prod(E[w == 1.0]) < 1e-300
                worst[0] = max(worst[0], abs(nll - nll_r) / abs(nll_r))
                worst[1] = max(worst[1], np.max(np.abs(g - g_r) / g_abs))
                worst[2] = max(worst[2], np.max(np.abs(F - F_r)) / np.max(np.abs(F_r)))
                alone = _whittle_nll(t, band[0], band[1], band[2], w, nn, DT)
                worst[3] = max(worst[3], abs(alone - nll) / abs(nll))
    assert worst[0] <= 1e-11 and worst[3] <= 1e-12
    assert worst[1] <= 1e-6 and worst[2] <= 1e-5
