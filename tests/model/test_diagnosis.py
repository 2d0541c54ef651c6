"""Diagnosis: effect closed forms, separability, selection on closed-form features.

The end-to-end check on time-domain truth is tests/model/test_diagnosis_benchmark.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from model.diagnosis.effects import (
    EFFECTS,
    aerodynamic_damping_ratio,
    bending_factor_pinned,
    end_restraint_shortening,
    irvine_symmetric_ratio,
    string_damper_eigen,
)
from model.diagnosis.features import (
    Conditions,
    ModeObservation,
    WindowFeatures,
    features_from_identification,
    stack_features,
)
from model.diagnosis.fit import diagnose_features, fit_class, time_folds
from model.errors import ModelInputError
from tests.model.diag_helpers import L, M, T, closed_form_windows, string_context

# --- closed forms ---------------------------------------------------------------------


def test_damper_eigen_matches_krenk_and_reference():
    a = 0.02 * L
    c_opt = math.sqrt(T * M) / (math.pi * a / L)
    _ratio, zeta = string_damper_eigen(np.arange(1, 4), c_opt, a, T, M, L)
    # DESIGN.md reference (exact complex solution): ζ1,max = 1.022e-2 = 0.511 a/L
    assert zeta[0] == pytest.approx(0.511 * a / L, rel=5e-3)
    # Krenk's asymptote ζ_n ≈ (a/L) η/(1+η²) within 3 % for n = 1..3
    eta = c_opt / math.sqrt(T * M) * np.arange(1, 4) * math.pi * a / L
    assert np.allclose(zeta, (a / L) * eta / (1 + eta**2), rtol=0.03)
    # a locked damper: the frequency tends to L/(L - a)
    r_inf, z_inf = string_damper_eigen(np.arange(1, 4), 1e9, a, T, M, L)
    assert np.allclose(r_inf, L / (L - a), rtol=2e-4)
    assert np.all(z_inf < 1e-4)


def test_damper_eigen_stays_on_branch_over_the_prior():
    for a in np.linspace(0.2, 4.0, 6):
        for c in np.geomspace(1e3, 1e7, 9):
            r, z = string_damper_eigen(np.arange(1, 11), c, a, T, M, L)
            assert np.all((r > 0.999) & (r < 1 + 1.2 * a / (L - a)))
            assert np.all((z >= 0) & (z < a / L + 1e-4))


def test_damper_eigen_rejects_bad_position():
    with pytest.raises(ModelInputError) as e:
        string_damper_eigen(np.arange(1, 3), 1e5, L * 0.6, T, M, L)
    assert e.value.field == "a_m"


def _fd_damper_poles(c_ns_per_m, s_m):
    """CORE's 51-node chain with the benchmark's dashpots at ``s_m``: the out-of-plane
    modes' complex poles (under-damped, in order of frequency)."""
    from model.diagnosis.benchmark import BenchmarkConfig, benchmark_cable
    from model.dynamics import Damper
    from model.modes import modes

    cable = benchmark_cable(BenchmarkConfig())
    th = cable.inclination_rad
    dampers = (
        Damper(s_m=s_m, c_ns_per_m=c_ns_per_m, axis=(0.0, 0.0, 1.0)),
        Damper(s_m=s_m, c_ns_per_m=c_ns_per_m, axis=(-math.sin(th), math.cos(th), 0.0)),
    )
    ms = modes(cable, 14, dampers=dampers, rayleigh_alpha_per_s=0.0, rayleigh_beta_s=0.0)
    return cable, np.array([m.pole for m in ms.modes if m.plane == "out"])


def test_damper_eigen_on_the_chain_matches_cores_fd_model():
    """The benchmark's truth is CORE's chain: its dashpot at the first interior node damps
    the higher modes less than the continuum's (−19 % at n = 14); the chain form
    (``segments``) matches CORE's complex poles to 0.01 % in frequency and 1 % in damping."""
    from model.diagnosis import model_context
    from model.diagnosis.benchmark import snapped_position_m

    cable, lam0 = _fd_damper_poles(0.0, 1.0)
    ctx = model_context(cable, n_modes=14, continuum=False)
    K = cable.nodes - 1
    n = np.arange(1, 15)
    assert snapped_position_m(cable, 1.0) == pytest.approx(cable.L0_m / K)
    a = ctx.length_m / K  # node 1 on the stretched chain
    T, m, L = ctx.tension_n, ctx.m_kg_per_m, ctx.length_m
    for c in (2e4, 1e5, 3e5):
        _, lam = _fd_damper_poles(c, 1.0)
        ratio_fd = np.abs(lam[:14]) / np.abs(lam0[:14])
        zeta_fd = -lam[:14].real / np.abs(lam[:14])
        r, z = string_damper_eigen(n, c, a, T, m, L, segments=K)
        assert np.max(np.abs(r - ratio_fd)) < 1e-4
        assert np.allclose(z, zeta_fd, rtol=0.01)
        _, z_cont = string_damper_eigen(n, c, a, T, m, L)
        assert z_cont[-1] / zeta_fd[-1] - 1 > 0.1  # the continuum form overstates it
    # many segments: the chain tends to the continuum
    r_c, z_c = string_damper_eigen(n[:4], 1e5, 2.0, T, m, L)
    r_k, z_k = string_damper_eigen(n[:4], 1e5, 2.0, T, m, L, segments=5000)
    assert np.allclose(r_k, r_c, rtol=1e-6) and np.allclose(z_k, z_c, rtol=1e-3)
    with pytest.raises(ModelInputError) as e:
        string_damper_eigen(np.array([1, 60]), 1e5, a, T, m, L, segments=K)
    assert e.value.field == "segments"


def test_irvine_ratio_small_lambda_and_limits():
    # first symmetric mode: u ≈ u0 + λ²/(4u0³) → +0.144 % at λ² = 0.035 (REFERENCES §1.1)
    r = irvine_symmetric_ratio(np.array([1, 2]), 0.035)
    assert r[0] - 1 == pytest.approx(0.035 / (4 * (math.pi / 2) ** 4), rel=0.01)
    assert r[1] - 1 < 2e-5
    assert np.all(irvine_symmetric_ratio(np.array([1, 2]), 0.0) == 1.0)
    with pytest.raises(ModelInputError):
        irvine_symmetric_ratio(np.array([1]), 50.0)


def test_bending_and_end_restraint_reproduce_clamped_formula():
    EI = 2.5e5
    xi = L * math.sqrt(T / EI)
    n = np.arange(1, 6)
    pinned = bending_factor_pinned(n, EI, T, L)
    assert np.allclose(pinned, np.sqrt(1 + (n * math.pi / xi) ** 2), rtol=1e-12)
    # clamped (χ = 1): L/(L - 2ℓ) × pinned ≈ 1 + 2/ξ + (4 + n²π²/2)/ξ² (Mehrabi & Tabatabai)
    ell = end_restraint_shortening(EI, 1e15, T)
    clamped = L / (L - 2 * ell) * pinned
    mt = 1 + 2 / xi + (4 + n**2 * math.pi**2 / 2) / xi**2
    assert np.allclose(clamped, mt, rtol=2e-5)
    assert end_restraint_shortening(EI, 0.0, T) == 0.0
    assert end_restraint_shortening(0.0, 1e9, T) == 0.0


def test_bending_on_the_baselines_own_mesh_is_cores_fd_chain(cable):
    # on its own mesh (continuum=False) the baseline is CORE's FD chain; its EI term is
    # (2 − 2cos(nπ/k)) k²/L² (h/l0)³, not the continuum's (nπ/L)² (−12 % at n = 20, k = 50)
    from model.diagnosis import model_context
    from model.modes import modes

    c = cable.with_(nodes=31, c_node_kg_per_s=0.0)
    EI = 2.5e5
    n = np.arange(1, 11)
    ctx = model_context(c, n_modes=10, continuum=False)
    m0, m1 = modes(c, 10, EI_nm2=0.0), modes(c, 10, EI_nm2=EI)
    core = m1.frequencies("out") / m0.frequencies("out") - 1
    fd = bending_factor_pinned(n, EI, ctx.tension_n, ctx.length_m, ctx.bending_wavenumber_sq(n)) - 1
    cont = bending_factor_pinned(n, EI, ctx.tension_n, ctx.length_m) - 1
    assert np.allclose(fd, core, rtol=5e-3)  # the EI term itself to 0.5 %
    assert cont[-1] / core[-1] - 1 > 0.05  # the continuum form is > 5 % off at n = 10
    # field data (continuum=True) keep the continuum's wavenumber
    field = model_context(c, n_modes=10)
    assert np.allclose(field.bending_wavenumber_sq(n), (n * np.pi / field.length_m) ** 2)


def test_aerodynamic_damping_along_and_across():
    ctx = string_context()
    w = WindowFeatures(
        0.0,
        (ModeObservation(1, "z", 1.5, 0.01), ModeObservation(1, "y", 1.5, 0.01)),
        Conditions(wind_speed_ms=10.0, wind_direction_deg=90.0),
    )
    obs, _ = stack_features([w])
    f = np.array([1.5, 1.5])
    z = aerodynamic_damping_ratio(obs, f, 1.2, 0.16, M, ctx.inclination_rad)
    along = 1.225 * 1.2 * 0.16 * 10 / (4 * math.pi * M * 1.5)
    plane_out = obs.plane_out
    assert z[plane_out][0] == pytest.approx(along, rel=1e-12)  # z moves along a z wind
    assert z[~plane_out][0] == pytest.approx(along / 2, rel=1e-12)  # in-plane: across


# --- features -------------------------------------------------------------------------


class _Mode:
    def __init__(self, n, axis, f, sf, z=None, sz=None, res=True, ub=None):
        self.n, self.axis, self.frequency_hz, self.frequency_std_hz = n, axis, f, sf
        self.damping_ratio, self.damping_std, self.resolvable = z, sz, res
        self.damping_upper_bound = ub


class _Ident:
    def __init__(self, modes):
        self.modes = modes
        self.frequency_hz = np.arange(0, 30, 1 / 16)
        self.psd = np.ones(len(self.frequency_hz))
        self.axes = ("y", "z")


def test_features_from_identification_drops_unusable_and_keeps_bounds():
    ident = _Ident(
        [
            _Mode(1, "z", 1.47, 0.01, 0.003, 0.001),
            _Mode(2, "z", 2.9, 0.0),  # no std: dropped
            _Mode(3, "y", 4.4, 0.02, 0.01, 0.02, res=False, ub=0.02),
            _Mode(4, "q", 5.8, 0.02),  # unknown axis: dropped
        ]
    )
    w = features_from_identification(ident, 10.0, {"temperature_c": 21.0})
    assert [m.n for m in w.modes] == [1, 3]
    assert w.modes[1].damping_ratio is None and w.modes[1].damping_upper_bound == 0.02
    assert w.conditions.temperature_c == 21.0
    assert w.psd.shape[0] == 1  # summed spectrum
    with pytest.raises(ModelInputError) as e:
        features_from_identification(ident, 0.0, {"wind_speed_ms": "fast"})
    assert e.value.field == "conditions.wind_speed_ms"


def test_stack_and_folds_are_in_time_order():
    _, ws = closed_form_windows(n_windows=9)
    obs, _ordered = stack_features(list(reversed(ws)))
    assert np.all(np.diff(obs.start_s) > 0)
    folds = time_folds(obs.start_s, 4)
    assert [len(f) for f in folds] == [3, 2, 2, 2]
    assert all(np.all(np.diff(f) == 1) for f in folds)  # contiguous blocks
    with pytest.raises(ModelInputError):
        time_folds(obs.start_s[:3])
    with pytest.raises(ModelInputError):
        stack_features([])


# --- fitting and selection on closed-form features -------------------------------------


def test_fit_recovers_bending_and_flags_fixity_as_inseparable():
    ctx, ws = closed_form_windows("bending_stiffness", {"EI_nm2": 2.0e5}, n_windows=16)
    obs, _ = stack_features(ws)
    f = fit_class(ctx, obs, ["bending_stiffness"])
    assert f.params["EI_nm2"] == pytest.approx(2.0e5, rel=0.3)
    assert f.params["EI_nm2"] == pytest.approx(2.0e5, abs=3 * f.param_std["EI_nm2"])
    fb = fit_class(ctx, obs, ["boundary_restraint"])
    assert "fixity" in fb.inseparable  # uniform shift = the calibration's frequency scale
    # with the tension known, the fixity becomes separable
    fk = fit_class(ctx, obs, ["boundary_restraint"], scale_prior=0.0005)
    assert "fixity" not in fk.inseparable


@pytest.mark.parametrize(
    ("effect", "params"),
    [
        ("bending_stiffness", {"EI_nm2": 2.5e5}),
        ("temperature_tension", {"alpha_eff_per_k": 5e-6}),
        ("aerodynamic_damping", {"C_D": 1.0}),
        ("damper", {"c_ns_per_m": 8e4, "a_m": 2.0}),
    ],
)
def test_diagnosis_names_the_effect_on_closed_form_features(effect, params):
    ctx, ws = closed_form_windows(effect, params, n_windows=40, n_modes=8, seed=3)
    ans = diagnose_features(ctx, ws, n_folds=4, try_pairs=False)
    assert ans["verdict"]["effect"] == effect
    best = ans["effects"][0]
    assert best["effect"] == effect
    assert best["shrink_pct"] > 50
    assert best["holdout_gap_after"] < best["holdout_gap_before"]
    key = EFFECTS[effect].key
    assert best["parameters"][key] == pytest.approx(params[key], rel=0.35)
    # sorted best first by evidence
    ev = [e["evidence"] for e in ans["effects"]]
    assert ev == sorted(ev, reverse=True)


def test_none_wins_when_nothing_beats_noise():
    ctx, ws = closed_form_windows(None, n_windows=24, seed=5, scale=1.01)
    ans = diagnose_features(ctx, ws, n_folds=4)
    assert ans["verdict"]["effect"] == "none"
    # a uniform 1 % frequency error is the calibration's, not an effect
    assert ans["baseline"]["calibration"]["frequency_scale_pct"] == pytest.approx(1.0, abs=0.1)
    assert {e["effect"] for e in ans["effects"]} == {"none", *EFFECTS} - {"support_excitation"}
    assert "support_excitation" in ans["skipped"]  # no spectra in these features


def test_end_fixity_is_reported_untestable_with_what_would_make_it_testable():
    # a clamped-end boundary layer with EI known: a uniform +2χℓ/L on every mode, which the
    # calibration's free frequency scale absorbs; the answer must say so, not guess
    from dataclasses import replace

    EI, chi = 1.25e5, 0.9
    ell = math.sqrt(EI / T)
    shift = -math.log(1 - 2 * chi * ell / L)
    ctx, ws = closed_form_windows(None, n_windows=24, seed=7, scale=math.exp(shift))
    ctx = replace(ctx, EI_nm2=EI)
    ans = diagnose_features(ctx, ws, n_folds=4, candidates=["boundary_restraint"])
    assert ans["verdict"]["effect"] == "none"
    ni = {e["effect"]: e for e in ans["not_identifiable"]}
    assert ni["boundary_restraint"]["parameter"] == "fixity"
    # a third of the full-range (χ 0 → 1) shift 2ℓ/L ≈ 0.45 %, ℓ of the model's EI plus
    # the fitted added EI: the scale would have to be known to ≈ 0.15 %
    row = next(r for r in ans["effects"] if r["effect"] == "boundary_restraint")
    ell_fit = math.sqrt((EI + row["parameters"]["EI_nm2"]) / T)
    full = -math.log(1 - 2 * ell_fit / L)
    assert ni["boundary_restraint"]["scale_prior_pct_needed"] == pytest.approx(
        100 * full / 3, rel=0.05
    )
    assert ans["baseline"]["calibration"]["frequency_scale_pct"] == pytest.approx(
        100 * shift, abs=0.05
    )
    known = diagnose_features(
        ctx, ws, n_folds=4, candidates=["boundary_restraint"], scale_prior_pct=0.05
    )
    assert "boundary_restraint" not in {e["effect"] for e in known["not_identifiable"]}


def test_where_and_patterns_point_at_temperature():
    ctx, ws = closed_form_windows("temperature_tension", {"alpha_eff_per_k": 8e-6}, n_windows=20)
    ans = diagnose_features(ctx, ws, n_folds=4, candidates=["bending_stiffness"])
    pats = {p["pattern"]: p for p in ans["patterns"]}
    assert pats["frequency_vs_temperature"]["present"]
    assert not pats["f_over_n_rising"]["present"]
    # the frequency falls with temperature: ≈ −½ EA α/T per K
    expected = -0.5 * ctx.EA_n * 8e-6 / ctx.tension_n * 100
    assert pats["frequency_vs_temperature"]["slope"] == pytest.approx(expected, rel=0.15)
    cond = [r for r in ans["by_condition"] if r["condition"] == "temperature_c"]
    assert cond[0]["residual_pct"] > cond[-1]["residual_pct"]
    assert ans["verdict"]["effect"] == "none"  # temperature not among the candidates


def test_unexplained_peak_names_support_excitation():
    ctx, ws = closed_form_windows(None, n_windows=16, spectra=True, peak_hz=0.8)
    ans = diagnose_features(ctx, ws, n_folds=4)
    peaks = [r for r in ans["where"] if r["quantity"] == "peak"]
    assert peaks and peaks[0]["frequency_hz"] == pytest.approx(0.8, abs=0.07)
    assert ans["verdict"]["effect"] == "support_excitation"
    assert ans["verdict"]["parameters"]["f_s_hz"] == pytest.approx(0.8, abs=0.07)


def test_candidates_and_conditions_are_checked():
    ctx, ws = closed_form_windows(None, n_windows=8)
    with pytest.raises(ModelInputError) as e:
        diagnose_features(ctx, ws, candidates=["gremlins"])
    assert e.value.field == "candidates"
    bare = [WindowFeatures(w.start_s, w.modes) for w in ws]
    ans = diagnose_features(
        ctx, bare, n_folds=4, candidates=["temperature_tension", "bending_stiffness"]
    )
    assert "temperature_tension" in ans["skipped"]


def test_frequency_noise_scale_is_per_mode_and_shrunk_to_the_common_one():
    from model.diagnosis.fit import TAU_PRIOR_OBS, frequency_noise_by_mode

    rng = np.random.default_rng(0)
    n = np.repeat([1, 2, 3], 400)
    true = np.array([0.25, 1.0, 2.0])
    r = rng.standard_normal(len(n)) * true[n - 1]
    per_obs, per_mode, common = frequency_noise_by_mode(n, r)
    assert common == pytest.approx(math.sqrt(np.mean(r**2)))
    for k in (1, 2, 3):
        sel = n == k
        expect = math.sqrt(
            (np.sum(r[sel] ** 2) + TAU_PRIOR_OBS * common**2) / (400 + TAU_PRIOR_OBS)
        )
        assert per_mode[k] == pytest.approx(expect, rel=1e-12)
        assert per_mode[k] == pytest.approx(true[k - 1], rel=0.15)  # shrinkage: +10 % at 0.25
    assert np.allclose(per_obs, [per_mode[k] for k in n])


def test_sag_is_named_where_the_identification_overstates_the_low_modes_std():
    # the in-plane first mode carries the whole sag signature; its reported std 4x its
    # actual scatter (as IDENT's for modes 1-4) must not hide it, and its held-out gap is
    # judged on the modes it changes (its footprint)
    from dataclasses import replace

    ctx, ws = closed_form_windows("sag_extensibility", {"kappa": 2.5}, n_windows=32, seed=2)
    ws = [
        replace(
            w,
            modes=tuple(
                replace(m, frequency_std_hz=m.frequency_std_hz * (4.0 if m.n <= 4 else 1.0))
                for m in w.modes
            ),
        )
        for w in ws
    ]
    ans = diagnose_features(ctx, ws, n_folds=4, try_pairs=False)
    assert ans["verdict"]["effect"] == "sag_extensibility"
    row = next(r for r in ans["effects"] if r["effect"] == "sag_extensibility")
    assert row["parameters"]["kappa"] == pytest.approx(2.5, rel=0.35)
    assert row["shrink_pct"] >= 80


def test_sag_is_held_to_its_physical_range_and_flagged_at_its_bound():
    """λ² ∝ EA_eff: supports only add compliance (κ < 1) and E, m, T known to ~10 % allow
    κ up to ≈ 1.5, so κ ≤ 3 is the prior. A first in-plane mode that reads like κ = 8 is
    fitted at that bound and flagged, so the answer says the fit is the prior's edge, not a
    measured κ (with the bound at 40, a 3-std outlier of that mode on 8 windows was named
    sag at κ = 7.6 ± 1.9: tests/service/diag_records.py, seed 0)."""
    ctx, ws = closed_form_windows("sag_extensibility", {"kappa": 8.0}, n_windows=32, seed=2)
    ans = diagnose_features(ctx, ws, n_folds=4, try_pairs=False)
    row = next(r for r in ans["effects"] if r["effect"] == "sag_extensibility")
    assert row["parameters"]["kappa"] == pytest.approx(3.0, abs=1e-6)
    assert "kappa_at_prior_bound" in row["flags"]
    # within the range the same records recover κ (the test above: 2.5 within 35 %)
    ctx, ws = closed_form_windows("sag_extensibility", {"kappa": 2.0}, n_windows=32, seed=2)
    ans = diagnose_features(ctx, ws, n_folds=4, try_pairs=False)
    row = next(r for r in ans["effects"] if r["effect"] == "sag_extensibility")
    assert row["parameters"]["kappa"] == pytest.approx(2.0, rel=0.35)
    assert "kappa_at_prior_bound" not in row["flags"]


def test_features_take_the_damping_likelihood_not_the_posterior():
    """Blocks bring IDENT's profile maximum with its 95 % interval as a std; a one-sided
    interval is censored; the posterior mean (shrunk by its prior) is not used."""
    from model.cable import preset
    from model.identification import identify_modes
    from model.synthetic import synthetic_windows

    r = synthetic_windows(preset("papaloapan-sh7-c12"), n_windows=5, n_modes=6, seed=2)
    ident = identify_modes(r.windows, r.sample_rate_hz, r.axes, n_modes=6, start_s=r.start_s)
    w = features_from_identification(ident, 0.0, None)
    by = {(m.n, m.axis): m for m in ident.modes}
    two_sided = 0
    for obs in w.modes:
        m = by[(obs.n, obs.axis)]
        lo, hi = m.damping_interval
        if obs.damping_ratio is None:
            assert lo == 0 or not m.resolvable
            continue
        two_sided += 1
        assert obs.damping_ratio == m.damping_ml
        assert obs.damping_std == pytest.approx((hi - lo) / 3.919928)
        # the profile's knots, for the two-piece likelihood (fit.DampingProfiles)
        assert (obs.damping_lower95, obs.damping_upper95) == (lo, hi)
        assert obs.damping_upper_bound == m.damping_upper_bound
    assert two_sided >= 6


def test_a_block_of_contiguous_windows_is_identified_as_one_record():
    """With the windows' starts, IDENT joins a block's back-to-back windows: an 80-s
    record locates lightly damped modes better than five 16-s windows."""
    from model.cable import preset
    from model.diagnosis import identify_block
    from model.synthetic import synthetic_windows

    cable = preset("papaloapan-sh7-c12")
    r = synthetic_windows(cable, n_windows=5, n_modes=6, seed=4, damping=0.002)
    kw = {"start_s": 0.0, "n_modes": 6}
    joined = identify_block(r.windows, r.sample_rate_hz, r.axes, window_starts_s=r.start_s, **kw)
    apart = identify_block(r.windows, r.sample_rate_hz, r.axes, **kw)
    sj = {(m.n, m.axis): m.frequency_std_hz for m in joined.modes}
    sa = {(m.n, m.axis): m.frequency_std_hz for m in apart.modes}
    common = sorted(set(sj) & set(sa))
    assert len(common) >= 8
    # apart, the windows give identical answers whatever their starts (ratio 1); joined,
    # every mode's std shrinks (0.6-0.9 over seeds 0-7 at ζ = 0.2 %)
    assert np.median([sj[k] / sa[k] for k in common]) < 0.9


def test_damper_position_on_the_fd_chain_is_bounded_by_its_first_node():
    """On the baseline's own FD chain (``fd_segments``, the benchmark) a dashpot sits
    at a node: the fit's lower bound of ``a`` is the first node (the chain's
    eigenvalue only extrapolates below it); in the continuum the prior's 0.2 m."""
    from dataclasses import replace

    from model.diagnosis.effects import EFFECTS
    from model.diagnosis.fit import NC, _Problem

    ctx = string_context()
    k = 50
    for segs, want in ((0, 0.2), (k, L / k)):
        prob = _Problem(replace(ctx, fd_segments=segs), [EFFECTS["damper"]], None)
        lo, hi = prob.bounds()
        names = [p.name for _, p in prob.params]
        assert lo[NC + names.index("a_m")] == pytest.approx(want, rel=1e-12)
        assert hi[NC + names.index("a_m")] == pytest.approx(4.0)
