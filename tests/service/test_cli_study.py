"""``shm simulate`` and ``shm damper-study``: JSON shapes, files, exit codes."""

from __future__ import annotations

import json

import pytest

from service.cli import main
from service.mcap_io import read_field_log

SMALL_STUDY = [
    "--scenario",
    "fluctuating,U=12,duration=6,fmax=5,seed=2",
    "--nodes",
    "21",
    "--every",
    "5",
    "--points",
    "0,3,9",
    "--spacing",
    "2.5",
    "--workers",
    "1",
]


def test_simulate_json_and_field_log(tmp_path, capsys):
    out = tmp_path / "sim.mcap"
    args = ["simulate", "--scenario", "fluctuating,U=10,seed=1", "--duration", "3"]
    code = main([*args, "--nodes", "21", "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    doc = json.loads(captured.out)  # one JSON document on stdout, nothing else
    assert doc["summary"]["max_displacement_m"] > 0 and doc["mcap_path"] == str(out)
    assert "simulate:" in captured.err  # progress on stderr
    windows = read_field_log(out.read_bytes(), window_s=1.0)
    assert windows[0][0] == "SH7-C12" and windows[0][1].sample_rate_hz == 60.0


def test_simulate_table(capsys):
    code = main(["simulate", "--scenario", "constant,U=15", "--duration", "1", "--nodes", "21"])
    out = capsys.readouterr().out
    assert code == 0 and "max displacement" in out and "tension range lower" in out


def test_damper_study_json_contract_shape(capsys):
    code = main(["damper-study", *SMALL_STUDY, "--json", "--quiet"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert captured.err == ""
    doc = json.loads(captured.out)
    need = {"upper_node", "s_m", "lower_point", "max_displacement_m", "feasibility", "score"}
    assert len(doc["configurations"]) == 9
    assert all(need <= set(r) for r in doc["configurations"])
    assert need <= set(doc["best_unconstrained"]) and need <= set(doc["recommendation"])
    assert doc["recommendation"]["within_limit"] and doc["recommendation"]["effective"]
    assert doc["geometry"]["spacing_m"] == 2.5


def test_damper_study_table(capsys):
    code = main(["damper-study", *SMALL_STUDY, "--time-domain", "none", "--top", "3"])
    out = capsys.readouterr().out
    assert code == 0 and "recommendation: node" in out and "(screening)" in out


def test_damper_study_says_when_nothing_lies_within_the_limit(capsys):
    argv = ["damper-study", *SMALL_STUDY, "--time-domain", "none", "--points", "3"]
    argv += ["--z-limit", "2"]  # the ring is 2.5 m out of the plane
    code = main(argv)
    out = capsys.readouterr().out
    assert code == 0 and "recommendation: none (no configuration" in out
    code = main([*argv, "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert doc["recommendation"] is None and doc["best_within_limit"] is None
    assert doc["best_unconstrained"]["lower_point"] == 3


@pytest.mark.parametrize(
    "argv, field",
    [
        (["simulate", "--scenario", "gale"], "scenario"),
        (["simulate", "--scenario", "constant,U=-3"], "scenario: U"),
        (["simulate", "--scenario", "fluctuating,seed=-1"], "scenario: seed"),
        (["simulate", "--scenario", "constant", "--duration", "-1"], "duration_s"),
        (["simulate", "--scenario", "constant", "--out", "x.txt"], "--out"),
        (["simulate", "--scenario", "constant", "--damper", "c=3"], "damper"),
        (["damper-study", "--points", "0,x"], "--points"),
        (["damper-study", "--weights", "length"], "--weights"),
        (["damper-study", "--damper", "magic"], "damper"),
        (["damper-study", "--every", "0"], "every"),
        (["damper-study", "--scenario", "fluctuating,TI=3"], "scenario: TI"),
        (["damper-study", "no-such-cable"], "CABLE"),
    ],
)
def test_bad_input_exits_2_with_a_reason(argv, field, capsys):
    code = main(argv)
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert code == 2 and err and "\n" not in err
    assert f"error: {field}" in err  # the reason names the field first
    assert captured.out == ""  # nothing on stdout (no partial table or JSON)
