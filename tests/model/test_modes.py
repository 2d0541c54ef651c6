"""Modes against the taut string, Irvine, OpenSees (DESIGN.md), Krenk's damper curve, Table 1."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import brentq

from model import theory
from model.cable import preset
from model.dynamics import Damper, build_model, parse_damper_spec
from model.errors import ModelInputError
from model.modes import modes


@pytest.fixture(scope="module")
def cable():
    return preset("papaloapan-sh7-c12")


@pytest.fixture(scope="module")
def undamped(cable):
    return modes(cable, 6, c_node_kg_per_s=0.0)


def _string_reference(cable, model):
    """Mean tension, mass per stretched length m L0/S, chord length (DESIGN.md)."""
    S = model.stretched_length_m
    return model.static.mean_tension_n, cable.m_kg_per_m * cable.L0_m / S, cable.chord_m


def test_out_of_plane_follow_taut_string(cable, undamped):
    model = build_model(cable)
    T, ms, Lc = _string_reference(cable, model)
    f = undamped.frequencies("out")
    n = np.arange(1, 7)
    # within 0.2 % for n = 1..6 at 101 nodes (the FD error is -(nπ/2N)²/6: -0.14 % at n = 6)
    assert_allclose(f, theory.taut_string_hz(n, T, ms, Lc), rtol=2e-3)
    fd_error = (2 * 100 / (n * np.pi) * np.sin(n * np.pi / (2 * 100))) - 1  # REFERENCES §1.9
    assert_allclose(f / theory.taut_string_hz(n, T, ms, Lc) - 1, fd_error, atol=1e-4)
    # same discretisation, so the same numbers as OpenSees's 100 corotational trusses
    assert_allclose(f[:4], [1.46834, 2.93632, 4.40358, 5.86974], atol=2e-5)


def test_in_plane_against_opensees_and_irvine(cable, undamped):
    fin = undamped.frequencies("in")
    fout = undamped.frequencies("out")
    assert_allclose(fin[:4], [1.47044, 2.93630, 4.40364, 5.86973], atol=2e-5)
    sym = [m.symmetric for m in undamped.modes if m.plane == "in"]
    assert sym == [True, False, True, False, True, False]
    assert [m.symmetric for m in undamped.modes if m.plane == "out"] == sym
    # antisymmetric in-plane modes are not touched by sag: equal to out-of-plane within 1e-5
    assert_allclose(fin[1::2], fout[1::2], rtol=1e-5)
    # Irvine's equation for the first symmetric mode with this cable's λ² (H* = mean
    # tension, chord, m L0/S). What is tested: (a) the frequency within 0.5 % (issue 2),
    # which a taut string would also pass, and (b) the sag shift itself, f_in,1/f_out,1 - 1
    # = +0.143 %, against Irvine's f_Irvine/f_string - 1, within 5 % of the shift.
    model = build_model(cable)
    T, ms, Lc = _string_reference(cable, model)
    lam2 = model.static.lambda2
    f_irv = theory.irvine_symmetric_hz(lam2, T, ms, Lc)[0]
    assert_allclose(fin[0], f_irv, rtol=5e-3)
    shift_model = fin[0] / fout[0] - 1
    shift_irvine = f_irv / theory.taut_string_hz(1, T, ms, Lc)[0] - 1
    assert_allclose(shift_model, 1.43e-3, atol=2e-5)
    assert_allclose(shift_model, shift_irvine, rtol=0.05)


def test_mode_shapes_and_classification(undamped):
    m1 = undamped.mode("out", 1)
    assert m1.shape.shape == (101, 3)
    assert np.max(np.abs(m1.shape)) == pytest.approx(1.0)
    assert np.all(m1.shape[[0, -1]] == 0.0)
    assert np.max(np.abs(m1.shape[:, :2])) < 1e-8  # out of plane: z only
    # in-plane mode 2: antisymmetric, mostly normal to the chord
    s = undamped.mode("in", 2).shape
    assert np.max(np.abs(s[:, 2])) < 1e-8
    assert undamped.damping("out").tolist() == [0.0] * 6
    with pytest.raises(ModelInputError):
        undamped.frequencies("vertical")
    with pytest.raises(ModelInputError):
        undamped.mode("out", 9)


def test_seed_nodal_damping_is_mass_proportional(cable):
    """7.8 kg/s per node: ζ1 ≈ 1.23e-2 and ζ_n ∝ 1/n (DESIGN.md erratum), real modes."""
    ms = modes(cable, 4)
    z = ms.damping("out")
    assert_allclose(z[0], 1.23e-2, rtol=3e-3)
    assert_allclose(z * np.arange(1, 5), z[0], rtol=2e-3)
    c_over_m = 7.8 / (cable.m_kg_per_m * cable.L0_m / 100)
    f0 = modes(cable, 4, c_node_kg_per_s=0.0).frequencies("out")
    assert_allclose(z, c_over_m / (2 * 2 * math.pi * f0), rtol=1e-9)
    assert not np.iscomplexobj(ms.mode("out", 1).shape)


def test_complex_modes_without_damping_equal_real_modes(cable, undamped):
    # a damper with c -> 0 forces the complex (state-space) path
    ms = modes(cable, 6, c_node_kg_per_s=0.0, dampers=[Damper(s_m=10.0, c_ns_per_m=1e-9)])
    assert_allclose(ms.frequencies("out"), undamped.frequencies("out"), rtol=1e-9)
    assert_allclose(ms.frequencies("in"), undamped.frequencies("in"), rtol=1e-9)
    assert np.all(ms.damping("out") < 1e-9)
    assert [m.symmetric for m in ms.modes] == [m.symmetric for m in undamped.modes]


def test_complex_path_with_proportional_damping_is_exact(cable):
    d = [Damper(s_m=10.0, c_ns_per_m=1e-9)]
    a = modes(cable, 4)
    b = modes(cable, 4, dampers=d)
    assert_allclose(b.damping("out"), a.damping("out"), rtol=1e-6)
    assert_allclose(b.frequencies("in"), a.frequencies("in"), rtol=1e-9)


def test_universal_damper_curve(cable):
    """Dashpot to ground at node 2 (x_c/L = 0.02) in z: Krenk / Pacheco."""
    model0 = build_model(cable)
    T, _, _ = _string_reference(cable, model0)
    xc = 2 * model0.l0_m
    L = cable.L0_m
    m = cable.m_kg_per_m

    def zeta(logc):
        d = [Damper(s_m=xc, c_ns_per_m=10.0**logc)]
        return modes(cable, 1, c_node_kg_per_s=0.0, dampers=d).damping("out")[0]

    grid = np.linspace(4.6, 5.8, 13)
    zs = np.array([zeta(g) for g in grid])
    k = int(np.argmax(zs))
    from scipy.optimize import minimize_scalar

    best = minimize_scalar(
        lambda g: -zeta(g), bracket=(grid[k - 1], grid[k], grid[k + 1]), tol=1e-4
    )
    c_opt, z_max = 10.0**best.x, -best.fun
    # DESIGN.md (OpenSees/exact): 1.022e-2 at 1.60e5 N s/m
    assert_allclose(z_max, 1.022e-2, rtol=5e-3)
    assert_allclose(c_opt, 1.60e5, rtol=0.03)
    # Krenk: max x_c/(2L) within 5 %, optimal c within 10 %
    assert_allclose(z_max, xc / (2 * L), rtol=0.05)
    assert_allclose(c_opt, theory.krenk_optimal_c(1, xc, L, T, m), rtol=0.10)
    # along the curve: the exact damped string within 3 %
    for g in (4.8, 5.2, 5.6):
        ref = theory.damped_string_exact(1, 10.0**g, xc, L, T, m)[1]
        assert_allclose(zeta(g), ref, rtol=0.03)
    # the frequency rises towards L/(L - x_c) as the damper locks the node
    f0 = modes(cable, 1, c_node_kg_per_s=0.0).frequencies("out")[0]
    f_big = modes(cable, 1, c_node_kg_per_s=0.0, dampers=[Damper(xc, 1e9)]).frequencies("out")[0]
    assert_allclose(f_big / f0, L / (L - xc), rtol=2e-3)


def test_damper_in_y_damps_in_plane_modes_only(cable):
    ms = modes(cable, 3, c_node_kg_per_s=0.0, dampers=parse_damper_spec("s=2,c=1.6e5,axis=y"))
    assert np.all(ms.damping("out") < 1e-9)
    assert ms.damping("in")[0] > 5e-3
    both = modes(cable, 3, c_node_kg_per_s=0.0, dampers=parse_damper_spec("s=2,c=1.6e5,axis=both"))
    assert np.all(both.damping("out") > 5e-3) and np.all(both.damping("in") > 3e-3)


def test_inclined_damper_acts_along_its_axis(cable):
    """Eqs. 34-36 erratum: the dashpot force is c (a·u̇) a (its axial force, projected).

    A damper in the cable plane, inclined by ψ from the cable normal towards the
    tangent, damps the in-plane modes like a normal damper of c cos²ψ (the cable does
    not move along its axis), and leaves the out-of-plane modes alone. (Out of the
    plane the test would be blurred: in-plane and out-of-plane modes of a stay are
    nearly degenerate, and an inclined damper mixes each pair.)
    """
    c, psi = 2e4, math.radians(60.0)
    m = build_model(cable)
    j = 2
    tau = m.X0[j + 1] - m.X0[j - 1]
    tau /= np.linalg.norm(tau)
    n_in = np.array([-tau[1], tau[0], 0.0])
    s = float(m.p_m[j])
    kw = {"c_node_kg_per_s": 0.0, "n_modes": 3}
    tilted = modes(
        cable, dampers=[Damper(s, c, axis=tuple(math.cos(psi) * n_in + math.sin(psi) * tau))], **kw
    )
    normal = modes(cable, dampers=[Damper(s, c * math.cos(psi) ** 2, axis=tuple(n_in))], **kw)
    assert_allclose(tilted.damping("in"), normal.damping("in"), rtol=0.02)
    assert np.all(tilted.damping("out") < 1e-9)
    # reading eqs. 34-36 as c|a_i| per coordinate would give twice this (cos ψ vs cos²ψ)
    per_coordinate = modes(cable, dampers=[Damper(s, c * math.cos(psi), axis=tuple(n_in))], **kw)
    assert np.all(tilted.damping("in") < 0.6 * per_coordinate.damping("in"))


def test_mass_that_reproduces_table1(cable):
    """Which m gives Table 1's 1.4375 / 2.875 / 4.3125 Hz (not 36.7584)? DESIGN.md: 38.36."""

    def f(m, n):
        return modes(cable, 3, m_kg_per_m=m, c_node_kg_per_s=0.0).frequencies("out")[n - 1]

    targets = {1: 1.4375, 2: 2.875, 3: 4.3125}
    m_fit = {
        n: brentq(lambda m, n=n, t=t: f(m, n) - t, 30.0, 45.0, xtol=1e-6)
        for n, t in targets.items()
    }
    assert_allclose(m_fit[1], 38.36, atol=0.01)
    # each Table 1 value is an FFT bin (±0.031 Hz): the three masses lie within ±5 % of 38.3
    assert all(abs(v / 38.3 - 1) < 0.05 for v in m_fit.values())
    assert all(v > 36.7584 + 1.0 for v in m_fit.values())


def test_modes_errors(cable):
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ModelInputError):
            modes(cable, bad)
    with pytest.raises(ModelInputError):
        modes(cable, 60)  # at most 49 per plane at 101 nodes
    with pytest.raises(ModelInputError):
        modes(cable, 2, model=build_model(cable), nodes=51)
    with pytest.raises(ModelInputError):
        modes(cable, 2, dampers=parse_damper_spec("s=0.1,c=1"))


def test_to_dict_contract(undamped):
    d = undamped.modes[0].to_dict()
    assert set(d) == {"n", "plane", "frequency_hz", "damping_ratio", "symmetric"}


def test_many_nodes_uses_lanczos_and_agrees(cable):
    a = modes(cable, 3, nodes=201, c_node_kg_per_s=0.0)
    b = modes(cable, 3, nodes=401, c_node_kg_per_s=0.0)
    # FD error (nπ/2N)²/6 falls as 1/N²: 201 -> 401 changes f_n by (nπ)²/24 (1/200² - 1/400²)
    n = np.arange(1, 4)
    expected = (n * np.pi) ** 2 / 24 * (1 / 200**2 - 1 / 400**2)
    assert_allclose(b.frequencies("out") / a.frequencies("out") - 1, expected, rtol=0.05)


def test_coupled_and_per_plane_complex_paths_agree(cable):
    # axis z exactly: per-plane solution; a 1e-9 tilt into y forces the coupled solution
    a = modes(cable, 4, dampers=[Damper(s_m=2.0, c_ns_per_m=1e5)])
    b = modes(cable, 4, dampers=[Damper(s_m=2.0, c_ns_per_m=1e5, axis=(0.0, 1e-9, 1.0))])
    for plane in ("in", "out"):
        assert_allclose(b.frequencies(plane), a.frequencies(plane), rtol=1e-8)
        assert_allclose(b.damping(plane), a.damping(plane), rtol=1e-6)
    # an oblique damper (anchor on the deck, off the plane): the near-degenerate in/out
    # pairs re-polarise, one along the damper's transverse direction (damped), one across
    # it (nearly undamped) -- a single damper cannot damp both polarisations
    obl = modes(
        cable,
        2,
        c_node_kg_per_s=0.0,
        dampers=[Damper(s_m=2.0, c_ns_per_m=1e5, anchor_m=(3.0, -2.0, 1.0))],
    )
    zi, zo = obl.damping("in"), obl.damping("out")
    assert np.all(np.maximum(zi, zo) > 5e-3)
    assert np.all(np.minimum(zi, zo) < 1e-4)
    assert np.iscomplexobj(obl.mode("out", 1).shape)


def test_temperature_lowers_frequencies_through_tension(cable):
    cold = modes(cable, 2, c_node_kg_per_s=0.0, temperature_delta_k=-10.0)
    hot = modes(cable, 2, c_node_kg_per_s=0.0, temperature_delta_k=10.0)
    dT = hot.static.mean_tension_n / cold.static.mean_tension_n - 1  # about -6 %
    df = hot.frequencies("out") / cold.frequencies("out") - 1
    # taut string at constant total mass: f ∝ √(T S), S nearly unchanged -> Δf/f ≈ ΔT/(2T)
    assert_allclose(df, dT / 2, rtol=0.05)
    assert np.all(df < 0)


def test_mode_pole_is_the_complex_eigenvalue():
    """``Mode.pole`` = ω(−ζ + i√(1−ζ²)) from the damped frequency and ζ: |λ|/2π is the
    undamped frequency, −Re λ/|λ| the damping ratio, Im λ/2π the damped frequency."""
    from model.modes import Mode

    f_d, z = 2.0, 0.05
    lam = Mode(n=1, plane="out", frequency_hz=f_d, damping_ratio=z, symmetric=True,
               shape=np.zeros((3, 3))).pole  # fmt: skip
    assert lam.imag / (2 * math.pi) == pytest.approx(f_d, rel=1e-14)
    assert -lam.real / abs(lam) == pytest.approx(z, rel=1e-14)
    assert abs(lam) / (2 * math.pi) == pytest.approx(f_d / math.sqrt(1 - z * z), rel=1e-14)
