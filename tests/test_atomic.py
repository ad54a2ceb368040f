"""Atomic outputs: all or nothing, and nothing left behind."""

import json

import pytest

from stepcast.atomic import atomic_directory, atomic_file, json_signature, write_json


def test_directory_appears_whole_or_not_at_all(tmp_path):
    target = tmp_path / "out"
    with pytest.raises(RuntimeError), atomic_directory(target) as tmp:
        (tmp / "half.txt").write_text("x")
        raise RuntimeError("stage failed")
    assert not target.exists() and list(tmp_path.iterdir()) == []
    with atomic_directory(target) as tmp:
        (tmp / "done.txt").write_text("y")
        assert not target.exists()  # invisible until the block succeeds
    assert (target / "done.txt").read_text() == "y"
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_file_keeps_the_old_content_on_failure(tmp_path):
    target = tmp_path / "a.json"
    write_json(target, {"b": 1, "a": [1, 2]})
    signed = {"a": [1, 2], "b": 1, "signature": json_signature({"a": [1, 2], "b": 1})}
    assert target.read_text() == json.dumps(signed, indent=2) + "\n"  # key-sorted, signed
    with pytest.raises(ValueError), atomic_file(target) as tmp:
        tmp.write_text("garbage")
        raise ValueError
    assert json.loads(target.read_text()) == signed
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]
    with pytest.raises(TypeError):  # not JSON-serialisable: the file stays as it was
        write_json(target, {"x": object()})
    assert json.loads(target.read_text()) == signed
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def test_an_interrupt_in_the_swap_keeps_the_output(tmp_path, monkeypatch):
    """A signal between the two renames of a replace (old output aside, new one in) takes effect
    once both are done: without ``interrupts.deferred`` the output is gone."""
    import signal
    from pathlib import Path

    from stepcast.interrupts import Interrupted, handled

    target = tmp_path / "out"
    with atomic_directory(target) as tmp:
        (tmp / "a.txt").write_text("old")
    rename = Path.rename

    def rename_then_signal(self, to):
        moved = rename(self, to)
        if self == target:  # the old output set aside: the new one is not in yet
            signal.raise_signal(signal.SIGTERM)
        return moved

    monkeypatch.setattr(Path, "rename", rename_then_signal)
    with handled(), pytest.raises(Interrupted):
        with atomic_directory(target) as tmp:
            (tmp / "a.txt").write_text("new")
    assert (target / "a.txt").read_text() == "new"
