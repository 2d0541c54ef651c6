"""Exact band likelihood (compiled): against a dense numpy evaluation of the same formula.

``C = T (A K + diag(bg)) Tᵀ`` with K the brute-force DFT covariance of the
Toeplitz SDOF autocovariance on the band extended by one bin, T the Hann map,
masked ordinates as identity rows; NLL = M (log det C + tr(C⁻¹ Ŝ)) from the
Cholesky factor. The gradient is checked against central differences of that
dense NLL, the Fisher information ``M Re tr(C⁻¹∂C C⁻¹∂C)`` against one built
from central differences of the dense C.
"""

from __future__ import annotations

import math

import numpy as np

from model.identification import _Bands, _score_exact

N, DT, M = 64, 0.05, 3
J0, J = 20, 9  # band ordinates J0 .. J0+J-1 (≈ 6.2-8.8 Hz), extended by one each side


def _autocov(f, z):
    w = 2 * math.pi * f
    a, b = z * w, w * math.sqrt(1 - z * z)
    t = np.arange(N) * DT
    g = (
        z * (3 - 4 * z * z) / math.sqrt(1 - z * z)
    )  # the acceleration kernel (docs "The acceleration kernel")
    r = np.exp(-a * t) * ((1 - 4 * z * z) * np.cos(b * t) - g * np.sin(b * t))
    r[0] += 4 * z / w / DT  # the white part: band-limited white noise at the force's level
    return r


def _dense_cov(th, mask):
    f, u, la, b0, b1 = th
    je = np.arange(J0 - 1, J0 + J + 1)
    r = _autocov(f, math.exp(u))
    d = np.arange(N)
    E = np.exp(-1j * 2 * np.pi * np.outer(je, d) / N)
    K = E @ r[np.abs(d[:, None] - d[None, :])] @ E.conj().T * DT / N
    x = (je - je.mean()) / J
    S = math.exp(la) * K + np.diag(np.exp(b0 + b1 * x))
    T = np.zeros((J, J + 2))
    for j in range(J):
        T[j, j : j + 3] = (-0.25, 0.5, -0.25)
    C = T @ S @ T.T
    C = C * mask[:, None] * mask[None, :] + np.diag(1.0 - mask)
    return C


def _dense_nll(th, mask, Y):
    C = _dense_cov(th, mask)
    L = np.linalg.cholesky(C)
    logdet = 2 * np.sum(np.log(np.real(np.diag(L))))
    Z = np.linalg.solve(L, Y)
    return M * (logdet + np.real(np.sum(np.conj(Z) * Z)) + np.sum(1.0 - mask))


def _case(seed):
    rng = np.random.default_rng(seed)
    th = np.array([7.1 + 0.2 * rng.random(), math.log(0.01 + 0.03 * rng.random()), 0.5, -2.0, 0.3])
    mask = np.ones(J)
    if seed % 2:
        mask[-2:] = 0.0  # a band shorter than the padded width
    Y = (rng.standard_normal((J, 2)) + 1j * rng.standard_normal((J, 2))) * 0.6
    Y *= mask[:, None]
    je = np.arange(J0 - 1, J0 + J + 1)
    jb = je[1:-1]

    def row(a):
        return np.asarray(a)[None]

    bands = _Bands(
        f=[row(jb / (N * DT))],
        y=[row(np.zeros(J))],
        m=[row(mask)],
        x=[row((jb - je.mean()) / J)],
        ph=[row(np.exp(1j * 2 * np.pi * jb / N))],
        Y=[Y[None]],
        ph_e=[row(np.exp(1j * 2 * np.pi * je / N))],
        x_e=[row((je - je.mean()) / J)],
        count=[M],
        n=[N],
    )
    return th, mask, Y, bands


def test_exact_likelihood_is_the_dense_cholesky_likelihood():
    """NLL to 1e-10, gradient to 1e-6 of central differences, over 4 bands (2 masked)."""
    for seed in range(4):
        th, mask, Y, bands = _case(seed)
        nll, g, _ = _score_exact(th[None], bands, DT, np.ones((1, 5), dtype=bool))
        ref = _dense_nll(th, mask, Y)
        assert abs(nll[0] - ref) < 1e-10 * abs(ref)
        h = 1e-5 * np.array([1.0, 1.0, 1.0, 1.0, 1.0])
        fd = np.empty(5)
        for p in range(5):
            e = np.zeros(5)
            e[p] = h[p]
            fd[p] = (_dense_nll(th + e, mask, Y) - _dense_nll(th - e, mask, Y)) / (2 * h[p])
        assert np.max(np.abs(g[0] - fd)) < 1e-6 * np.max(np.abs(fd))


def test_exact_fisher_information_is_the_trace_of_dense_derivatives():
    """F = M Re tr(C⁻¹∂_pC C⁻¹∂_qC) with ∂C by central differences of the dense C, to 1e-6."""
    for seed in range(2):
        th, mask, _, bands = _case(seed)
        _, _, F = _score_exact(th[None], bands, DT, np.ones((1, 5), dtype=bool))
        Ci = np.linalg.inv(_dense_cov(th, mask))
        X = []
        for p in range(5):
            e = np.zeros(5)
            e[p] = 1e-5
            dC = (_dense_cov(th + e, mask) - _dense_cov(th - e, mask)) / 2e-5
            X.append(Ci @ dC)
        ref = M * np.array([[np.real(np.trace(a @ b)) for b in X] for a in X])
        assert np.max(np.abs(F[0] - ref)) < 1e-6 * np.max(np.abs(ref))


def test_fixed_parameters_have_unit_information_and_zero_gradient():
    th, _, _, bands = _case(0)
    free = np.array([[True, True, False, True, False]])
    _, g, F = _score_exact(th[None], bands, DT, free)
    assert g[0, 2] == 0.0 and g[0, 4] == 0.0
    assert F[0, 2, 2] == 1.0 and F[0, 4, 4] == 1.0 and F[0, 2, 0] == 0.0


def test_cholesky_inverse_matches_lapack_and_flags_indefinite_matrices():
    """log det and inverse of a Hermitian positive definite matrix to 1e-10; NaN otherwise."""
    from model.identification import _chol_inverse

    rng = np.random.default_rng(5)
    B = rng.standard_normal((12, 12)) + 1j * rng.standard_normal((12, 12))
    C = B @ B.conj().T + 0.5 * np.eye(12)
    logdet, Ci = _chol_inverse(C)
    assert abs(logdet - np.linalg.slogdet(C)[1]) < 1e-10 * abs(logdet)
    assert np.max(np.abs(Ci - np.linalg.inv(C))) < 1e-10 * np.max(np.abs(Ci))
    logdet, _ = _chol_inverse(C - 2.0 * np.max(np.linalg.eigvalsh(C)) * np.eye(12))
    assert math.isnan(logdet)


def _one_band(seed):
    """One candidate's arguments of the compiled exact term (the band of :func:`_case`)."""
    th, mask, Y, bands = _case(seed)
    return th, (bands.ph_e[0][0], bands.x_e[0][0], mask, Y, N, DT)


def test_low_rank_exact_term_equals_the_dense_cholesky_term():
    """Woodbury / determinant lemma (:func:`_exact_lowrank`) against the dense Cholesky
    path (:func:`_exact_dense`): NLL to 1e-10, gradient and information to 1e-8 of their
    largest entry, over 4 bands (2 masked) and damping ratios 2e-4 .. 0.3."""
    from model.identification import _exact_dense, _exact_lowrank, _exact_work

    wk = _exact_work(J, 2)
    for seed in range(4):
        th0, args = _one_band(seed)
        for u in (math.log(2e-4), th0[1], math.log(0.3)):
            th = th0.copy()
            th[1] = u
            g1, F1, g2, F2 = np.zeros(5), np.zeros((5, 5)), np.zeros(5), np.zeros((5, 5))
            v1 = _exact_lowrank(th, *args, wk, g1, F1)
            v2 = _exact_dense(th, *args, wk, g2, F2)
            assert np.isfinite(v1)
            assert abs(v1 - v2) < 1e-10 * abs(v2)
            assert np.max(np.abs(g1 - g2)) < 1e-8 * np.max(np.abs(g2))
            assert np.max(np.abs(F1 - F2)) < 1e-8 * np.max(np.abs(F2))


def test_banded_cholesky_solves_and_flags_indefinite_pentadiagonals():
    """log det and P⁻¹X of a positive definite pentadiagonal to 1e-12; NaN (the dense
    fallback's signal) when P is indefinite."""
    from model.identification import _band_cholesky, _band_solve

    rng = np.random.default_rng(2)
    for Jp in (1, 2, 3, 11):
        d = np.exp(rng.normal(size=Jp + 2))
        T = np.zeros((Jp, Jp + 2))
        for j in range(Jp):
            T[j, j : j + 3] = (-0.25, 0.5, -0.25)
        P = T @ np.diag(d) @ T.T
        p0, p1, p2 = np.diag(P).copy(), np.diag(P, 1).copy(), np.diag(P, 2).copy()
        l0, l1, l2 = np.zeros(Jp), np.zeros(Jp), np.zeros(Jp)
        logdet = _band_cholesky(p0, p1, p2, l0, l1, l2)
        assert abs(logdet - np.linalg.slogdet(P)[1]) < 1e-12 * max(1.0, abs(logdet))
        X = rng.normal(size=(Jp, 3))
        Z = X.copy()
        _band_solve(l0, l1, l2, Z)
        assert np.max(np.abs(P @ Z - X)) < 1e-12 * np.max(np.abs(X)) * np.linalg.cond(P)
        if Jp > 1:
            p0[-1] = -abs(p0[-1])
            assert math.isnan(_band_cholesky(p0, p1, p2, l0, l1, l2))


def test_small_inverse_with_determinant():
    """4 × 4 complex inverse and determinant (the Woodbury capacitance) to 1e-12; a
    singular matrix gives determinant 0 to rounding."""
    from model.identification import _inverse_det4

    rng = np.random.default_rng(3)
    S = rng.normal(size=(4, 4)) + 1j * rng.normal(size=(4, 4))
    Si = np.empty((4, 4), dtype=complex)
    det = _inverse_det4(S, Si)
    assert abs(det - np.linalg.det(S)) < 1e-12 * abs(det)
    assert np.max(np.abs(Si @ S - np.eye(4))) < 1e-12
    S[:, 3] = S[:, 0]
    assert abs(_inverse_det4(S.copy(), Si)) < 1e-12


def test_w_side_is_the_flipped_conjugate_of_the_u_side():
    """The factors' conjugate structure (:func:`_band_cov_half`): ``W = conj(U) E``, E
    anti-diagonal from ``c = −β(1 − q^N) q`` (to 1e-12: the phase of q^N); with it W is
    the explicit ``[c p̄ r1, c r2, c̄ p̄ r̄2, c̄ r̄1]`` to 1e-14, and ∂c (through ``∂W =
    conj(∂U) E + conj(U) ∂E``) gives ∂W: ∂U, ∂W, ∂δ are central differences of U, W, δ
    by f and log ζ to 1e-6 of their largest entry, at damping ratios 2e-4 .. 0.3."""
    from model.identification import _band_cov_factors, _band_cov_half, _modal_weight

    rng = np.random.default_rng(11)
    n, dt = 480, 1.0 / 30.0
    for zeta in (2e-4, 3e-3, 0.04, 0.3):
        j0 = int(rng.integers(20, 200))
        ph = np.exp(1j * 2 * np.pi * np.arange(j0, j0 + 17) / n)
        f = (j0 + 8.0 + rng.standard_normal()) / (n * dt)
        U, dl, dU, ddl, cf = _band_cov_half(ph, f, zeta, n, dt)
        lam = 2 * np.pi * f * (-zeta + 1j * math.sqrt(1 - zeta * zeta))
        q = np.exp(lam * dt)
        c = -0.5 * _modal_weight(zeta)[0] * (1 - np.exp(lam * dt * n)) * q
        assert abs(cf[0] - c) < 1e-12 * abs(c)
        c = cf[0]  # the flip alone below
        r1, r2 = 1 / (1 - q * np.conj(ph)), 1 / (1 - q * ph)
        W_ref = np.stack(
            [c * np.conj(ph) * r1, c * r2, np.conj(c) * np.conj(ph * r2), np.conj(c * r1)], 1
        )
        U2, W, dl2, dU2, dW, ddl2 = _band_cov_factors(ph, f, zeta, n, dt)
        assert np.max(np.abs(W - W_ref)) < 1e-14 * np.max(np.abs(W_ref))
        for a, b in ((U2, U), (dl2, dl), (dU2, dU), (ddl2, ddl)):
            assert np.array_equal(a, b)
        hf, hu = 1e-4 * zeta * f, 1e-4  # f steps by the resonance width ζ f
        steps = (
            ((f + hf, zeta), (f - hf, zeta), hf),
            ((f, zeta * math.exp(hu)), (f, zeta * math.exp(-hu)), hu),
        )
        for k, (up, dn, h) in enumerate(steps):
            Up, Wp, dlp, *_ = _band_cov_factors(ph, *up, n, dt)
            Um, Wm, dlm, *_ = _band_cov_factors(ph, *dn, n, dt)
            for d, xp, xm in ((dU[k], Up, Um), (dW[k], Wp, Wm), (ddl[k], dlp, dlm)):
                fd = (xp - xm) / (2 * h)
                assert np.max(np.abs(d - fd)) < 1e-6 * np.max(np.abs(fd))
