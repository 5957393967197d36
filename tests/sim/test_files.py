"""Files written whole or not at all (:mod:`rmipp.sim.files`)."""

from __future__ import annotations

import json
import os
import stat

import numpy as np
import pytest

from rmipp.sim.files import atomic_file, atomic_path, atomic_write_text


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_text_file_is_written_with_the_permissions_of_open(tmp_path) -> None:
    target = tmp_path / "sub" / "out.json"
    with atomic_file(target) as fh:
        json.dump({"a": 1, "name": "r\u00f6bot"}, fh)
        assert not target.exists(), "the target must not appear before the block ends"
    assert json.loads(target.read_text(encoding="utf-8")) == {"a": 1, "name": "r\u00f6bot"}
    plain = tmp_path / "plain"
    plain.write_text("x")
    assert stat.S_IMODE(target.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~_umask()
    assert sorted(p.name for p in target.parent.iterdir()) == ["out.json"]


def test_binary_file_round_trips_through_numpy(tmp_path) -> None:
    target = tmp_path / "plan.npz"
    values = np.arange(12.0).reshape(3, 4)
    with atomic_file(target, "wb") as fh:
        np.savez(fh, key=np.array("k"), values=values)
    with np.load(target) as data:
        assert str(data["key"][()]) == "k"
        np.testing.assert_array_equal(data["values"], values)


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_a_failure_keeps_the_old_content_and_leaves_nothing(tmp_path, error) -> None:
    target = tmp_path / "results.jsonl"
    target.write_text("old\n")
    def write_half() -> None:
        with atomic_file(target) as fh:
            fh.write("half of the new")
            raise error("stop")

    with pytest.raises(error):
        write_half()
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.jsonl"]


def test_a_failure_without_a_target_creates_none(tmp_path) -> None:
    target = tmp_path / "new.rrd"
    def write_part() -> None:
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"partial")
            raise ValueError("stop here")

    with pytest.raises(ValueError, match="stop here"):
        write_part()
    assert list(tmp_path.iterdir()) == []


def test_temporary_path_is_hidden_beside_the_target(tmp_path) -> None:
    target = tmp_path / "q-1.rrd"
    with atomic_path(target) as tmp:
        assert tmp.parent == tmp_path
        assert tmp.name.startswith(".q-1.rrd.")
        assert tmp.name.endswith(".part")
        assert tmp.exists()
        tmp.write_bytes(b"whole")
    assert not tmp.exists()
    assert target.read_bytes() == b"whole"


def test_replacing_keeps_readers_of_the_old_file_intact(tmp_path) -> None:
    """The rename replaces the directory entry: a file opened before still reads the old
    content in full (no truncation in place)."""
    target = tmp_path / "manifest.json"
    target.write_text("old content\n")
    with target.open() as reader:
        with atomic_file(target) as fh:
            fh.write("new content\n")
        assert reader.read() == "old content\n"
    assert target.read_text() == "new content\n"


def test_mode_is_checked(tmp_path) -> None:
    with pytest.raises(ValueError, match="mode must be 'w' or 'wb'"), atomic_file(
        tmp_path / "x", "a"
    ):
        pass
    assert list(tmp_path.iterdir()) == []


def test_write_text_is_utf8_and_returns_the_path(tmp_path) -> None:
    target = tmp_path / "summary.md"
    assert atomic_write_text(target, "err(s_k) \u00b1 0.1\n") == target
    assert target.read_bytes() == "err(s_k) \u00b1 0.1\n".encode()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.md"]
