"""`shm diagnose` and `shm gap-benchmark`: answers, exit codes, error paths."""

from __future__ import annotations

import json

import pytest

from service.cli import main
from tests.service.diag_records import diag_record_bodies


@pytest.fixture(scope="module")
def record_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("diag")
    paths = []
    for k, body in enumerate(diag_record_bodies(8)):
        p = d / f"r{k}.json"
        p.write_text(json.dumps(body))
        paths.append(str(p))
    return paths


def test_diagnose_json_gives_the_api_answer(record_files, capsys):
    rc = main(["diagnose", "--json", "--block-windows", "2", "--folds", "4", *record_files])
    out = capsys.readouterr()
    assert rc == 0, out.err
    doc = json.loads(out.out)
    assert set(doc) >= {"baseline", "where", "effects", "verdict", "inputs"}
    assert set(doc["baseline"]) >= {"frequency_rms_pct", "damping_rms_pct"}
    for e in doc["effects"]:
        assert set(e) >= {
            "effect",
            "parameters",
            "holdout_gap_before",
            "holdout_gap_after",
            "shrink_pct",
            "evidence",
        }
    # modal-superposition records of the model's own cable: nothing to explain
    assert doc["verdict"]["effect"] == "none"
    assert len(doc["inputs"]["records"]) == 8 and len(doc["inputs"]["blocks"]) == 4


def test_diagnose_table_for_a_person(record_files, capsys):
    rc = main(["diagnose", "--block-windows", "2", "--folds", "4", *record_files])
    out = capsys.readouterr().out
    assert rc == 0
    assert out.startswith("verdict: none") and "effects (best first):" in out


def test_diagnose_bad_input_exits_2(record_files, tmp_path, capsys):
    assert main(["diagnose", str(tmp_path / "missing.json")]) == 2
    assert "does not exist" in capsys.readouterr().err
    rc = main(["diagnose", "--candidates", "gremlins", "--block-windows", "2", *record_files])
    assert rc == 2
    assert "candidates" in capsys.readouterr().err
    # too few records for held-out blocks
    assert main(["diagnose", *record_files[:3]]) == 2
    assert "blocks" in capsys.readouterr().err
    assert main(["diagnose", "--modes", "1", *record_files]) == 2


def test_gap_benchmark_rejects_unknown_effect(capsys):
    assert main(["gap-benchmark", "--effects", "gremlins", "--cases", "1"]) == 2
    assert "effects" in capsys.readouterr().err


def test_gap_benchmark_sizes_default_to_a_day_and_blocks_span_it(monkeypatch, capsys):
    import model.diagnosis.benchmark as bm

    seen = []

    def fake(**kw):
        seen.append(kw["config"])
        return bm.summarise([], seed=kw["seed"], config=kw["config"])

    monkeypatch.setattr(bm, "gap_benchmark", fake)
    assert main(["gap-benchmark", "--cases", "1", "--json"]) == 0
    assert main(["gap-benchmark", "--cases", "1", "--blocks", "6", "--windows", "3", "--json"]) == 0
    assert main(["gap-benchmark", "--cases", "1", "--days", "7", "--json"]) == 0
    assert main(["gap-benchmark", "--cases", "1", "--days", "3", "--blocks", "6", "--json"]) == 0
    assert main(["gap-benchmark", "--cases", "1", "--scale-prior-pct", "0.1", "--json"]) == 0
    day, small, week, three, known = seen
    # the diagnosis is told nothing of the scale unless asked (the field's case)
    assert day.scale_prior_pct is None and known.scale_prior_pct == 0.1
    assert (day.n_blocks, day.windows_per_block, day.block_spacing_s) == (24, 10, 3600.0)
    assert (small.n_blocks, small.windows_per_block) == (6, 3)
    assert small.n_blocks * small.block_spacing_s == 86400.0
    # --days: that many days of hourly blocks (or --blocks per day)
    assert (week.n_blocks, week.block_spacing_s) == (168, 3600.0)
    assert (three.n_blocks, three.block_spacing_s) == (18, 4 * 3600.0)


def test_gap_benchmark_rejects_a_scale_prior_that_is_not_positive(capsys):
    for bad in ("0", "-0.1"):
        assert main(["gap-benchmark", "--cases", "1", "--scale-prior-pct", bad]) == 2
        assert "scale_prior_pct" in capsys.readouterr().err


def test_gap_benchmark_run_passes_the_truths_to_run(monkeypatch, capsys):
    import model.diagnosis.benchmark as bm

    seen = []

    def fake(**kw):
        seen.append(kw["run_effects"])
        return bm.summarise([], seed=kw["seed"], config=kw["config"])

    monkeypatch.setattr(bm, "gap_benchmark", fake)
    assert main(["gap-benchmark", "--cases", "1", "--json"]) == 0
    assert main(["gap-benchmark", "--cases", "1", "--run", "none, damper", "--json"]) == 0
    assert seen == [None, ["none", "damper"]]
