"""A failed run never replaces a good result: a fit (or reproduction) that did not converge goes beside the existing output, exit code 3."""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from gaitladder.cli.main import main


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def tree(d: Path) -> dict:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def good_fit(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("good") / "fit3"
    assert main(["-q", "fit", "--model", "3", "--starts", "1", "--out", str(d)]) == 0
    assert json.loads((d / "fit.json").read_text())["success"] is True
    return d


def test_non_converging_fit_is_written_beside_a_good_one(capsys, good_fit, tmp_path):
    import shutil
    out = tmp_path / "fit3"
    shutil.copytree(good_fit, out)
    before = tree(out)
    code, _, err = run(capsys, "fit", "--model", "3", "--starts", "1", "--max-iter", "1", "--out", out)
    assert code == 3, err
    assert tree(out) == before  # the good result is untouched
    beside = [p for p in tmp_path.iterdir() if p.name.startswith("fit3.failed-")]
    assert len(beside) == 1, os.listdir(tmp_path)
    summary = json.loads((beside[0] / "fit.json").read_text())
    assert summary["success"] is False and summary["options"]["max_iter"] == 1
    assert str(beside[0]) in err and "did not converge" in err
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_non_converging_fit_with_no_previous_result_goes_to_out(capsys, tmp_path):
    out = tmp_path / "fit3"
    code, _, err = run(capsys, "-q", "fit", "--model", "3", "--starts", "1", "--max-iter", "1", "--out", out)
    assert code == 3, err
    assert json.loads((out / "fit.json").read_text())["success"] is False
    assert os.listdir(tmp_path) == ["fit3"]
    # ... and a failed result is itself no good result: a converged fit then replaces it.
    assert main(["-q", "fit", "--model", "3", "--starts", "1", "--out", str(out)]) == 0
    assert json.loads((out / "fit.json").read_text())["success"] is True
    assert os.listdir(tmp_path) == ["fit3"]


def test_non_converging_reproduction_is_written_beside_a_good_one(capsys, tmp_path):
    out = tmp_path / "repro"
    out.mkdir()
    (out / "reproduce.json").write_text('{"all_converged": true}\n')
    (out / "table1.md").write_text("the good table\n")
    before = tree(out)
    code, _, err = run(capsys, "-q", "reproduce", "--models", "3", "--starts", "1", "--max-iter", "1", "--out", out)
    assert code == 3, err
    assert tree(out) == before
    beside = [p for p in tmp_path.iterdir() if p.name.startswith("repro.failed-")]
    assert len(beside) == 1
    summary = json.loads((beside[0] / "reproduce.json").read_text())
    assert summary["all_converged"] is False and summary["converged"] == {"3": False}
    assert (beside[0] / "model3" / "fit.json").is_file()


def test_holds_good_result(tmp_path):
    from gaitladder.storage.atomic import holds_good_result
    d = tmp_path / "d"
    assert not holds_good_result(d, summary="fit.json")
    d.mkdir()
    assert not holds_good_result(d, summary="fit.json")  # empty
    (d / "notes.txt").write_text("someone's work")
    assert holds_good_result(d, summary="fit.json")  # unknown content is kept
    (d / "fit.json").write_text('{"success": false}')
    assert not holds_good_result(d, summary="fit.json")
    (d / "fit.json").write_text('{"success": true}')
    assert holds_good_result(d, summary="fit.json")
