"""`shm static` and `shm modes` (CONTRACT.md command line)."""

import json

import pytest

from service.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_static_json(capsys):
    code, out, _ = run(capsys, "static", "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["H_n"] == pytest.approx(2_521_257, rel=1e-5)
    assert doc["table_H_n"] == pytest.approx(252_230 * 9.80665)


def test_modes_json_contract(capsys):
    code, out, _ = run(capsys, "modes", "--json", "--modes", "3")
    assert code == 0
    doc = json.loads(out)
    rows = doc["modes"]
    assert len(rows) == 6
    for row in rows:
        assert {"n", "plane", "frequency_hz", "damping_ratio", "symmetric"} <= set(row)
    out_plane = [r for r in rows if r["plane"] == "out"]
    assert [r["n"] for r in out_plane] == [1, 2, 3]
    # seed's 7.8 kg/s per node: damped frequency of mode 1, ζ1 ≈ 1.23 %
    assert out_plane[0]["frequency_hz"] == pytest.approx(1.46823, abs=2e-5)
    assert out_plane[0]["damping_ratio"] == pytest.approx(1.231e-2, rel=3e-3)
    assert [r["symmetric"] for r in out_plane] == [True, False, True]


def test_modes_mass_nodes_and_dampers(capsys):
    code, out, _ = run(
        capsys,
        "modes",
        "--json",
        "--modes",
        "1",
        "--m",
        "38.36",
        "--nodes",
        "101",
        "--damper",
        "s=1.87,c=1.6e5",
        "--damper",
        "s=3,c=1e4,axis=y",
    )
    assert code == 0
    doc = json.loads(out)
    assert doc["m_kg_per_m"] == 38.36
    assert len(doc["dampers"]) == 2
    zo = next(r for r in doc["modes"] if r["plane"] == "out")["damping_ratio"]
    assert zo == pytest.approx(1.022e-2 + 1.23e-2 * (36.7584 / 38.36), rel=0.03)
    code, text, _ = run(capsys, "modes", "--modes", "2")
    assert code == 0 and "frequency_hz" in text and "out" in text


@pytest.mark.parametrize(
    "argv, field",
    [
        (["modes", "--damper", "s=2,c=-1"], "damper"),
        (["modes", "--damper", "s=0.1,c=10"], "damper"),
        (["modes", "--nodes", "3"], "nodes"),
        (["modes", "--modes", "0"], "--modes"),
        (["modes", "--m", "-3"], "--m"),
        (["modes", "no-such-cable"], "CABLE"),
    ],
)
def test_modes_bad_input_exit_2(capsys, argv, field):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    assert field in err
