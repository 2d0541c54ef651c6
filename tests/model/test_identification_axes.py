"""Identification when some axes see no cable motion (wind out of plane only).

Regression: an x/y pair carrying only sensor noise used to out-vote the z axis
in the "broad, overlapping peaks" heuristic, so every mode went through the
joint fit, which stopped at its ζ = 4 % start and biased f low by ~0.7 %.
"""

import numpy as np

from model.cable import preset
from model.identification import identify_modes
from model.synthetic import synthetic_windows


def test_noise_only_axes_do_not_derail_the_axis_that_sees_the_cable():
    cable = preset("papaloapan-sh7-c12")
    syn = synthetic_windows(
        cable, n_windows=4, axes=("z",), damping=0.005, contiguous=True, seed=11
    )
    rng = np.random.default_rng(5)
    sigma = 0.01 * float(np.std(syn.windows[0]))
    windows = [np.vstack([rng.normal(0, sigma, (2, w.shape[1])), w]) for w in syn.windows]
    ident = identify_modes(windows, syn.sample_rate_hz, ("x", "y", "z"), start_s=syn.start_s)
    z = {m.n: m for m in ident.modes if m.axis == "z"}
    truth = syn.true_frequencies_hz["z"]
    assert set(range(2, 6)) <= set(z)
    for n in range(2, 6):
        m = z[n]
        # within 3 std of the truth, and the std at the physical floor's order
        # (σ_f ≈ sqrt(ζ f / (2π T)), T = 64 s: 2-4 mHz), not a stuck start value
        assert abs(m.frequency_hz - truth[n - 1]) < 3 * m.frequency_std_hz, n
        assert m.frequency_std_hz < 0.02, n
        if m.damping_ratio is not None:
            assert m.damping_ratio < 0.02, n
