"""Identification: closed forms, Monte-Carlo accuracy against the physical floor, honesty, errors.

The Monte-Carlo tests follow issue 3: generated records (60 Hz, 16 s windows,
SNR 20 dB, ζ = 0.5 %, sensor at 2 m), 20 seeds, modes 2-5, 1 / 4 / 36
contiguous windows (their start times are passed, so the windows are one
record). The floor is σ_f = sqrt(ζ f / (2π T)) (REFERENCES §1.7).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from model.cable import preset
from model.errors import ModelInputError
from model.identification import (
    _modal_weight,
    band_covariance,
    check_window,
    expected_periodogram,
    frequency_floor_hz,
    identify_modes,
)
from model.synthetic import synthetic_windows

CABLE = preset("papaloapan-sh7-c12")
SEEDS = range(20)
ZETA = 0.005


def _sdof_autocov(n, dt, f, z):
    """Modal acceleration autocovariance, white part at lag 0, ×4ζ/ω (docs/identification.md,
    "The acceleration kernel")."""
    w = 2 * math.pi * f
    a, b = z * w, w * math.sqrt(1 - z * z)
    t = np.arange(n) * dt
    g = z * (3 - 4 * z * z) / math.sqrt(1 - z * z)
    r = np.exp(-a * t) * ((1 - 4 * z * z) * np.cos(b * t) - g * np.sin(b * t))
    r[0] += 4 * z / w / dt  # the white part: band-limited white noise at the force's level
    return r


@pytest.mark.parametrize("z", [0.002, 0.02, 0.1, 0.3])
def test_modal_kernel_is_the_white_force_acceleration_spectrum_less_its_white_part(z):
    """ω⁴|H(ω)|² − 1 = (ω_n/4ζ) S_R(ω): S_R the Fourier transform of R(τ) = Re(α e^{λ|τ|}),
    ``∫ R e^{−iωτ} dτ = Re(α (−2λ)/(ω² + λ²))`` (docs/identification.md, "The acceleration
    kernel"); dα/dζ exact."""
    w0 = 2 * math.pi * 1.3
    lam = w0 * (-z + 1j * math.sqrt(1 - z * z))
    w = np.linspace(0.02, 4.0, 400) * w0
    accel = w**4 / ((w0**2 - w**2) ** 2 + (2 * z * w0 * w) ** 2)
    alpha, dalpha = _modal_weight(z)
    s_r = np.real(alpha * (-2 * lam) / (w**2 + lam**2))
    assert accel - 1 == pytest.approx(w0 / (4 * z) * s_r, rel=1e-9, abs=1e-12)
    h = 1e-6 * z
    fd = (_modal_weight(z + h)[0] - _modal_weight(z - h)[0]) / (2 * h)
    assert abs(dalpha - fd) < 1e-7 * abs(dalpha)


def test_expected_periodogram_is_non_negative_and_its_white_part_flat():
    """ω⁴|H|² → 0 below the resonance: K_N ≥ 0 over the whole baseband up to ζ = 0.3 (the
    white part ``4ζ/ω_n`` keeps it so), and ``K_N − 4ζ/ω_n`` reaches below 0 at low f (for
    modes well below Nyquist and broad enough that the record's leakage does not fill it)."""
    n, dt = 960, 1 / 60
    fg = np.arange(1, n // 2) / (n * dt)
    for f in (0.5, 4.4, 25.0):
        for z in (2e-4, 0.005, 0.02, 0.1, 0.3):
            k = expected_periodogram(fg, f, z, n, dt)
            assert np.all(k >= 0)
            if f < 10 and z >= 0.005:
                assert np.min(k - 4 * z / (2 * math.pi * f)) < -1e-4 * np.max(k)


def test_expected_periodogram_is_the_triangle_weighted_sum():
    """Closed form = Δt Σ_{|k|<N} (1 − |k|/N) R(kΔt) e^{−iωkΔt} summed directly."""
    n, dt, f, z = 64, 0.05, 2.3, 0.03
    r = _sdof_autocov(n, dt, f, z)
    k = np.arange(1, n)
    fg = np.array([1.7, 2.25, 2.3, 2.41, 3.0])
    direct = dt * (
        r[0] + 2 * np.sum((1 - k / n) * r[1:] * np.cos(2 * np.pi * fg[:, None] * k * dt), 1)
    )
    assert expected_periodogram(fg, f, z, n, dt) == pytest.approx(direct, rel=1e-10)


def test_band_covariance_is_the_exact_dft_covariance():
    """C_jk = (Δt/N) E[X_j X_k*] of the Toeplitz covariance, off-diagonal terms included."""
    n, dt, f, z = 40, 0.1, 1.3, 0.02
    j = np.arange(3, 12)
    ph = np.exp(1j * 2 * np.pi * j / n)[None, :]
    r = _sdof_autocov(n, dt, f, z)
    d = np.arange(n)
    T = r[np.abs(d[:, None] - d[None, :])]
    E = np.exp(-1j * 2 * np.pi * np.outer(j, d) / n)
    brute = E @ T @ E.conj().T * dt / n
    C = band_covariance(ph, np.array([f]), np.array([z]), n, dt)[0]
    assert np.max(np.abs(C - brute)) < 1e-12 * np.max(np.abs(brute))


def _run(n_windows, zeta=ZETA, seeds=SEEDS):
    """Per (seed, mode 2-5) on the z axis: (f error, std, floor, mode) and the modes found."""
    rows, found = [], 0
    for seed in seeds:
        r = synthetic_windows(
            CABLE, n_windows=n_windows, axes=("z",), damping=zeta, n_modes=6, seed=seed
        )
        ident = identify_modes(r.windows, 60.0, r.axes, f_max_hz=9.5, start_s=r.start_s)
        truth_f = r.true_frequencies_hz["z"]
        for m in ident.by_axis("z"):
            if 2 <= m.n <= 5:
                found += 1
                rows.append(
                    (
                        m,
                        truth_f[m.n - 1],
                        frequency_floor_hz(truth_f[m.n - 1], zeta, 16 * n_windows),
                    )
                )
    return rows, found


@pytest.fixture(scope="module", params=[1, 4, 36], ids=lambda n: f"{n}win")
def mc(request):
    return request.param, *_run(request.param)


def test_frequency_error_is_at_most_the_physical_floor(mc):
    n_windows, rows, found = mc
    # weak modes may be missed in 16 s; from 4 windows one record of the 20 (seed 11) loses
    # all four: the blind harmonic search takes f0 = 0.566 Hz on its staircase background
    # (true accelerations: each mode's mass line lifts the spectrum above it), docs
    # "Known limits" — 76 of 80 since 77ec65a, 80 before
    assert found >= {1: 0.85, 4: 0.95}.get(n_windows, 1.0) * 80
    err = np.array([abs(m.frequency_hz - f) / floor for m, f, floor in rows])
    assert np.median(err) <= 1.0


def test_frequency_std_is_honest(mc):
    """The truth lies within ±2 reported std in at least 90 % of mode-seed cases."""
    _, rows, _ = mc
    inside = [abs(m.frequency_hz - f) <= 2 * m.frequency_std_hz for m, f, _ in rows]
    assert np.mean(inside) >= 0.9


def test_sub_bin_estimates_not_bin_centres(mc):
    _, rows, _ = mc
    frac = np.array([(m.frequency_hz * 16.0) % 1.0 for m, _, _ in rows])
    assert np.std(frac) > 0.15  # spread over the bin, not stuck at 0


def test_damping_is_honest_or_not_resolvable(mc):
    """Resolved: truth within ±2 std (≥ 90 %); not resolved: the upper bound covers the truth."""
    n_windows, rows, _ = mc
    res = [m for m, _, _ in rows if m.resolvable]
    unres = [m for m, _, _ in rows if not m.resolvable]
    if res:
        assert np.mean([abs(m.damping_ratio - ZETA) <= 2 * m.damping_std for m in res]) >= 0.9
    if unres:
        assert all(m.damping_ratio is None and m.damping_std is None for m in unres)
        assert np.mean([m.damping_upper_bound >= ZETA for m in unres]) >= 0.9
    if n_windows == 36:
        assert not unres
        rel = np.array([abs(m.damping_ratio / ZETA - 1) for m in res])
        assert np.mean(rel <= 0.3) >= 0.9 and np.median(rel) <= 0.15


def test_low_damping_from_one_window_is_not_reported_as_the_window_resolution():
    """ζ = 0.2 % from one 16-s window: never a 2-8 % number; the seed's half-power gives that."""
    for seed in range(6):
        r = synthetic_windows(CABLE, n_windows=1, axes=("z",), damping=0.002, n_modes=6, seed=seed)
        ident = identify_modes(r.windows, 60.0, r.axes, f_max_hz=9.5)
        for m in ident.modes:
            if m.resolvable:
                assert m.damping_ratio - 2 * m.damping_std < 0.002 < 0.02
            else:
                assert m.damping_ratio is None and m.damping_upper_bound > 0.002
        raw = [m.half_power_raw for m in ident.modes if m.n <= 2 and m.half_power_raw]
        assert all(v > 0.01 for v in raw)  # the main lobe of the window, not the cable
        assert all(m.half_power_damping is None or m.half_power_damping < 0.01 for m in ident.modes)


def test_half_power_correction_and_ssi_cross_check_at_high_damping():
    """ζ = 2 %, 36 windows: ML within 30 %; the leakage-corrected half-power and the SSI
    cross-check are coarser (measured over seeds: about ±50 %, and SSI ≈ 1.2 × high),
    so they are held to what they can do: the right order, and
    the raw half-power always above the corrected one (it includes the window's width).
    """
    r = synthetic_windows(CABLE, n_windows=36, axes=("z",), damping=0.02, n_modes=6, seed=2)
    ident = identify_modes(r.windows, 60.0, r.axes, f_max_hz=9.5, start_s=r.start_s)
    ms = [m for m in ident.modes if 3 <= m.n <= 5]
    assert len(ms) == 3
    # the width is not resolvable in 2 of these 18 modes over seeds 0-5 (1 of 18 on the
    # displacement-shaped records before 77ec65a); seed 2's mode 3 is one of them
    assert sum(m.half_power_resolvable for m in ms) >= 2
    for m in ms:
        assert m.damping_ratio == pytest.approx(0.02, rel=0.3)
        if m.half_power_resolvable:
            assert m.half_power_damping == pytest.approx(0.02, rel=0.6)
            assert m.half_power_raw > m.half_power_damping
        bandwidth = 2 * 0.02 * m.frequency_hz
        assert m.ssi_frequency_hz == pytest.approx(m.frequency_hz, abs=bandwidth)
        assert 0.01 < m.ssi_damping < 0.05


def test_joint_fit_that_never_moves_reports_no_estimates(monkeypatch):
    """Overlapping broad modes go through the joint fit. If its Levenberg-Marquardt
    accepts no step (here: every call returns its start, not accepted), the starting
    values (ζ = 4 %, f at the targets) must not come out as estimates: those modes are
    not reported.
    """
    import model.identification as ident_mod

    r = synthetic_windows(CABLE, n_windows=36, axes=("z",), damping=0.02, n_modes=6, seed=2)
    lm = ident_mod._levenberg_marquardt
    joint_calls = []

    def stuck(score, p, lim, bounds, free, iterations=60):
        q, nll, F, _ = lm(score, p, lim, bounds, free, 0)  # no step: the start's NLL and F
        joint_calls.append(p.size)
        return q, nll, F, False

    monkeypatch.setattr(ident_mod, "_levenberg_marquardt", stuck)
    ident = identify_modes(r.windows, 60.0, r.axes, f_max_hz=9.5, start_s=r.start_s)
    assert joint_calls, "the broad (joint-fit) path was not taken"
    assert ident.modes == ()


def test_blind_series_finds_the_fundamental_in_every_seed():
    for seed in range(10):
        r = synthetic_windows(CABLE, n_windows=1, axes=("y", "z"), seed=seed)
        ident = identify_modes(r.windows, 60.0, r.axes)
        assert ident.fundamental_hz == pytest.approx(r.true_frequencies_hz["z"][0], rel=0.01)
        assert ident.psd.shape == ident.frequency_hz.shape
        assert ident.n_windows == 1 and ident.window_s == 16.0


def test_prior_and_n_modes():
    r = synthetic_windows(CABLE, n_windows=4, axes=("z",), seed=1, n_modes=6)
    prior = r.true_frequencies_hz["z"] * 1.01  # a model 1 % off still centres the search
    ident = identify_modes(r.windows, 60.0, r.axes, prior_hz=prior, n_modes=4)
    assert {m.n for m in ident.modes} <= {1, 2, 3, 4}
    for m in ident.modes:
        assert m.frequency_hz == pytest.approx(r.true_frequencies_hz["z"][m.n - 1], abs=0.03)


def test_windows_of_different_lengths_and_independent_windows():
    a = synthetic_windows(CABLE, n_windows=2, axes=("z",), seed=3, contiguous=False)
    b = synthetic_windows(CABLE, n_windows=1, axes=("z",), seed=4, duration_s=20.0)
    ident = identify_modes(a.windows + b.windows, 60.0, ("z",), f_max_hz=9.5)
    assert ident.n_windows == 3
    f3 = [m.frequency_hz for m in ident.modes if m.n == 3]
    assert f3 and f3[0] == pytest.approx(a.true_frequencies_hz["z"][2], abs=0.03)


def test_one_dimensional_window_is_one_axis():
    r = synthetic_windows(CABLE, n_windows=1, axes=("z",), seed=0)
    ident = identify_modes([r.windows[0][0]], 60.0, ["z"], f_max_hz=9.5)
    assert ident.axes == ("z",) and ident.modes


def test_noise_alone_gives_no_modes():
    rng = np.random.default_rng(0)
    ident = identify_modes([rng.standard_normal((1, 960))], 60.0, ("z",))
    assert len(ident.modes) <= 1


@pytest.mark.parametrize(
    ("windows", "fs", "axes", "kw", "field"),
    [
        ([np.full((1, 960), np.nan)], 60.0, ("z",), {}, "windows"),
        ([np.ones((2, 960))], 60.0, ("z",), {}, "windows"),
        ([np.zeros((1, 960))], 60.0, ("z",), {}, "windows"),
        ([], 60.0, ("z",), {}, "windows"),
        ([np.random.default_rng(1).standard_normal((1, 960))], 60.0, ("q",), {}, "axes"),
        ([np.random.default_rng(1).standard_normal((2, 960))], 60.0, ("z", "z"), {}, "axes"),
        ([np.random.default_rng(1).standard_normal((1, 120))], 60.0, ("z",), {}, "samples"),
        (
            [np.random.default_rng(1).standard_normal((1, 960))],
            10.0,
            ("z",),
            {"f_max_hz": 8.0},
            "sample_rate_hz",
        ),
        (
            [np.random.default_rng(1).standard_normal((1, 960))],
            float("nan"),
            ("z",),
            {},
            "sample_rate_hz",
        ),
        (
            [np.random.default_rng(1).standard_normal((1, 960))],
            60.0,
            ("z",),
            {"prior_hz": [-1.0]},
            "prior_hz",
        ),
        (
            [np.random.default_rng(1).standard_normal((1, 960))],
            60.0,
            ("z",),
            {"n_modes": 0},
            "n_modes",
        ),
        (
            [np.random.default_rng(1).standard_normal((1, 960))],
            60.0,
            ("z",),
            {"start_s": [0.0, 1.0]},
            "start_s",
        ),
    ],
)
def test_unusable_input_is_refused_with_the_field(windows, fs, axes, kw, field):
    with pytest.raises(ModelInputError) as exc:
        identify_modes(windows, fs, axes, **kw)
    assert exc.value.field == field


def test_check_window_limits():
    check_window(60.0, 960, f_low_hz=1.0, f_high_hz=25.0)
    with pytest.raises(ModelInputError, match="periods"):
        check_window(60.0, 960, f_low_hz=0.2)
    with pytest.raises(ModelInputError, match="Nyquist"):
        check_window(60.0, 960, f_high_hz=28.0)
    with pytest.raises(ModelInputError):
        check_window(0.0, 960)
    with pytest.raises(ModelInputError):
        check_window(60.0, 8)


def test_blind_series_is_not_the_sub_harmonic_on_long_averages():
    """24 contiguous windows (an average of 24 periodograms): the low peak threshold lets
    many weak peaks through on the steep tail above the last mode, and f0/2 matched
    them. 24 windows, seed 0 took the fundamental at half its value (modes numbered 4, 6,
    ..., 12), 36 windows, seed 5 at a third; a missing harmonic now costs what the
    candidate's own matched peaks weigh, and a match counts only while its tolerance is
    at most f0/4."""
    for nw, seed in [(24, s) for s in range(6)] + [(36, 5)]:
        r = synthetic_windows(CABLE, n_windows=nw, axes=("y", "z"), contiguous=True, seed=seed)
        ident = identify_modes(r.windows, 60.0, r.axes, start_s=r.start_s)
        f1 = r.true_frequencies_hz["z"][0]
        assert ident.fundamental_hz == pytest.approx(f1, rel=0.01), seed
        z = {m.n: m.frequency_hz for m in ident.by_axis("z")}
        for n in (2, 3, 4):
            assert z[n] == pytest.approx(r.true_frequencies_hz["z"][n - 1], abs=0.01), (seed, n)


def test_fundamental_is_the_measured_series_not_the_prior():
    """With a prior 1 % off, the reported f0 is the identified series' (same as blind)."""
    from model.identification import series_fundamental_hz

    cable = preset("papaloapan-sh7-c12")
    r = synthetic_windows(cable, n_modes=6, n_windows=4, seed=3, axes=("z",))
    f1 = r.true_frequencies_hz["z"][0]
    prior = [1.01 * f for f in r.true_frequencies_hz["z"][:6]]
    with_prior = identify_modes(r.windows, r.sample_rate_hz, r.axes, n_modes=6, prior_hz=prior)
    blind = identify_modes(r.windows, r.sample_rate_hz, r.axes, n_modes=6)
    assert with_prior.fundamental_hz == pytest.approx(f1, rel=2e-3)
    assert blind.fundamental_hz == pytest.approx(with_prior.fundamental_hz, rel=1e-3)
    assert with_prior.fundamental_hz == series_fundamental_hz(with_prior.modes)
    assert series_fundamental_hz(()) is None


def test_a_prior_off_by_a_few_percent_still_finds_each_mode():
    """A warm afternoon or a calibration error moves every mode by 2-5 %: beyond the
    ±2 % search around each prior frequency. The prior's scale is found in the data."""
    from model.identification import prior_scale

    cable = preset("papaloapan-sh7-c12")
    r = synthetic_windows(cable, n_modes=12, n_windows=4, seed=5, axes=("z",))
    truth = r.true_frequencies_hz["z"][:12]
    for off in (1.0, 1.035, 0.96):
        prior = off * truth
        ident = identify_modes(r.windows, r.sample_rate_hz, r.axes, n_modes=12, prior_hz=prior)
        got = {m.n: m.frequency_hz for m in ident.modes}
        assert len(got) >= 11, off
        for n, f in got.items():
            assert f == pytest.approx(truth[n - 1], abs=0.05), (off, n)
        s = prior_scale(ident.frequency_hz, ident.psd, prior)
        assert s == (1.0 if off == 1.0 else pytest.approx(1 / off, abs=2e-3)), off


def test_no_frequency_bias_on_true_accelerations_of_broad_modes():
    """ζ = 2 %, true white-force accelerations (the (f/f_n)⁴ tilt in the data): the mean
    relative frequency error of modes 2-8 (10 records of 10 × 16 s, y and z, prior given) is
    within 2.5 standard errors of 0 (measured +0.005 ± 0.013 %). The displacement-shaped
    kernel read the tilt as +0.17 ± 0.025 % on these records (6.7 standard errors;
    docs/identification.md); the standard error is asserted small enough (< 0.05 %) that a
    bias of 0.2 % is >= 4 of them. 2.5 standard errors: a 1.2 % false-alarm rate for an
    unbiased estimator, with the seeds fixed.
    """
    errs = []
    for seed in range(10):
        r = synthetic_windows(
            CABLE, n_windows=10, axes=("y", "z"), damping=0.02, n_modes=8, seed=100 + seed
        )
        tf = r.true_frequencies_hz
        ident = identify_modes(
            r.windows, 60.0, r.axes, n_modes=8, prior_hz=tf["z"], start_s=r.start_s
        )
        errs += [m.frequency_hz / tf[m.axis][m.n - 1] - 1 for m in ident.modes if m.n >= 2]
    e = np.array(errs)
    se = e.std(ddof=1) / math.sqrt(e.size)
    assert e.size >= 120 and se < 5e-4
    assert abs(e.mean()) < 2.5 * se
