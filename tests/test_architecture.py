"""The stage layering (import-linter contracts in pyproject.toml) and the public API."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).with_name("lint-imports")


def lint(src: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(src)}  # the copy comes before the installed package
    return subprocess.run(
        [str(LINT), "--config", str(ROOT / "pyproject.toml"), "--no-cache"],
        cwd=src.parent,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )


@pytest.fixture
def source_copy(tmp_path):
    shutil.copytree(ROOT / "src" / "stepcast", tmp_path / "src" / "stepcast")
    return tmp_path / "src"


def test_the_contracts_hold(source_copy):
    result = lint(source_copy)
    assert result.returncode == 0, result.stdout
    assert "3 kept, 0 broken" in result.stdout


@pytest.mark.parametrize(
    "module, line, broken",
    [
        ("mocap/markers.py", "import mujoco", "Only the simulator imports MuJoCo"),
        ("plan/naive.py", "import stepcast.sim.walker", "run without the simulator"),
        ("gait/cpg.py", "import stepcast.predict.base", "Stages are layered"),
    ],
)
def test_a_forbidden_import_breaks_a_contract(source_copy, module, line, broken):
    path = source_copy / "stepcast" / module
    path.write_text(path.read_text() + f"\n{line}  # noqa\n")
    result = lint(source_copy)
    assert result.returncode != 0
    assert f"{broken}" in result.stdout and "BROKEN" in result.stdout


def test_public_api_is_lazy_and_complete():
    code = (
        "import sys, stepcast; assert 'mujoco' not in sys.modules; "
        "import stepcast.mocap; assert 'mujoco' not in sys.modules; "
        "[getattr(stepcast, name) for name in stepcast.__all__]; print('ok')"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.stdout.strip() == "ok", result.stderr


def test_no_import_cycle():
    """No module imports, directly or through others, a module that imports it (deferred imports
    count: grimp reads every import statement)."""
    import grimp

    graph = grimp.build_graph("stepcast")
    cycles = sorted(
        (a, b)
        for a in graph.modules
        for b in graph.find_modules_directly_imported_by(a)
        if a < b and graph.chain_exists(importer=b, imported=a)
    )
    assert cycles == []
