"""A small version of the withheld-effect benchmark: time-domain truth through IDENT.

The full run is `shm gap-benchmark` / bench/bench_diagnosis.py --full (docs/diagnosis.md).
"""

from __future__ import annotations

import cmath
import math

import numpy as np
import pytest

from model.diagnosis.benchmark import (
    TRUTH_RANGES,
    BenchmarkConfig,
    TruthCase,
    benchmark_cable,
    dewarp_pole,
    draw_cases,
    run_case,
    snapped_position_m,
    summarise,
)
from model.errors import ModelInputError

SMALL = BenchmarkConfig(n_blocks=6, windows_per_block=4, block_spacing_s=4 * 3600.0, n_folds=3)
"""A day in 6 blocks of 4 windows (the default is 24 hourly blocks of 10)."""


def test_dewarp_inverts_the_trapezoidal_rule():
    dt = 1 / 240
    f, z = 8.0, 0.004
    s = complex(-z * 2 * math.pi * f, 2 * math.pi * f * math.sqrt(1 - z * z))
    zd = (1 + s * dt / 2) / (1 - s * dt / 2)  # the trapezoidal rule's pole map

    st = cmath.log(zd) / dt
    f_t, z_t = abs(st) / (2 * math.pi), -st.real / abs(st)
    # the integrator's period elongation is real, (ωΔt)²/12 = 0.36 % at 8 Hz...
    assert 1 - f_t / f == pytest.approx((2 * math.pi * f * dt) ** 2 / 12, rel=0.05)
    f_c, z_c = dewarp_pole(f_t, z_t, dt)
    assert f_c == pytest.approx(f, rel=1e-10)  # ...and exactly undone
    assert z_c == pytest.approx(z, rel=1e-8)


def test_draw_cases_spreads_magnitudes_and_is_reproducible():
    a = draw_cases(4, 7)
    b = draw_cases(4, 7)
    assert a == b
    temp = [c for c in a if c.effect == "temperature_tension"]
    mags = sorted(c.magnitude for c in temp)
    assert [int(4 * m) for m in mags] == [0, 1, 2, 3]  # one per quarter of the range
    for c in a:
        for r in TRUTH_RANGES[c.effect]:
            assert r.lo <= c.params[r.name] <= r.hi
    with pytest.raises(ModelInputError):
        draw_cases(1, 0, ["gremlins"])


def test_a_range_about_no_effect_has_its_magnitude_as_the_distance_from_it():
    """sag_extensibility's EA factor 0.5..2 is centred on 1 (no effect): magnitude 0 is
    the factor 1 and magnitude 1 is 0.5 or 2, both sides drawn."""
    (r,) = TRUTH_RANGES["sag_extensibility"]
    assert r.draw(0.0, 1.0) == r.draw(0.0, -1.0) == 1.0
    assert r.draw(1.0, 1.0) == pytest.approx(2.0) and r.draw(1.0, -1.0) == pytest.approx(0.5)
    sag = [c for c in draw_cases(12, 3) if c.effect == "sag_extensibility"]
    for c in sag:
        assert abs(math.log2(c.params["EA_factor"])) == pytest.approx(c.magnitude)
    assert {c.params["EA_factor"] > 1 for c in sag} == {True, False}


def test_damper_position_is_snapped_like_core():
    cable = benchmark_cable(SMALL)
    l0 = cable.L0_m / (cable.nodes - 1)
    assert snapped_position_m(cable, 0.2) == pytest.approx(l0)  # first interior node
    assert snapped_position_m(cable, 2.9) == pytest.approx(2 * l0)


def test_run_case_tells_the_diagnosis_the_scale_prior_it_is_configured_with(monkeypatch):
    """``BenchmarkConfig.scale_prior_pct`` reaches ``diagnose`` (None by default: the
    field's case, nothing known of T/m); the case's records and blocks are stubbed."""
    from dataclasses import replace

    import model.diagnosis.benchmark as bm

    seen = []

    def fake_diagnose(cable, blocks, **kw):
        seen.append(kw.get("scale_prior_pct"))
        raise RuntimeError("stop here")

    monkeypatch.setattr(bm, "simulate_case_records", lambda case, config: ([], [], 1e-3))
    monkeypatch.setattr(bm, "identify_case_blocks", lambda *a, **k: [])
    monkeypatch.setattr(bm, "diagnose", fake_diagnose)
    case = TruthCase(0, "none", 0.0, {}, 11)
    for cfg in (SMALL, replace(SMALL, scale_prior_pct=0.1)):
        with pytest.raises(RuntimeError, match="stop here"):
            run_case(case, cfg)
    assert seen == [None, 0.1]


@pytest.mark.slow
def test_small_blind_benchmark():
    cases = [
        TruthCase(0, "none", 0.0, {}, 11),
        TruthCase(1, "temperature_tension", 0.9, {"alpha_fraction": 0.9}, 12),
    ]
    results = [run_case(c, SMALL) for c in cases]
    rep = summarise(results, seed=0, config=SMALL)
    none, temp = results
    assert none["named"] == "none"
    assert rep["false_positives_on_none"] == 0
    assert temp["named"] == "temperature_tension"
    rec = temp["recovery"]["alpha_eff_per_k"]
    assert rec["fitted"] == pytest.approx(rec["truth"], rel=0.3)
    assert temp["shrink_pct"] > 50
    assert rep["confusion"]["temperature_tension"]["temperature_tension"] == 1


def _drag_case(U_ms, direction_deg, TI, duration_s):
    """The benchmark cable under the benchmark's drag, at the static deflection of the mean."""
    import scipy.sparse.linalg as spla

    from model.dynamics import build_model, linearised_matrices
    from model.wind import WindScenario, wind_load

    cable = benchmark_cable(BenchmarkConfig())
    model = build_model(cable, rayleigh_alpha_per_s=0.03, rayleigh_beta_s=5e-5)
    sc = WindScenario(
        time="fluctuating",
        U_ms=U_ms,
        direction_deg=direction_deg,
        duration_s=duration_s,
        C_D=1.2,
        D_m=0.16,
        TI=TI,
        seed=5,
    )
    wl = wind_load(model, sc)
    _, _, K = linearised_matrices(model)
    U0 = np.zeros((model.nodes, 3))
    U0[1:-1] = spla.spsolve(K.tocsc(), wl.mean_force()[1:-1].reshape(-1)).reshape(-1, 3)
    return cable, model, wl, U0


class _Sum:
    def __init__(self, a, b):
        self.a, self.b = a, b

    def force(self, t, U, V):
        return self.a.force(t, U, V) + self.b.force(t, U, V)

    def velocity_jacobian(self, t, U, V):
        return self.b.velocity_jacobian(t, U, V)


def _both(model, wl, U0, V0, duration, tf, F, output_every):
    """CORE with relative-velocity drag, and the benchmark's linearised drag (modal path)."""
    from model.integrate import NodalLoad, simulate
    from model.linear_response import linear_trapezoid_response, trapezoid_modes

    dt = BenchmarkConfig().dt_s
    load = wl if F is None else _Sum(NodalLoad(tf, F), wl)
    core = simulate(
        model,
        load,
        duration,
        dt_s=dt,
        method="newmark",
        output_every=output_every,
        U0=U0,
        V0=V0,
        nonlinear=False,
    )
    F_lin = wl.linear_force_history(tf) + (0.0 if F is None else F)
    lin = linear_trapezoid_response(
        model,
        trapezoid_modes(model, dt, wl.aerodynamic_damping_blocks()),
        duration,
        force_t_s=tf,
        force_n=F_lin,
        output_every=output_every,
        U0=U0,
        V0=V0,
    )
    return core, lin


@pytest.mark.slow
def test_linearised_drag_damps_the_modes_like_relative_velocity_drag():
    """Free decay in a steady 15 m/s wind at 70°, C_D = 1.2 (the top of the range): the
    modal damping of the quasi-steady linearisation (−∂F/∂V at the mean wind) matches
    CORE's relative-velocity drag |W − V|(W − V) within 0.5 % for the first in-plane and
    out-of-plane modes, where the aerodynamic part is largest (measured: 1e-4)."""
    import scipy.linalg as sla

    from model.dynamics import linearised_matrices

    T = 20.0
    _, model, wl, U0 = _drag_case(15.0, 70.0, 0.0, T)
    M, _, K = linearised_matrices(model)
    m = M.diagonal()
    w2, phi = sla.eigh(K.toarray(), np.diag(m))
    picks = []
    for axis in (1, 2):  # first in-plane (y) and out-of-plane (z) mode
        j = next(
            j for j in range(20) if np.sum(phi[axis::3, j] ** 2) > 0.8 * np.sum(phi[:, j] ** 2)
        )
        picks.append(j)
    V0 = np.zeros((model.nodes, 3))
    for j in picks:
        V0[1:-1] += 0.05 * (phi[:, j] / np.max(np.abs(phi[:, j]))).reshape(-1, 3)
    tf = np.array([0.0, T + 1.0])
    core, lin = _both(model, wl, U0, V0, T, tf, None, 2)

    def zeta(U, V, j):
        q = (U[:, 1:-1] - U0[1:-1]).reshape(len(U), -1) @ (m * phi[:, j])
        qd = V[:, 1:-1].reshape(len(V), -1) @ (m * phi[:, j])
        E = 0.5 * (qd**2 + w2[j] * q**2)
        slope = np.polyfit(core.t_s, np.log(E), 1)[0]
        return -slope / (2 * math.sqrt(w2[j]))

    # no wind: the inherent Rayleigh damping only
    for j in picks:
        z_core, z_lin = zeta(core.U, core.V, j), zeta(lin.U, lin.V, j)
        z_inh = 0.5 * (0.03 / math.sqrt(w2[j]) + 5e-5 * math.sqrt(w2[j]))
        assert z_core > 1.5 * z_inh  # the wind damps noticeably...
        assert z_lin == pytest.approx(z_core, rel=0.005)  # ...and the same in both


@pytest.mark.slow
def test_linearised_drag_response_matches_relative_velocity_drag():
    """Turbulent wind (Kaimal, TI 15 %) + the benchmark's ambient forcing, 15 m/s at 90°:
    the sensor records of the linearised drag and CORE's nonlinear drag differ by less
    than 10 % of the wind-induced part of the record (the neglected u'² and parametric
    terms, O(TI)) and their RMS by less than 1 %."""
    from model.linear_response import linear_trapezoid_response, trapezoid_modes

    T = 30.0
    cfg = BenchmarkConfig()
    cable, model, wl, U0 = _drag_case(15.0, 90.0, 0.15, T)
    rng = np.random.default_rng(3)
    tf = np.arange(0.0, T + cfg.force_dt_s, cfg.force_dt_s)
    F = rng.standard_normal((tf.size, model.nodes, 3)) * cfg.force_n_per_node
    F[:, 0] = F[:, -1] = 0.0
    core, lin = _both(model, wl, U0, None, T, tf, F, 4)
    calm = linear_trapezoid_response(
        model, trapezoid_modes(model, cfg.dt_s), T, force_t_s=tf, force_n=F, output_every=4
    )
    # y, z at the sensor after 10 s, interpolated between nodes as Response.at
    x = cable.sensor_s_m / model.l0_m
    k, w = math.floor(x), x - math.floor(x)

    def at(X):
        return ((1 - w) * X[:, k] + w * X[:, k + 1])[600:, 1:]

    a_core, a_lin, a_calm = at(core.A), at(lin.A), at(calm.A)
    wind_part = np.std(a_lin - a_calm, axis=0)
    err = np.std(a_lin - a_core, axis=0)
    assert np.all(wind_part > 0.05 * np.std(a_core, axis=0))  # the wind matters here
    assert np.all(err < 0.10 * wind_part)
    assert np.std(a_lin, axis=0) == pytest.approx(np.std(a_core, axis=0), rel=0.01)


def test_day_climate_is_a_day_with_or_without_a_norte():
    from model.diagnosis.benchmark import day_climate

    cfg = BenchmarkConfig()
    days = [day_climate(cfg, np.random.default_rng(s)) for s in range(40)]
    again = day_climate(cfg, np.random.default_rng(0))
    assert np.array_equal(days[0].wind_speed_ms, again.wind_speed_ms)
    nortes = [d for d in days if d.norte_onset_h is not None]
    calm = [d for d in days if d.norte_onset_h is None]
    assert 10 <= len(nortes) <= 30  # probability 0.5
    for d in days:
        assert d.temperature_c.shape == (24,)
        assert 0.3 <= d.wind_speed_ms.min() and d.wind_speed_ms.max() <= 20.0
    # the diurnal swing: warmest in the afternoon, coolest before dawn (±6 °C)
    t = np.mean([d.temperature_c for d in calm], axis=0)
    assert 12 <= int(np.argmax(t)) <= 17 and 0 <= int(np.argmin(t)) <= 6
    assert t.max() - t.min() == pytest.approx(12.0, abs=2.0)
    # a norte: strong wind from another direction, a cooler hour after its onset
    for d in nortes:
        after = np.arange(24) >= d.norte_onset_h + 3
        if after.any():
            assert np.all(d.wind_speed_ms[after] > 6.0)
            assert np.all(d.wind_direction_deg[after] < 66.0)
    assert max(d.wind_speed_ms.max() for d in calm) < 13.0  # a sea breeze


def test_record_climate_of_a_day_is_the_day_climate():
    """The default (24 hourly blocks) and any set within one day keep day_climate's draws
    bit for bit: the records of the day benchmark do not change."""
    from model.diagnosis.benchmark import day_climate, record_climate

    for cfg in (BenchmarkConfig(), SMALL, BenchmarkConfig(n_blocks=3)):
        for seed in range(6):
            a = record_climate(cfg, np.random.default_rng(seed))
            b = day_climate(cfg, np.random.default_rng(seed))
            for x, y in zip(
                (a.temperature_c, a.wind_speed_ms, a.wind_direction_deg),
                (b.temperature_c, b.wind_speed_ms, b.wind_direction_deg),
                strict=True,
            ):
                assert np.array_equal(x, y)
            assert a.norte_onset_h == b.norte_onset_h


def test_multi_day_climate_has_its_own_weather_each_day_and_nortes_lasting_days():
    from model.diagnosis.benchmark import record_climate

    week = BenchmarkConfig(n_blocks=168)
    weeks = [record_climate(week, np.random.default_rng(s)) for s in range(30)]
    again = record_climate(week, np.random.default_rng(3))
    assert np.array_equal(weeks[3].wind_speed_ms, again.wind_speed_ms)  # seeded
    assert not np.array_equal(weeks[3].wind_speed_ms, weeks[4].wind_speed_ms)
    h = np.arange(168.0)
    n_events = []
    for w in weeks:
        assert w.temperature_c.shape == (168,)
        assert 0.3 <= w.wind_speed_ms.min() and w.wind_speed_ms.max() <= 20.0
        # the days are not one day repeated: their hourly winds differ
        days = w.wind_speed_ms.reshape(7, 24)
        assert not np.allclose(days[0], days[1])
        norte = np.zeros(168, bool)
        last_end = -np.inf
        for onset, end in w.norte_hours:
            assert last_end <= 24 * np.floor(onset / 24)  # sets in on a day not inside one
            assert 24.0 <= end - onset <= 72.0  # lasts 1-3 days
            inside = (h >= onset + 3) & (h <= end - 3)
            assert np.all(w.wind_speed_ms[inside] > 6.0)
            assert np.all(w.wind_direction_deg[inside] < 66.0)
            norte |= (h >= onset) & (h <= end)
            last_end = end
        n_events.append(len(w.norte_hours))
        if w.norte_hours:
            assert w.norte_onset_h == w.norte_hours[0][0]
        assert w.wind_speed_ms[~norte].max(initial=0.0) < 13.0  # a sea breeze between
        # the diurnal cycle every day (the norte's drop aside)
        t = w.temperature_c.reshape(7, 24)
        calm = ~norte.reshape(7, 24).any(axis=1)
        for d in np.flatnonzero(calm):
            assert 12 <= int(np.argmax(t[d])) <= 17
    # the season's rate: ≈ 0.13 nortes per calendar day, about one a week (some weeks
    # none, some two), and about a single day's fraction of windy hours (≈ 24 %)
    assert 0.6 <= np.mean(n_events) <= 1.3
    assert any(n == 0 for n in n_events) and any(n >= 2 for n in n_events)
    windy = np.mean([w.wind_speed_ms > 8.0 for w in weeks])
    assert 0.12 <= windy <= 0.40


def test_run_effects_runs_the_same_cases_as_the_whole_draw(monkeypatch):
    import model.diagnosis.benchmark as bm

    ran = []

    def fake(args):
        ran.append(args[0])
        c = args[0]
        return {
            "case_id": c.case_id,
            "effect": c.effect,
            "magnitude": c.magnitude,
            "named": "none",
            "correct": c.effect == "none",
            "shrink_pct": None,
        }

    monkeypatch.setattr(bm, "_run_case_star", fake)
    rep = bm.gap_benchmark(n_per_effect=3, seed=0, run_effects=["none", "damper"])
    whole = draw_cases(3, 0)
    assert ran == [c for c in whole if c.effect in ("none", "damper")]
    assert [r["case_id"] for r in rep["cases"]] == [0, 1, 2, 15, 16, 17]
    with pytest.raises(ModelInputError):
        bm.gap_benchmark(n_per_effect=1, effects=["none"], run_effects=["damper"])


def test_support_motion_is_continuous_across_blocks():
    """The deck's motion is one process for the day: no jump of the anchorage between
    blocks (a jump of ~1 mm would ring every cable mode at each block start)."""
    from scipy.signal import butter, sosfiltfilt

    from model.diagnosis.benchmark import simulate_case_records

    cfg = BenchmarkConfig(
        n_blocks=3, windows_per_block=1, window_s=8.0, force_n_per_node=0.0, noise_ms2=0.0
    )
    case = TruthCase(0, "support_excitation", 1.0, {"accel_rms_ms2": 0.03, "f_s_hz": 0.8}, 4)
    records, _, _ = simulate_case_records(case, cfg)
    a = np.concatenate([w[0][0] for w in records])  # y at the sensor, blocks back to back
    high = sosfiltfilt(butter(4, 4.0, "highpass", fs=cfg.sample_rate_hz, output="sos"), a)
    assert np.std(a) > 0.005  # the anchorage's motion reaches the sensor...
    assert np.std(high[60:-60]) < 0.02 * np.std(a)  # ...without ringing at block starts


def test_damper_near_the_anchorage_sits_on_the_first_interior_node():
    """a = 0.5-0.93 m is within half a segment of the anchorage at 51 nodes: the truth puts
    the dashpot where CORE snaps it (node 1), as the recovery table reports."""
    from model.diagnosis.benchmark import simulate_case_records, truth_effect_values
    from model.static import static_state

    cfg = BenchmarkConfig(n_blocks=1, windows_per_block=1, window_s=4.0, spinup_s=1.0)
    case = TruthCase(0, "damper", 0.5, {"c_ns_per_m": 1e5, "a_m": 0.6}, 3)
    records, _, _ = simulate_case_records(case, cfg)
    assert records[0][0].shape == (2, 240) and np.all(np.isfinite(records[0][0]))
    cable = benchmark_cable(cfg)
    # node 1 on the stretched chain, where the diagnosis's a lives (string_damper_eigen)
    S = static_state(cable).stretched_length_m
    assert truth_effect_values(case, cable)["a_m"] == pytest.approx(S / 50)


def _truth_pole_pairs(model, dt, blocks, n_max):
    """(ζ, out-of-plane energy fraction) of the truth's poles, pair n = 1..n_max in
    frequency order, each pair sorted (more in-plane, more out-of-plane)."""
    from model.linear_response import trapezoid_modes

    tm = trapezoid_modes(model, dt, blocks)
    th = model.cable.inclination_rad
    e_in = np.array([-math.sin(th), math.cos(th), 0.0])
    S = tm.shape_u.reshape(-1, 3, tm.poles.size)
    E_in = np.sum(np.abs(np.einsum("njk,j->nk", S, e_in)) ** 2, axis=0)
    E_out = np.sum(np.abs(S[:, 2, :]) ** 2, axis=0)
    frac = E_out / (E_in + E_out)
    zeta = -tm.poles.real / np.abs(tm.poles)
    order = np.argsort(np.abs(tm.poles))[: 2 * n_max].reshape(n_max, 2)
    order = np.take_along_axis(order, np.argsort(frac[order], axis=1), axis=1)
    return zeta[order], frac[order]


def test_aero_effect_model_against_the_truths_poles():
    """The effect model's ζ_a (the chord's inclination, ``e·C·e/(2mω)`` per plane) against
    the poles of the benchmark's truth (the 51-node chain with the linearised drag's 3×3
    blocks on its own per-node tangents; C_D = 1, 10 m/s), modes 1-6.

    Wind normal to the cable plane (90°): the planes are the wind's along and across
    directions, and each mode's added damping agrees within 0.5 % (measured ≤ 0.14 %).
    Oblique wind (45°, the norte's side of the drawn directions): the in- and out-of-plane
    modes of n ≥ 2 are degenerate (0.1 mHz apart against a bandwidth of ≈ 10 mHz), so the
    drag turns them to along and across the wind's normal projection U_n: their added
    damping is the closed form's eigenvalues ρC_D D|U_n|/(4πmf) and half that (within
    2 %; measured 1e-4), not the per-plane values. The pair's sum (the trace) is the
    effect model's within 0.5 % at every n (measured 1e-5); the effect model's plane
    values are ``(1 + cos²φ)/2`` of the out-of-plane pole and ``1 + sin²φ`` of the
    in-plane one (φ = 22.7° between U_n and z at 45° on this 24.8° chord: −7.5 %, +15 %).
    Kept, and only pinned here: the identification per axis does not follow the poles
    either (docs/diagnosis.md, *h/aero*).
    """
    from model.diagnosis import model_context
    from model.diagnosis.effects import RHO_AIR, aerodynamic_damping_ratio
    from model.diagnosis.features import ObservationSet
    from model.dynamics import build_model
    from model.wind import WindScenario, wind_load

    cfg = BenchmarkConfig()
    cable = benchmark_cable(cfg)
    ctx = model_context(cable, n_modes=cfg.n_modes, continuum=False)
    model = build_model(cable, rayleigh_alpha_per_s=0.03, rayleigh_beta_s=5e-5)
    n_max, U, C_D = 6, 10.0, 1.0
    z0, _ = _truth_pole_pairs(model, cfg.dt_s, None, n_max)
    n = np.repeat(np.arange(1, n_max + 1), 2)
    plane_out = np.tile([False, True], n_max)
    f = np.where(plane_out, ctx.f0_out[n - 1], ctx.f0_in[n - 1])
    th = ctx.inclination_rad
    for direction in (90.0, 45.0):
        sc = WindScenario(U_ms=U, direction_deg=direction, C_D=C_D, D_m=cfg.diameter_m, TI=0.0)
        z, frac = _truth_pole_pairs(
            model, cfg.dt_s, wind_load(model, sc).aerodynamic_damping_blocks(), n_max
        )
        truth = (z - z0).reshape(-1)  # (n, [in, out]) flattened like n, plane_out
        unused = ("f_std_hz", "zeta", "zeta_std", "zeta_upper", "zeta_ml", "zeta_upper95")
        unused += ("zeta_lower95", "temperature_c")
        obs = ObservationSet(
            window=np.zeros(n.size, int),
            n=n,
            plane_out=plane_out,
            axis=np.where(plane_out, "z", "y"),
            f_hz=f,
            wind_ms=np.full(n.size, U),
            wind_dir_deg=np.full(n.size, direction),
            start_s=np.zeros(1),
            n_windows=1,
            **dict.fromkeys(unused, np.full(n.size, np.nan)),
        )
        model_z = aerodynamic_damping_ratio(obs, f, C_D, cfg.diameter_m, ctx.m_kg_per_m, th)
        pair = lambda v: v.reshape(n_max, 2).sum(axis=1)  # noqa: E731
        assert pair(truth) == pytest.approx(pair(model_z), rel=5e-3)  # the trace
        if direction == 90.0:
            assert truth == pytest.approx(model_z, rel=5e-3)
            assert np.all(frac[:, 1] > 0.99) and np.all(frac[:, 0] < 0.01)
            continue
        t = math.radians(direction)
        Un = U * math.hypot(math.sin(t), math.cos(t) * math.sin(th))
        along = RHO_AIR * C_D * cfg.diameter_m * Un / (4 * math.pi * ctx.m_kg_per_m * f[1::2])
        deg = slice(1, None)  # n >= 2: degenerate pairs
        assert truth[1::2][deg] == pytest.approx(along[deg], rel=0.02)  # along U_n
        assert truth[0::2][deg] == pytest.approx(along[deg] / 2, rel=0.02)  # across
        phi = math.atan2(math.cos(t) * math.sin(th), math.sin(t))
        assert np.all(frac[deg, 1] == pytest.approx(math.cos(phi) ** 2, abs=0.02))
        # the effect model's per-plane values: (1 + cos²φ)/2 and (1 + sin²φ) of the poles
        assert model_z[1::2][deg] / truth[1::2][deg] == pytest.approx(
            (1 + math.cos(phi) ** 2) / 2, rel=0.02
        )
        assert model_z[0::2][deg] / truth[0::2][deg] == pytest.approx(
            1 + math.sin(phi) ** 2, rel=0.02
        )
