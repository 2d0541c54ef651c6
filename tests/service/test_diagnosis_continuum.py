"""A real cable is a continuum: the diagnosis must not read the FD mesh as an effect.

Regression: the demo field log (a continuous string with sag, nothing unmodelled)
was diagnosed as ``bending_stiffness`` with confidence 1.00 and EI ≈ 2.5e5 N m²,
because the baseline was the 101-node chain, whose frequencies fall below the
continuum's as n² (−0.26 % at mode 8) — the sign of a stiffening when read as
measured/model. The baseline is now extrapolated to the continuum.
"""

import numpy as np
from numpy.testing import assert_allclose

from model.cable import preset
from model.diagnosis import model_context
from service.api.diagnosis import diagnose_records
from service.cli.ops_cmds import demo_field_log
from service.mcap_io import read_field_log


def test_baseline_is_the_continuum_not_the_mesh():
    cable = preset("papaloapan-sh7-c12")
    mesh = model_context(cable, continuum=False)
    cont = model_context(cable)
    n = np.arange(1, mesh.f0_out.size + 1)
    # the chain's dispersion, (2N/nπ) sin(nπ/2N) with N = 100 segments (REFERENCES §1.9)
    chain = (200 / (n * np.pi)) * np.sin(n * np.pi / 200)
    assert_allclose(mesh.f0_out / cont.f0_out, chain, rtol=2e-5)


def test_demo_log_of_an_ordinary_cable_is_diagnosed_none():
    cable = preset("papaloapan-sh7-c12")
    records = [rec for _, rec in read_field_log(demo_field_log())]
    ans = diagnose_records(cable, records)
    assert ans["verdict"]["effect"] == "none", ans["verdict"]
    assert ans["model"]["continuum"] is True
