"""The lumped-mass model: discrete statics, tangent, seed eqs. 4-7 FD operator, dampers."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from model.dynamics import (
    Damper,
    SupportMotion,
    build_model,
    linearised_matrices,
    parse_damper_spec,
    restoring_force,
    seed_fd_operator,
    segment_state,
    sensor_node_weights,
)
from model.errors import ModelInputError
from model.static import profile


def test_discrete_equilibrium_reactions_equal_catenary(model):
    st = model.static
    d, ell, T = segment_state(model, model.X0)
    lower = T[0] * d[0] / ell[0] + model.gravity_n[0]
    upper = -T[-1] * d[-1] / ell[-1] + model.gravity_n[-1]
    # discretisation error of the chain at 101 nodes: < 1e-6 relative (measured 1.5e-7)
    assert_allclose(lower[:2], [st.H_n, st.V_lower_n], rtol=1e-6)
    assert_allclose(upper[:2], [-st.H_n, -st.V_upper_n], rtol=1e-6)
    assert lower[2] == upper[2] == 0.0
    # the nodes lie on the catenary at their unstretched positions within 2e-8 m (O(l0²))
    prof = profile(st, model.p_m)
    assert np.max(np.abs(model.X0[:, 0] - prof.x_m)) < 1e-7
    assert np.max(np.abs(model.X0[:, 1] - prof.y_m)) < 1e-7
    # residual of the discrete static state is tiny against a nodal weight (336 N)
    assert np.max(np.abs(model.static_residual_n)) < 1e-3
    assert_allclose(restoring_force(model, np.zeros((model.nodes, 3)))[0][1:-1], 0.0, atol=0)


def test_linearisation_is_the_jacobian_of_the_nonlinear_forces(cable):
    m = build_model(cable, nodes=11, EI_nm2=2e5, dampers=parse_damper_spec("s=20,c=1e4,k=3e4"))
    _, _, K = linearised_matrices(m)
    K = K.toarray()
    n = m.n_free
    J = np.zeros((n, n))
    h = 1e-7
    for k in range(n):
        U = np.zeros((m.nodes, 3))
        U[1:-1].reshape(-1)[k] = h
        fp = restoring_force(m, U)[0][1:-1].reshape(-1)
        U[1:-1].reshape(-1)[k] = -h
        fm = restoring_force(m, U)[0][1:-1].reshape(-1)
        J[:, k] = -(fp - fm) / (2 * h)
    assert_allclose(K, K.T, rtol=0, atol=1e-6 * np.abs(K).max())
    assert_allclose(J, K, rtol=0, atol=2e-6 * np.abs(K).max())


def test_tangent_equals_seed_fd_operator_of_eqs_4_to_7(model):
    """The chain's tangent is the FD form of eqs. 4-7 (H ∂u/∂x + h, h from eq. 7)."""
    _, _, K = linearised_matrices(model)
    _, Kfd = seed_fd_operator(model, geometry="chain")
    # on the chain's own geometry the two operators are identical (to roundoff)
    assert abs(Kfd - K).max() <= 1e-12 * abs(K).max()
    # independently from the continuous catenary profile: within 1e-8 relative
    Mcat, Kcat = seed_fd_operator(model, geometry="catenary")
    assert abs(Kcat - K).max() <= 1e-8 * abs(K).max()
    # mass per stretched length times the stretched arc: the chain's m l0 within 1e-5
    assert_allclose(Mcat, np.repeat(model.mass_kg[1:-1], 3), rtol=1e-5)


def test_seed_fd_frequencies_and_the_mass_per_length_reading(model):
    import scipy.linalg as sla

    M, _, K = linearised_matrices(model)
    w_chain = np.sqrt(sla.eigh(K.toarray(), np.diag(M.diagonal()), eigvals_only=True)[:4])
    Mfd, Kfd = seed_fd_operator(model, geometry="catenary", mass="stretched")
    w_fd = np.sqrt(sla.eigh(Kfd.toarray(), np.diag(Mfd), eigvals_only=True)[:4])
    assert_allclose(w_fd, w_chain, rtol=1e-5)
    # reading the seed's m as per *stretched* length lowers f by ≈ ε/2, ε = T/EA ≈ 0.35 %
    Mu, Ku = seed_fd_operator(model, geometry="catenary", mass="unstretched")
    w_u = np.sqrt(sla.eigh(Ku.toarray(), np.diag(Mu), eigvals_only=True)[:4])
    eps = model.static.mean_tension_n / model.EA_n
    assert_allclose(w_u / w_chain - 1, -eps / 2, rtol=0.05)


def test_seed_fd_operator_bad_options(model):
    with pytest.raises(ModelInputError):
        seed_fd_operator(model, geometry="splines")
    with pytest.raises(ModelInputError):
        seed_fd_operator(model, mass="both")


def test_damper_spec_parsing():
    (d,) = parse_damper_spec("s=2,c=1.6e5")
    assert (d.s_m, d.c_ns_per_m, d.k_n_per_m, d.axis) == (2.0, 1.6e5, 0.0, (0.0, 0.0, 1.0))
    (d,) = parse_damper_spec(" s = 3.5 , c=2e4, k=1e3, axis=y ")
    assert (d.s_m, d.c_ns_per_m, d.k_n_per_m, d.axis) == (3.5, 2e4, 1e3, (0.0, 1.0, 0.0))
    dy, dz = parse_damper_spec("s=2,c=10,axis=both")
    assert dy.axis == (0.0, 1.0, 0.0) and dz.axis == (0.0, 0.0, 1.0)


@pytest.mark.parametrize(
    "spec",
    [
        "",
        "s=2",
        "c=3",
        "s=2,c=x",
        "s=2,c=1,q=3",
        "s=2,s=3,c=1",
        "s=2,c=-1",
        "s=2,c=1,axis=w",
        "s=inf,c=1",
        "s2,c=1",
    ],
)
def test_damper_spec_errors(spec):
    with pytest.raises(ModelInputError) as exc:
        parse_damper_spec(spec)
    assert exc.value.field == "damper"


def test_damper_validation_and_snapping(cable):
    with pytest.raises(ModelInputError):
        Damper(s_m=2.0, c_ns_per_m=-1.0)
    with pytest.raises(ModelInputError):
        Damper(s_m=2.0, c_ns_per_m=1.0, axis=(0.0, 0.0, 0.0))
    with pytest.raises(ModelInputError):
        build_model(cable, dampers=parse_damper_spec("s=0.3,c=1"))  # snaps to node 0
    with pytest.raises(ModelInputError):
        build_model(cable, dampers=parse_damper_spec("s=200,c=1"))
    m = build_model(cable, dampers=parse_damper_spec("s=2.0,c=1e5,k=10,axis=both"))
    assert list(m.damper_nodes) == [2, 2]
    # an anchor defines the axis from the node's static position
    m = build_model(cable, dampers=[Damper(s_m=9.0, c_ns_per_m=1.0, anchor_m=(9.0, 0.0, 0.0))])
    node = m.damper_nodes[0]
    a = np.array([9.0, 0.0, 0.0]) - m.X0[node]
    assert_allclose(m.damper_axes[0], a / np.linalg.norm(a))


def test_build_model_errors(cable):
    for kwargs, field in [
        ({"nodes": 3}, "nodes"),
        ({"nodes": 10.5}, "nodes"),
        ({"m_kg_per_m": -1.0}, "m_kg_per_m"),
        ({"m_kg_per_m": 0.0}, "m_kg_per_m"),
        ({"EI_nm2": float("nan")}, "EI_nm2"),
        ({"c_node_kg_per_s": -2.0}, "c_node_kg_per_s"),
        ({"end_rotational_stiffness_nm_per_rad": -1.0}, "end_rotational_stiffness_nm_per_rad"),
        ({"rayleigh_alpha_per_s": -1.0}, "rayleigh"),
        ({"temperature_delta_k": float("inf")}, "temperature_delta_k"),
    ]:
        with pytest.raises(ModelInputError) as exc:
            build_model(cable, **kwargs)
        assert exc.value.field == field


def test_mass_override_and_temperature(cable):
    m = build_model(cable, m_kg_per_m=38.0)
    assert m.cable.m_kg_per_m == 38.0
    assert_allclose(m.mass_kg[1], 38.0 * cable.L0_m / 100)
    hot = build_model(cable, temperature_delta_k=20.0)
    cold = build_model(cable, temperature_delta_k=-20.0)
    # heating lengthens L0 by α ΔT L0 and relaxes the stay: ΔT ≈ -EA α ΔT (taut limit)
    dT = hot.static.mean_tension_n - cold.static.mean_tension_n
    assert dT < 0
    assert_allclose(dT, -cable.EA_n * cable.alpha_per_k * 40.0, rtol=0.05)
    # total mass is conserved
    assert_allclose(hot.mass_kg.sum(), cold.mass_kg.sum(), rtol=1e-12)


def test_sensor_node_weights(model):
    i, j, w = sensor_node_weights(model, 2.0)
    assert j == i + 1 and i == 2
    assert_allclose(i + w, 2.0 / model.l0_m)
    assert sensor_node_weights(model, model.p_m[-1])[:2] == (99, 100)
    with pytest.raises(ModelInputError):
        sensor_node_weights(model, -1.0)


def test_support_motion_validation():
    with pytest.raises(ModelInputError):
        SupportMotion(t_s=np.array([0.0]))
    with pytest.raises(ModelInputError):
        SupportMotion(t_s=np.array([0.0, 1.0]), lower_m=np.zeros((3, 3)))
    sm = SupportMotion(t_s=np.array([0.0, 1.0]), lower_m=np.array([[0, 0, 0], [0, 0, 2.0]]))
    lo, up = sm.displacement(0.25)
    assert_allclose(lo, [0, 0, 0.5])
    assert_allclose(up, 0.0)


def test_bending_pinned_matches_exact_beam_string(cable):
    from model.modes import modes

    EI = 2.5e5
    base = modes(cable, 4, c_node_kg_per_s=0.0).frequencies("out")
    f = modes(cable, 4, c_node_kg_per_s=0.0, EI_nm2=EI).frequencies("out")
    st = build_model(cable).static
    xi = cable.chord_m * math.sqrt(st.mean_tension_n / EI)
    n = np.arange(1, 5)
    # pinned ends: f_n = f_n,string sqrt(1 + n²π²/ξ²); the FD increment within 3 %
    assert_allclose(f / base - 1, np.sqrt(1 + n**2 * math.pi**2 / xi**2) - 1, rtol=0.03)


def test_bending_clamped_matches_mehrabi_tabatabai_at_any_mesh(cable):
    """Clamped ends: the matched end spring gives the boundary layer's 2/ξ at 101 nodes."""
    from model.modes import modes
    from model.theory import clamped_bending_factor

    EI = 2.5e5
    st = build_model(cable).static
    xi = cable.chord_m * math.sqrt(st.mean_tension_n / EI)
    target = clamped_bending_factor(np.arange(1, 4), xi) - 1
    for N in (101, 401):
        base = modes(cable, 3, nodes=N, c_node_kg_per_s=0.0).frequencies("out")
        f = modes(
            cable,
            3,
            nodes=N,
            c_node_kg_per_s=0.0,
            EI_nm2=EI,
            end_rotational_stiffness_nm_per_rad=math.inf,
        ).frequencies("out")
        # increments +0.65 % .. +0.69 %; within 2 % of the formula's increment (measured 0.6 %)
        assert_allclose(f / base - 1, target, rtol=0.02)
    # a soft rotational spring lies between pinned and clamped
    soft = modes(
        cable, 1, c_node_kg_per_s=0.0, EI_nm2=EI, end_rotational_stiffness_nm_per_rad=1e5
    ).frequencies("out")[0]
    assert base[0] * (1 + 5.1e-5) < soft < base[0] * (1 + target[0])


def test_end_shift_and_matched_spring():
    from model.dynamics import _chain_end_shift, end_shift_m, matched_end_spring

    EI, T = 2.5e5, 2.77e6
    lb = math.sqrt(EI / T)
    assert end_shift_m(EI, T, math.inf) == pytest.approx(lb)
    assert end_shift_m(EI, T, 0.0) == 0.0
    k = EI / lb  # κ = 1: half the clamped shift
    assert end_shift_m(EI, T, k) == pytest.approx(lb / 2)
    for l0 in (0.93, 0.2, 0.05):
        node, ks = matched_end_spring(l0, EI, T, math.inf)
        assert _chain_end_shift(l0, EI, T, node, ks) == pytest.approx(lb, rel=1e-6)
