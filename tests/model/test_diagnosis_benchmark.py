"""A small version of the withheld-effect benchmark: time-domain truth through IDENT.

The full run is `shm gap-benchmark` / bench/bench_diagnosis.py --full (docs/diagnosis.md).
"""

from __future__ import annotations

import cmath
import math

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

SMALL = BenchmarkConfig(n_blocks=6, windows_per_block=3, n_folds=3)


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


def test_damper_position_is_snapped_like_core():
    cable = benchmark_cable(SMALL)
    l0 = cable.L0_m / (cable.nodes - 1)
    assert snapped_position_m(cable, 0.2) == pytest.approx(l0)  # first interior node
    assert snapped_position_m(cable, 2.9) == pytest.approx(2 * l0)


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
