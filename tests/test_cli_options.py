"""The options fit, reproduce and predict share (gaitladder.cli.options): the same values, the same refusals."""
from __future__ import annotations

import pytest

from cli_helpers import one_line, run
from gaitladder.cli.main import build_parser

REQUIRED = {"fit": ["--model", "4"], "reproduce": [], "predict": ["--model", "4", "--speed", "1.3"]}
SUBJECT = ["--mass", "72.5", "--height", "1.71"]


def _parse(command, *argv, out="o"):
    return build_parser().parse_args([command, *REQUIRED[command], "--out", out, *argv])


def _values(args, names):
    return {n: getattr(args, n) for n in names}


SHARED_BY_ALL = ("mass", "height", "max_iter", "stride_time")
GIVEN_TO_ALL = [*SUBJECT, "--max-iter", "250", "--stride-time", "1.2"]


def test_every_command_reads_the_shared_options_alike():
    got = {c: _values(_parse(c, *GIVEN_TO_ALL), SHARED_BY_ALL) for c in REQUIRED}
    assert got["fit"] == got["reproduce"] == got["predict"] == {"mass": 72.5, "height": 1.71, "max_iter": 250,
                                                                 "stride_time": 1.2}


def test_fit_and_predict_read_nodes_alike_and_fit_and_reproduce_the_fit_options():
    assert _parse("fit", "--nodes", "11").nodes == _parse("predict", "--nodes", "11").nodes == 11
    assert _parse("fit").nodes == _parse("predict").nodes == 21
    argv = ["--seed", "7", "--starts", "3", "--timing", "natural", "--reference", "r.csv", "--method", "shooting",
            "--weighting", "progressive"]
    names = ("seed", "starts", "timing", "reference", "method", "weighting")
    assert _values(_parse("fit", *argv), names) == _values(_parse("reproduce", *argv), names) == {
        "seed": 7, "starts": 3, "timing": "natural", "reference": "r.csv", "method": "shooting",
        "weighting": "progressive"}


def test_defaults_are_the_commands_own():
    """fit and reproduce leave --max-iter to FitOptions (None); predict states its 3000."""
    assert _parse("fit").max_iter is None and _parse("reproduce").max_iter is None
    assert _parse("predict").max_iter == 3000
    assert all(_parse(c).stride_time is None and _parse(c).mass is None for c in REQUIRED)


@pytest.mark.parametrize("command", sorted(REQUIRED))
@pytest.mark.parametrize("option, value, words", [
    ("--max-iter", "0", ("iteration limit", "1 to 100000")),
    ("--max-iter", "many", ("iteration limit",)),
    ("--stride-time", "-1", ("stride time", "> 0 s")),
    ("--mass", "heavy", ("body mass", "kg")),
])
def test_a_bad_shared_value_is_one_line_and_exit_2(capsys, tmp_path, command, option, value, words):
    out = tmp_path / "out"
    one_line(*run(capsys, command, *REQUIRED[command], "--out", out, option, value), *words)
    assert not out.exists()


@pytest.mark.parametrize("command", ["fit", "predict"])
def test_a_bad_node_count_is_one_line_and_exit_2(capsys, tmp_path, command):
    one_line(*run(capsys, command, *REQUIRED[command], "--out", tmp_path / "o", "--nodes", "3"), "node count",
             "4 to 201")


MULTISTART = {"fit": ["fit", "--model", "4"], "reproduce": ["reproduce"], "cohort": ["cohort", "m.csv"]}


def test_fit_reproduce_and_cohort_read_seed_and_starts_alike():
    got = {c: _values(build_parser().parse_args([*argv, "--out", "o", "--seed", "7", "--starts", "1000"]),
                      ("seed", "starts")) for c, argv in MULTISTART.items()}
    assert got["fit"] == got["reproduce"] == got["cohort"] == {"seed": 7, "starts": 1000}


@pytest.mark.parametrize("command", sorted(MULTISTART))
@pytest.mark.parametrize("option, value, words", [
    ("--starts", "0", ("starts", "1 to 1000")),
    ("--starts", "1001", ("starts", "1 to 1000")),
    ("--seed", "-1", ("seed", "0 to")),
    ("--seed", "1.5", ("seed",)),
])
def test_a_bad_seed_or_starts_is_the_same_one_line_refusal_everywhere(capsys, tmp_path, command, option, value,
                                                                     words):
    """One rule (cli.options.add_multistart_options): the cohort once took --starts 5000 that fit refused."""
    out = tmp_path / "out"
    one_line(*run(capsys, *MULTISTART[command], "--out", out, option, value), *words)
    assert not out.exists()
