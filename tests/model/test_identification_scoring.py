"""The compiled Fisher-scoring loop against the batched (numpy-summed) likelihoods.

Bands of two window groups of different lengths (16 s and 20 s: padded to the
wider band inside the loop), modes 3-5 of the seed's cable. At the loop's
result the batched scores (:func:`_score_whittle`, :func:`_score_exact`,
:func:`_score_background`) must give the NLL and information the loop
returned, and one more scoring step must be below 5 % of each std (the loop
stops at 2 %). The background-only fit (the detection's null model) stops after
one step: its convergence test looks at f, ζ and A, which it holds fixed.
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
    if kind != "background":  # its test looks at f, ζ, A only: fixed here, one step
        assert np.all(np.abs(step) < 0.05 * sd)
    assert np.all(nll_b < score(th0, bands, DT, free)[0])
