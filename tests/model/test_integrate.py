"""Time integration: rest, RK4 vs HHT, order, energy, free decay, Table 3, support motion."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from model.dynamics import SupportMotion, build_model, parse_damper_spec
from model.errors import ModelInputError
from model.integrate import (
    NO_LOAD,
    NodalLoad,
    mechanical_energy,
    rk4_stable_step,
    simulate,
)
from model.modes import modes


def ramped_load(model, duration, w0=20.0, where=0.5, width=0.3, dt=0.01):
    """A distributed load [N/m] in z (and -0.3 of it in y), ramped on over 1 s, fluctuating."""
    t = np.arange(0.0, duration + dt / 2, dt)
    s = model.p_m / model.p_m[-1]
    ramp = np.where(t < 1.0, 0.5 - 0.5 * np.cos(np.pi * t), 1.0)
    w = w0 * ramp * (1 + 0.3 * np.sin(2 * np.pi * 0.2 * t) + 0.2 * np.sin(2 * np.pi * 1.1 * t + 1))
    shape = np.exp(-(((s - where) / width) ** 2))
    F = np.zeros((t.size, model.nodes, 3))
    F[:, :, 2] = w[:, None] * model.l0_m * shape[None]
    F[:, :, 1] = -0.3 * F[:, :, 2]
    return NodalLoad(t, F)


def test_at_rest_stays_at_rest_and_reactions_equal_catenary(model):
    st = model.static
    for method in ("hht", "rk4"):
        r = simulate(model, None, 0.2, method=method)
        assert np.max(np.abs(r.U)) == 0.0
        assert np.max(np.abs(r.A)) == 0.0
        # chain discretisation error < 1e-6 (DESIGN.md: H, V of the catenary)
        assert_allclose(r.reaction_lower_n[-1, :2], [st.H_n, st.V_lower_n], rtol=1e-6)
        assert_allclose(r.reaction_upper_n[-1, :2], [-st.H_n, -st.V_upper_n], rtol=1e-6)
        assert_allclose(r.tension_n[-1], model.segment_tension_n, rtol=1e-12)
        # total reaction carries the whole weight
        W = model.mass_kg.sum() * 9.80665
        assert_allclose(r.reaction_lower_n[-1, 1] + r.reaction_upper_n[-1, 1], -W, rtol=1e-9)


def test_hht_matches_fine_rk4_and_is_second_order(cable):
    m = build_model(cable, nodes=51)
    load = ramped_load(m, 2.0)
    ref = simulate(m, load, 2.0, dt_s=0.005, method="rk4")
    assert ref.substeps > 5  # the axial waves force substeps of ~0.5 ms at 51 nodes
    errs = []
    for dt in (0.01, 0.005):
        r = simulate(m, load, 2.0, dt_s=dt, method="hht")
        k = round(dt / 0.005)
        errs.append(np.max(np.abs(r.U - ref.U[::k])) / np.max(np.abs(ref.U)))
        if dt == 0.005:
            # stated tolerance: displacement within 0.1 % of its peak at dt = 5 ms,
            # dynamic tension within 1 % of its peak
            assert errs[-1] < 1e-3
            dT = ref.tension_n - m.segment_tension_n
            assert np.max(np.abs(r.tension_n - ref.tension_n)) < 1e-2 * np.max(np.abs(dT))
    assert 3.0 < errs[0] / errs[1] < 5.0  # second order


def test_newmark_conserves_energy_rk4_nearly(cable):
    m = build_model(cable, nodes=51, c_node_kg_per_s=0.0)
    ms = modes(cable, 2, model=m)
    # large amplitudes (5 cm and 3 cm): the nonlinear stretch matters
    U0 = 0.05 * ms.mode("out", 1).shape + 0.03 * ms.mode("in", 2).shape
    # stated tolerances on |E(2 s)/E(0) - 1| (measured: 1e-6, 1.7e-6, 3e-4)
    for method, tol in (("newmark", 1e-5), ("rk4", 1e-5), ("hht", 2e-3)):
        r = simulate(m, None, 2.0, dt_s=0.005, method=method, U0=U0)
        E = np.array([mechanical_energy(m, r.U[k], r.V[k]) for k in range(0, r.t_s.size, 10)])
        assert abs(E[-1] / E[0] - 1) < tol, method
        assert np.max(np.abs(E / E[0] - 1)) < max(tol, 1e-5), method


def test_free_decay_damping_equals_complex_mode(cable):
    d = parse_damper_spec("s=1.87,c=1.6e5")
    m = build_model(cable, dampers=d, c_node_kg_per_s=0.0)
    mo = modes(cable, 1, model=m).mode("out", 1)
    z, f = mo.damping_ratio, mo.frequency_hz
    lam = complex(-z * 2 * math.pi * f / math.sqrt(1 - z * z), 2 * math.pi * f)
    phi = 1e-3 * mo.shape  # exact complex mode: the free decay is that mode alone
    for method in ("newmark", "hht"):
        r = simulate(m, None, 6.0, dt_s=0.005, method=method, U0=phi.real, V0=(lam * phi).real)
        q = r.U[:, 50, 2]
        i = np.where((q[1:-1] > q[:-2]) & (q[1:-1] > q[2:]))[0] + 1
        y0, y1, y2 = q[i - 1], q[i], q[i + 1]
        off = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
        peaks = y1 - 0.25 * (y0 - y2) * off
        tp = r.t_s[i] + off * 0.005
        slope = np.polyfit(tp, np.log(peaks), 1)[0]
        fd = 1 / np.mean(np.diff(tp))
        zeta = -slope / math.hypot(slope, 2 * math.pi * fd)
        # stated tolerance: 0.5 % of ζ (measured -0.04 %), frequency 0.1 %
        assert_allclose(zeta, z, rtol=5e-3)
        assert_allclose(fd, f, rtol=1e-3)


def test_table3_convergence_with_nodes(cable):
    """Norm differences 101→201 and 201→401 nodes fall by ≈ 4 (second-order FD), like Table 3.

    The seed's dashpot is per node; to compare discretisations the damping per unit
    length is held (7.8 kg/s at 101 nodes, scaled by the segment length).
    """
    res = {}
    for N in (101, 201, 401):
        m = build_model(cable, nodes=N, c_node_kg_per_s=7.8 * 100 / (N - 1))
        r = simulate(m, ramped_load(m, 2.5, where=0.3, width=0.2), 2.5, dt_s=0.005)
        res[N] = np.stack([r.at(q * cable.L0_m, "U")[:, 2] for q in (0.25, 0.5, 0.75)])
    d1 = np.linalg.norm(res[101] - res[201], axis=1) / np.linalg.norm(res[201], axis=1)
    d2 = np.linalg.norm(res[201] - res[401], axis=1) / np.linalg.norm(res[401], axis=1)
    assert np.all(d1 < 1e-3)  # Table 3 had 0.1 %
    assert_allclose(d1 / d2, 4.0, rtol=0.1)


def test_nonlinear_equals_linear_at_small_amplitude_and_stiffens_at_large(cable):
    m = build_model(cable, nodes=51, c_node_kg_per_s=0.0)
    shape = modes(cable, 1, model=m).mode("out", 1).shape
    small = [simulate(m, None, 1.0, U0=1e-4 * shape, nonlinear=nl).U for nl in (True, False)]
    assert np.max(np.abs(small[0] - small[1])) < 1e-4 * 1e-4
    # large amplitude: the mean tension rises with the square of the amplitude
    r = simulate(m, None, 1.0, U0=0.5 * shape)
    lin = simulate(m, None, 1.0, U0=0.5 * shape, nonlinear=False)
    assert np.mean(r.tension_n[:, 25]) > m.segment_tension_n[25] + 100.0
    assert abs(np.mean(lin.tension_n[:, 25]) - m.segment_tension_n[25]) < 0.2 * abs(
        np.mean(r.tension_n[:, 25]) - m.segment_tension_n[25]
    )


def test_large_amplitude_hardening_follows_kirchhoff_carrier(cable):
    """The exact stretch stiffens a large out-of-plane mode-1 vibration as Duffing predicts."""
    from model.theory import large_amplitude_shift

    m = build_model(cable, nodes=51, c_node_kg_per_s=0.0)
    shape = modes(cable, 1, model=m).mode("out", 1).shape

    def freq(a):
        r = simulate(m, None, 4.0, dt_s=0.0025, method="newmark", U0=a * shape)
        z = r.U[:, 25, 2]
        i = np.where((z[:-1] < 0) & (z[1:] >= 0))[0]
        tc = r.t_s[i] - z[i] * (r.t_s[i + 1] - r.t_s[i]) / (z[i + 1] - z[i])
        return 1 / np.mean(np.diff(tc))

    f0 = freq(1e-3)
    shift = freq(0.5) / f0 - 1  # +0.75 % at 0.5 m
    pred = large_amplitude_shift(1, 0.5, m.EA_n, m.static.mean_tension_n, m.stretched_length_m)
    assert_allclose(shift, pred[0], rtol=0.02)  # measured 0.5 % (101 nodes, 8 s)


def test_velocity_dependent_load_is_damping(cable):
    """F = -c V (a linear drag with its Jacobian) acts exactly as the nodal dashpot c."""
    m0 = build_model(cable, nodes=51, c_node_kg_per_s=0.0)
    m1 = build_model(cable, nodes=51, c_node_kg_per_s=50.0)

    class Drag:
        def force(self, t, U, V):
            return -50.0 * V

        def velocity_jacobian(self, t, U, V):
            return np.full_like(V, -50.0)

    U0 = 0.01 * modes(cable, 1, model=m0).mode("out", 1).shape
    a = simulate(m0, Drag(), 1.0, U0=U0)
    b = simulate(m1, None, 1.0, U0=U0)
    assert_allclose(a.U, b.U, atol=1e-6 * 0.01)  # Newton tolerance: 1e-6 of the amplitude


def test_support_motion_slow_rigid_rotation(cable):
    m = build_model(cable, nodes=51, c_node_kg_per_s=0.0)
    t = np.linspace(0.0, 4.0, 401)
    dz = 0.01 * np.where(t < 2.0, 0.5 - 0.5 * np.cos(np.pi * t / 2.0), 1.0)
    lower = np.zeros((t.size, 3))
    lower[:, 2] = dz
    r = simulate(m, None, 4.0, support=SupportMotion(t_s=t, lower_m=lower))
    # the lower anchorage follows the prescribed motion exactly
    assert_allclose(r.U[:, 0, 2], np.interp(r.t_s, t, dz), atol=1e-15)
    # after the slow move the cable hangs on the new chord: U_z ≈ 1 cm (1 - p/L0) ± dynamics
    s = m.p_m / m.p_m[-1]
    assert np.max(np.abs(r.U[-1, :, 2] - 0.01 * (1 - s))) < 1.5e-3
    # the lateral reaction tilts with the chord: ≈ -T δ/L on the lower anchorage
    Rz = np.mean(r.reaction_lower_n[-100:, 2])
    assert_allclose(Rz, -m.static.mean_tension_n * 0.01 / m.stretched_length_m, rtol=0.15)


def test_response_at_and_progress(model):
    seen = []
    r = simulate(model, ramped_load(model, 0.5), 0.5, output_every=2, progress=seen.append)
    assert r.t_s.size == 51 and seen[-1] == pytest.approx(1.0) and len(seen) >= 50
    i, w = 2, 2.0 / model.l0_m - 2
    assert_allclose(r.at(2.0, "U"), (1 - w) * r.U[:, i] + w * r.U[:, i + 1])
    with pytest.raises(ModelInputError):
        r.at(2.0, "X")
    with pytest.raises(ModelInputError):
        r.at(1e3)


def test_rk4_stable_step_is_axial(model):
    h = rk4_stable_step(model)
    w_axial_max = 2 * math.sqrt(model.EA_n / model.l0_m / model.mass_kg[1])
    assert 0.9 * 2.785 / w_axial_max < h <= 2.785 / w_axial_max


def test_no_load_and_nodal_load_interpolation(model):
    Z = np.zeros((model.nodes, 3))
    assert np.all(NO_LOAD.force(0.0, Z, Z) == 0)
    F = np.zeros((2, model.nodes, 3))
    F[1, 5, 2] = 10.0
    load = NodalLoad(np.array([0.0, 1.0]), F)
    assert load.force(0.25, Z, Z)[5, 2] == pytest.approx(2.5)
    assert load.force(5.0, Z, Z)[5, 2] == pytest.approx(10.0)
    assert load.velocity_jacobian(0.0, Z, Z) is None


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"method": "euler"}, "method"),
        ({"dt_s": 0.0}, "dt_s"),
        ({"duration_s": -1.0}, "duration_s"),
        ({"duration_s": 1e-4}, "duration_s"),
        ({"output_every": 0}, "output_every"),
        ({"U0": np.zeros((3, 3))}, "U0"),
        ({"V0": np.full((101, 3), np.nan)}, "V0"),
        ({"hht_alpha": 0.5}, "hht_alpha"),
        ({"support": "shake"}, "support"),
        ({"load": object()}, "load"),
    ],
)
def test_simulate_errors(model, kwargs, field):
    args = {"load": None, "duration_s": 0.1, **kwargs}
    load = args.pop("load")
    duration = args.pop("duration_s")
    with pytest.raises(ModelInputError) as exc:
        simulate(model, load, duration, **args)
    assert exc.value.field == field


def test_nodal_load_errors():
    with pytest.raises(ModelInputError):
        NodalLoad(np.array([0.0, 0.0]), np.zeros((2, 5, 3)))
    with pytest.raises(ModelInputError):
        NodalLoad(np.array([0.0, 1.0]), np.zeros((2, 5, 2)))
