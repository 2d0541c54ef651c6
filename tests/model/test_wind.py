"""Wind: spectra, coherence, synthesis, drag with relative velocity, scenario SPEC."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from model.cable import preset
from model.errors import ModelInputError
from model.wind import (
    WindLoad,
    WindScenario,
    cable_tangents,
    davenport_coherence,
    drag_force,
    drag_jacobian,
    kaimal_psd,
    parse_scenario_spec,
    scenario_from_conditions,
    scenario_from_mapping,
    scenario_to_dict,
    scenario_to_spec,
    synthesise_turbulence,
    tributary_lengths,
    turbulence_psd,
    von_karman_psd,
)


def chord_nodes(n: int = 21) -> np.ndarray:
    """Straight chord of the preset cable, (n, 3)."""
    c = preset("papaloapan-sh7-c12")
    s = np.linspace(0.0, 1.0, n)
    return np.stack([c.L_m * s, c.R_m * s, np.zeros(n)], axis=1)


# ---------------------------------------------------------------- spectra
@pytest.mark.parametrize("fn", [kaimal_psd, von_karman_psd])
def test_spectra_integrate_to_the_variance(fn):
    val, _ = integrate.quad(lambda f: fn(f, 12.0, 1.8, 100.0), 0, np.inf, limit=200)
    assert val == pytest.approx(1.8**2, rel=1e-4)


def test_kaimal_and_von_karman_share_the_high_frequency_limit():
    # Wind Energy Handbook: same inertial range when L_kaimal = 2.329 L_vk
    f = np.array([20.0, 50.0])
    ratio = kaimal_psd(f, 10.0, 1.0, 2.329 * 80.0) / von_karman_psd(f, 10.0, 1.0, 80.0)
    assert ratio == pytest.approx([1.0, 1.0], rel=0.02)


def test_coherence_is_one_on_the_diagonal_and_decays_with_distance():
    X = chord_nodes(5)
    g = davenport_coherence(np.array([0.0, 0.5]), X, 10.0, direction_deg=90.0)
    assert g.shape == (2, 5, 5)
    np.testing.assert_allclose(g[0], 1.0)
    np.testing.assert_allclose(np.diag(g[1]), 1.0)
    assert g[1, 0, 1] > g[1, 0, 2] > g[1, 0, 4]
    # wind normal to the x-y plane: lateral separation = Δx, vertical = Δy
    dx, dy = X[1, 0] - X[0, 0], X[1, 1] - X[0, 1]
    expect = math.exp(-0.5 * math.hypot(10 * dy, 7 * dx) / 10.0)
    assert g[1, 0, 1] == pytest.approx(expect, rel=1e-12)


# ---------------------------------------------------------------- synthesis
def test_synthesis_first_point_has_the_target_spectrum_exactly():
    sc = WindScenario(U_ms=12.0, TI=0.15, duration_s=120.0, f_max_hz=5.0)
    t, u = synthesise_turbulence(chord_nodes(11), sc, 20.0, seed=1)
    assert u.shape == (len(t), 11)
    # first Cholesky row is (1, 0, ...): deterministic amplitudes
    spec = np.fft.rfft(u[:, 0]) / len(t)
    f = np.arange(len(spec)) / sc.duration_s
    use = (f > 0) & (f <= sc.f_max_hz)
    np.testing.assert_allclose(
        2 * np.abs(spec[use]) ** 2 * sc.duration_s, turbulence_psd(f[use], sc), rtol=1e-9
    )
    assert np.var(u[:, 0]) == pytest.approx(np.sum(turbulence_psd(f[use], sc)) / 120.0, rel=1e-9)


def test_synthesis_reproduces_the_spectrum_and_coherence_on_average():
    X = chord_nodes(9)
    sc = WindScenario(U_ms=10.0, TI=0.2, duration_s=200.0, f_max_hz=2.0, spectrum="vonkarman")
    psd_ratio, coh = [], []
    fbands = [(0.1, 0.3), (0.3, 0.6), (0.6, 1.0)]
    sxy = {b: 0j for b in fbands}
    sxx = {b: 0.0 for b in fbands}
    syy = {b: 0.0 for b in fbands}
    for seed in range(12):
        t, u = synthesise_turbulence(X, sc, 10.0, seed=seed)
        Z = np.fft.rfft(u, axis=0) / len(t)
        f = np.arange(Z.shape[0]) / sc.duration_s
        target = turbulence_psd(f, sc)
        band = (f > 0.05) & (f < 2.0)
        psd_ratio.append(
            np.mean(2 * np.abs(Z[band, 4]) ** 2 * sc.duration_s) / np.mean(target[band])
        )
        for lo, hi in fbands:
            m = (f >= lo) & (f < hi)
            sxy[(lo, hi)] += np.sum(Z[m, 2] * np.conj(Z[m, 4]))
            sxx[(lo, hi)] += np.sum(np.abs(Z[m, 2]) ** 2)
            syy[(lo, hi)] += np.sum(np.abs(Z[m, 4]) ** 2)
    assert np.mean(psd_ratio) == pytest.approx(1.0, abs=0.12)
    for lo, hi in fbands:
        est = abs(sxy[(lo, hi)]) / math.sqrt(sxx[(lo, hi)] * syy[(lo, hi)])
        fm = np.linspace(lo, hi, 50)
        target = np.mean(davenport_coherence(fm, X[[2, 4]], 10.0)[:, 0, 1])
        coh.append((est, target))
        assert est == pytest.approx(target, abs=0.08)
    # the estimated coherence decreases with frequency like the target
    assert coh[0][0] > coh[1][0] > coh[2][0]


def test_synthesis_is_seeded_and_validates_its_rate():
    sc = WindScenario(duration_s=10.0, f_max_hz=5.0)
    a = synthesise_turbulence(chord_nodes(4), sc, 20.0, seed=3)[1]
    b = synthesise_turbulence(chord_nodes(4), sc, 20.0, seed=3)[1]
    c = synthesise_turbulence(chord_nodes(4), sc, 20.0, seed=4)[1]
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    with pytest.raises(ModelInputError, match="sample_rate_hz"):
        synthesise_turbulence(chord_nodes(4), sc, 8.0)
    with pytest.raises(ModelInputError, match="positions_m"):
        synthesise_turbulence(np.zeros((4, 2)), sc, 20.0)


# ---------------------------------------------------------------- drag
def test_drag_is_eq30_on_the_normal_component():
    X = chord_nodes(3)
    tan = cable_tangents(X)
    k = np.full(3, 0.5)  # ½ ρ C_D D ℓ
    W = np.tile([0.0, 0.0, 10.0], (3, 1))  # normal to the cable
    F = drag_force(W, np.zeros_like(W), tan, k)
    np.testing.assert_allclose(F[:, 2], 0.5 * 100.0)
    # wind along the cable axis: no drag
    Wax = 10.0 * tan
    np.testing.assert_allclose(drag_force(Wax, np.zeros_like(W), tan, k), 0.0, atol=1e-12)
    # horizontal wind along x: only the part normal to the inclined cable acts
    Wx = np.tile([10.0, 0.0, 0.0], (3, 1))
    Fx = drag_force(Wx, np.zeros_like(W), tan, k)
    sin_t = math.sin(math.atan2(X[-1, 1], X[-1, 0]))
    assert np.linalg.norm(Fx[1]) == pytest.approx(0.5 * (10 * sin_t) ** 2, rel=1e-9)
    assert abs(np.dot(Fx[1], tan[1])) < 1e-9


def test_drag_jacobian_matches_finite_differences_and_gives_aero_damping():
    rng = np.random.default_rng(0)
    X = chord_nodes(5)
    tan = cable_tangents(X)
    k = rng.uniform(0.1, 1.0, 5)
    W = np.tile([1.0, 0.5, 12.0], (5, 1))
    V = rng.normal(0, 0.3, (5, 3))
    J = drag_jacobian(W, V, tan, k, full=True)
    Jd = drag_jacobian(W, V, tan, k)
    h = 1e-6
    for d in range(3):
        dV = np.zeros_like(V)
        dV[:, d] = h
        num = (drag_force(W, V + dV, tan, k) - drag_force(W, V - dV, tan, k)) / (2 * h)
        np.testing.assert_allclose(num, J[:, :, d], rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(Jd[:, d], J[:, d, d], rtol=1e-12)
    assert np.all(Jd <= 0)
    # about the mean wind U normal to the cable: along-wind ρ C_D D U ℓ = 2kU, across kU
    W0 = np.tile([0.0, 0.0, 12.0], (5, 1))
    C = -drag_jacobian(W0, np.zeros_like(W0), tan, k, full=True)
    np.testing.assert_allclose(C[:, 2, 2], 2 * k * 12.0, rtol=1e-12)
    n_in = np.cross(tan[2], [0.0, 0.0, 1.0])
    assert n_in @ C[2] @ n_in == pytest.approx(k[2] * 12.0, rel=1e-12)
    assert tan[2] @ C[2] @ tan[2] == pytest.approx(0.0, abs=1e-12)


def test_relative_velocity_damps_a_moving_cable():
    X = chord_nodes(11)
    sc = WindScenario(time="constant", U_ms=10.0, duration_s=5.0)
    load = WindLoad(X, sc, C_D=1.2, D_m=0.16)
    zero = np.zeros_like(X)
    F0 = load.force(1.0, zero, zero)
    Vz = np.zeros_like(X)
    Vz[:, 2] = 1.0  # moving downwind: less drag
    F1 = load.force(1.0, zero, Vz)
    assert np.all(F1[1:-1, 2] < F0[1:-1, 2])
    # ½ ρ C_D D ℓ U² per node
    ell = tributary_lengths(X)
    np.testing.assert_allclose(F0[:, 2], 0.5 * 1.225 * 1.2 * 0.16 * ell * 100.0, rtol=1e-12)
    np.testing.assert_allclose(load.mean_force(), F0, rtol=1e-12)
    blocks = load.aerodynamic_damping_blocks()
    np.testing.assert_allclose(blocks[:, 2, 2], 1.225 * 1.2 * 0.16 * ell * 10.0, rtol=1e-12)


def test_time_behaviours_and_direction():
    X = chord_nodes(5)
    zero = np.zeros_like(X)
    inst = WindLoad(X, WindScenario(time="instantaneous", pulse_s=0.5), C_D=1.0, D_m=0.1)
    assert np.any(inst.force(0.2, zero, zero)) and not np.any(inst.force(0.6, zero, zero))
    grow = WindLoad(X, WindScenario(time="growing", rise_s=10.0, U_ms=20.0), C_D=1.0, D_m=0.1)
    assert grow.mean_speed(5.0) == pytest.approx(10.0) and grow.mean_speed(20.0) == 20.0
    swing = WindScenario(time="constant", direction_amplitude_deg=30, direction_period_s=8)
    sw = WindLoad(X, swing, C_D=1.0, D_m=0.1)
    assert sw.direction_deg(2.0) == pytest.approx(120.0) and swing.direction_dynamics == "variable"
    back = WindLoad(X, WindScenario(time="constant", sense=-1), C_D=1.0, D_m=0.1)
    assert np.all(back.force(0.0, zero, zero)[1:-1, 2] < 0)
    fl = WindLoad(X, WindScenario(duration_s=20.0, f_max_hz=4.0), C_D=1.0, D_m=0.1)
    speeds = np.array([fl.wind_velocity(t)[2, 2] for t in np.linspace(0, 19.9, 400)])
    assert speeds.std() > 0.5 and abs(speeds.mean() - 10.0) < 2.0
    assert fl.velocity_jacobian(0.0, zero, zero).shape == X.shape


def test_point_load():
    X = chord_nodes(11)
    zero = np.zeros_like(X)
    sc = parse_scenario_spec("constant,load=point,F=500,s=40,dir=90")
    load = WindLoad(X, sc, C_D=1.2, D_m=0.1)
    F = load.force(0.0, zero, zero)
    assert F[:, 2].sum() == pytest.approx(500.0) and np.count_nonzero(F) == 1
    assert load.velocity_jacobian(0.0, zero, zero) is None
    p = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(X, axis=0), axis=1))])
    assert load.point_node == int(np.argmin(np.abs(p - 40.0)))
    with pytest.raises(ModelInputError, match="beyond the cable"):
        WindLoad(X, sc.with_(s_m=500.0), C_D=1.2, D_m=0.1)
    gust = WindLoad(X, sc.with_(time="fluctuating", duration_s=10.0), C_D=1.2, D_m=0.1)
    vals = [gust.force(t, zero, zero)[load.point_node, 2] for t in np.linspace(0, 9, 50)]
    assert np.std(vals) > 0


@pytest.mark.parametrize(
    "spec",
    [
        "fluctuating,U=12,TI=0.1,duration=20,fmax=4",
        "fluctuating,U=12,TI=0.1,duration=20,fmax=4,dirvar=30,dirperiod=8",
        "fluctuating,U=12,TI=0.1,duration=20,fmax=4,dir=40,sense=-",
    ],
)
def test_linearised_forcing_differs_from_the_drag_by_the_square_of_the_gust(spec):
    """Screening forcing: exact drag at rest minus k|Pe|Pe u², at every time and direction."""
    X = chord_nodes(9)
    load = WindLoad(X, parse_scenario_spec(spec), C_D=1.2, D_m=0.1)
    t = np.linspace(0.0, 19.9, 97)
    lin = load.linear_force_history(t)
    exact = load.force_history(t)  # ½ρC_D D ℓ |P W| P W with W = (U + u) e(t)
    u = np.stack([load._fluct(float(ti)) for ti in t])
    e = np.stack([load._unit(float(ti)) for ti in t])
    tau = cable_tangents(X)
    Pe = e[:, None, :] - np.einsum("tj,nj->tn", e, tau)[:, :, None] * tau[None]
    quad = (
        load.k[None, :, None] * np.linalg.norm(Pe, axis=2, keepdims=True) * Pe * u[..., None] ** 2
    )
    np.testing.assert_allclose(lin, exact - quad, rtol=1e-9, atol=1e-9)
    if "dirvar" in spec:  # the swing is in the forcing (it was once frozen at t = 0, dir = 90°:
        # no x force at all); ±30° gives |e_x| up to ½, |Pe_x| = |e_x| sin²θ of the chord
        assert np.ptp(lin[:, 4, 0]) > 0.1 * np.abs(lin[:, 4, 2]).max()


# ---------------------------------------------------------------- SPEC
def test_spec_parses_and_round_trips():
    sc = parse_scenario_spec("fluctuating,U=12,TI=0.15,dir=90,duration=60")
    assert (sc.time, sc.U_ms, sc.TI, sc.direction_deg, sc.duration_s) == (
        "fluctuating", 12.0, 0.15, 90.0, 60.0,
    )  # fmt: skip
    full = parse_scenario_spec(
        "growing,U=25,rise=30,sense=-,dirvar=10,dirperiod=20,spectrum=von-karman,Lu=150,"
        "cv=8,cl=6,fmax=6,rho=1.2,CD=0.8,D=0.16,seed=7"
    )
    assert full.sense == -1 and full.spectrum == "vonkarman" and full.C_D == 0.8
    assert parse_scenario_spec(scenario_to_spec(full)) == full
    assert scenario_to_dict(full)["spec"] == scenario_to_spec(full)
    assert scenario_from_mapping({"time": "constant", "U": 20}).U_ms == 20.0


@pytest.mark.parametrize(
    "spec, match",
    [
        ("", "non-empty"),
        ("gusty,U=3", "KEY=VALUE"),
        ("constant,U=abc", "U: must be a number"),
        ("constant,U=-1", "U: must be"),
        ("constant,speed=3", "unknown key"),
        ("constant,U=3,U=4", "given twice"),
        ("fluctuating,TI=2", "TI"),
        ("constant,load=point", "F"),
        ("constant,sense=up", "sense"),
        ("constant,spectrum=dryden", "spectrum"),
        ("constant,duration=0", "duration"),
        ("constant,seed=1.5", "seed: must be an integer"),
        ("fluctuating,seed=-1", "seed: must be an integer >= 0"),
        ("constant,dir=inf", "dir"),
        ("constant,rise=0", "rise"),
        ("constant,U=101", "U: must be <= 100"),
    ],
)
def test_spec_errors_name_the_key(spec, match):
    with pytest.raises(ModelInputError, match=match) as info:
        parse_scenario_spec(spec)
    assert info.value.field == "scenario"


def test_scenario_from_stored_conditions():
    cond = [
        {"wind_speed_ms": 4.0, "wind_direction_deg": 80.0},
        {"wind_speed_ms": 11.0, "wind_direction_deg": 100.0},
        {"temperature_c": 20.0},
        {"wind_speed_ms": 7.0, "wind_direction_deg": 90.0},
    ]
    d = scenario_from_conditions(cond)
    assert d.U_ms == 11.0 and d.direction_deg == 100.0 and d.time == "fluctuating"
    assert 0 < d.direction_amplitude_deg < 20
    r = scenario_from_conditions(cond, mode="replay", segment_s=10.0)
    assert r.duration_s == 30.0 and len(r.speed_history) == 3
    load = WindLoad(chord_nodes(5), r.with_(time="constant"), C_D=1.0, D_m=0.1)
    assert load.mean_speed(15.0) == pytest.approx(11.0)
    assert load.direction_deg(25.0) == pytest.approx(90.0)
    with pytest.raises(ModelInputError, match="wind speed"):
        scenario_from_conditions([{"temperature_c": 3.0}])
    with pytest.raises(ModelInputError, match="mode"):
        scenario_from_conditions(cond, mode="typical")


# ---------------------------------------------------------------- in CORE's integrator
def _mode1_out_of_plane(model, amplitude):
    U0 = np.zeros((model.nodes, 3))
    U0[:, 2] = amplitude * np.sin(np.pi * model.p_m / model.p_m[-1])
    return U0


def _decay_ratio(z, t, f1):
    """Damping ratio from the peaks of a decaying oscillation (log decrement, least squares)."""
    from scipy.signal import find_peaks

    z = z - np.mean(z[len(z) // 2 :])
    idx, _ = find_peaks(np.abs(z), distance=int(0.4 / f1 / (t[1] - t[0])))
    slope = np.polyfit(t[idx], np.log(np.abs(z[idx])), 1)[0]
    return -slope / (2 * np.pi * f1)


def test_relative_velocity_drag_gives_the_aerodynamic_damping_in_the_time_domain():
    """ζ_a = ρ C_D D U / (4π m f₁) along the wind (REFERENCES.md §1.4), from eq. 30 alone."""
    from model.dynamics import build_model, linearised_matrices
    from model.integrate import simulate
    from model.modes import modes
    from model.wind import wind_load

    cable = preset("papaloapan-sh7-c12")
    model = build_model(cable, nodes=41, c_node_kg_per_s=0.0)
    f1 = modes(cable, 1, model=model).frequencies("out")[0]
    U = 25.0
    zeta = {}
    for speed in (0.0, U):
        sc = WindScenario(time="constant", U_ms=speed, duration_s=12.0)
        load = wind_load(model, sc)
        _, _, K = linearised_matrices(model)
        import scipy.sparse.linalg as spla

        static = np.zeros((model.nodes, 3))
        static[1:-1] = spla.spsolve(K.tocsc(), load.mean_force()[1:-1].ravel()).reshape(-1, 3)
        r = simulate(model, load, 12.0, dt_s=0.004, U0=static + _mode1_out_of_plane(model, 0.01))
        zeta[speed] = _decay_ratio(r.U[:, 20, 2], r.t_s, f1)
    expected = 1.225 * 1.2 * cable.diameter_m * U / (4 * np.pi * cable.m_kg_per_m * f1)
    # measured 0.389 % against 0.389 %; 3 % allows for the decay fit over 12 s
    assert zeta[U] - zeta[0.0] == pytest.approx(expected, rel=0.03)


def test_a_constant_wind_step_oscillates_about_the_static_deflection():
    import scipy.sparse.linalg as spla

    from model.dynamics import build_model, linearised_matrices
    from model.integrate import simulate
    from model.wind import wind_load

    cable = preset("papaloapan-sh7-c12")
    model = build_model(cable, nodes=41)
    load = wind_load(model, WindScenario(time="constant", U_ms=20.0, duration_s=8.0))
    _, _, K = linearised_matrices(model)
    static_mid = spla.spsolve(K.tocsc(), load.mean_force()[1:-1].ravel()).reshape(-1, 3)[19, 2]
    r = simulate(model, load, 8.0, dt_s=0.01)
    z = r.U[:, 20, 2]
    assert np.mean(z[len(z) // 4 :]) == pytest.approx(static_mid, rel=0.1)
    assert static_mid < z.max() <= 2.0 * static_mid  # a suddenly applied load: at most twice
    grow = wind_load(model, WindScenario(time="growing", U_ms=20.0, rise_s=6.0, duration_s=8.0))
    rg = simulate(model, grow, 8.0, dt_s=0.01)
    assert rg.U[:, 20, 2].max() < 1.1 * static_mid  # a slow ramp: no overshoot
