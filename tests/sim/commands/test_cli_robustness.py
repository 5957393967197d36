"""Tests of ``rmipp robustness`` through sim.cli.main."""

from __future__ import annotations

import re

import numpy as np
import pytest

from rmipp.resilience.probability import probability_rs_robust
from rmipp.resilience.robustness import is_rs_robust
from rmipp.sim.commands.cli import EXIT_USAGE, main
from rmipp.sim.commands.robustness import load_matrix, random_meeting


def _value(out: str, label: str) -> float:
    match = re.search(rf"{label} = ([0-9.e+-]+|inf)", out)
    assert match, out
    return float(match.group(1))


def test_readme_main_job(capsys) -> None:
    assert main(["robustness", "--random", "6", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    P = random_meeting(6, np.random.SeedSequence(1).spawn(4)[3].generate_state(1)[0])
    expected = probability_rs_robust(P, 2, 2, method="exact").value
    assert _value(out, "P_r") == pytest.approx(expected, abs=1e-6)
    assert "expected rounds" in out
    assert "weakest links" in out
    assert "sampled realisation" in out


def test_same_seed_same_output(capsys) -> None:
    main(
        [
            "robustness",
            "--random",
            "5",
            "--seed",
            "3",
            "--method",
            "monte_carlo",
            "--samples",
            "2000",
        ]
    )
    first = capsys.readouterr().out
    main(
        [
            "robustness",
            "--random",
            "5",
            "--seed",
            "3",
            "--method",
            "monte_carlo",
            "--samples",
            "2000",
        ]
    )
    assert capsys.readouterr().out == first
    assert "monte_carlo" in first


@pytest.mark.parametrize("suffix", [".npy", ".csv"])
def test_matrix_file(tmp_path, capsys, suffix: str) -> None:
    P = np.full((4, 4), 0.8)
    P[0, 1] = 1.0
    path = tmp_path / f"meeting{suffix}"
    if suffix == ".npy":
        np.save(path, P)
    else:
        np.savetxt(path, P, delimiter=",")
    assert main(["robustness", "--matrix", str(path), "--r", "1", "--s", "2"]) == 0
    out = capsys.readouterr().out
    expected = probability_rs_robust(P, 1, 2, method="exact").value
    assert _value(out, "P_r") == pytest.approx(expected, abs=1e-6)


def test_violating_pair_printed_for_non_robust_realisation(tmp_path, capsys) -> None:
    P = np.zeros((4, 4))
    P[0, 1] = P[1, 2] = 1.0  # a path that misses robot 3: never robust
    path = tmp_path / "p.npy"
    np.save(path, P)
    assert main(["robustness", "--matrix", str(path), "--r", "1", "--s", "1"]) == 0
    out = capsys.readouterr().out
    assert _value(out, "P_r") == 0.0
    assert "expected rounds = inf" in out
    assert "violating pair" in out
    assert not is_rs_robust(P > 0, 1, 1)


@pytest.mark.parametrize(
    ("content", "suffix", "match"),
    [
        ("1,2\n3,4\n", ".csv", r"\[0, 1\]"),
        ("0.1,0.2,0.3\n0.4,0.5,0.6\n", ".csv", "square"),
        ("hello,world\n", ".csv", "cannot read"),
        ("0.5", ".txt", r"\.npy or \.csv"),
        ("not numpy", ".npy", "cannot read"),
    ],
)
def test_bad_files_exit_2(tmp_path, capsys, content: str, suffix: str, match: str) -> None:
    path = tmp_path / f"bad{suffix}"
    path.write_text(content)
    assert main(["robustness", "--matrix", str(path)]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert re.search(match, err), err
    assert len(err.strip().splitlines()) == 1
    with pytest.raises(ValueError, match=match):
        load_matrix(path)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--random", "1"], "at least 2 robots"),
        (["--random", "4", "--r", "0"], "r must be >= 1"),
        (["--random", "4", "--s", "5"], "s must be <= n = 4"),
        (["--random", "4", "--top", "-1"], "--top"),
        (["--random", "4", "--method", "monte_carlo", "--samples", "0"], "samples"),
    ],
)
def test_bad_values_exit_2(capsys, argv: list[str], match: str) -> None:
    assert main(["robustness", *argv]) == EXIT_USAGE
    assert re.search(match, capsys.readouterr().err)


def test_missing_file_exit_2(tmp_path, capsys) -> None:
    assert main(["robustness", "--matrix", str(tmp_path / "nope.npy")]) == EXIT_USAGE
    assert "no such file" in capsys.readouterr().err


def test_random_meeting_is_seeded_and_realistic() -> None:
    a, b = random_meeting(7, 5), random_meeting(7, 5)
    np.testing.assert_array_equal(a, b)
    off = ~np.eye(7, dtype=bool)
    assert np.all((a[off] >= 0) & (a[off] <= 1))
    assert np.count_nonzero((a[off] == 0) | (a[off] == 1)) > 0
