"""Atomic outputs: all or nothing, and nothing left behind."""

import json

import pytest

from stepcast.atomic import atomic_directory, atomic_file, write_json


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
    assert target.read_text() == json.dumps({"a": [1, 2], "b": 1}, indent=2) + "\n"
    with pytest.raises(ValueError), atomic_file(target) as tmp:
        tmp.write_text("garbage")
        raise ValueError
    assert json.loads(target.read_text()) == {"a": [1, 2], "b": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]
    with pytest.raises(TypeError):  # not JSON-serialisable: the file stays as it was
        write_json(target, {"x": object()})
    assert json.loads(target.read_text()) == {"a": [1, 2], "b": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]
