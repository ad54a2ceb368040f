"""The CLI against generated bad input: files with flipped bits in every section and truncated at
random lengths, TOML and JSON mutated field by field, out-of-range and non-finite numbers, odd paths.

Every case must end with exit 2 and one line on stderr, never a traceback or an "internal error",
and must leave its input files as they were and nothing half-written behind. A case whose damage
cannot be seen (a flipped bit in a C3D marker description, a coordinate off by a millimetre) may
also succeed, but then only with finite, physically possible numbers.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stepcast.cli import main
from stepcast.gait.control import GaitConfig
from stepcast.robot.dimensions import NOMINAL
from stepcast.robot.individuals import Imperfections
from stepcast.sim.session import C3D, GAIT_LOG, METADATA

GENERATOR_SEED = 2026
KIDSIZE_REACH = 0.6  # [m]: no footstep of ariane is longer (twice her leg, 0.58 m)


@dataclass
class Case:
    """One bad input: the command, and what to build before running it."""

    name: str
    argv: list[str]
    build: str = ""  # "session", "robot", "model", "steps", "obstacles", or nothing
    mutation: dict = field(default_factory=dict)
    may_succeed: bool = False  # damage that no check can see: success allowed, if plausible


def _flips(section: str, n: int, rng) -> list[Case]:
    return [
        Case(
            f"c3d-{section}-flip-{i}",
            ["steps", "{session}", "--out", "{out}/s.parquet"],
            "session",
            {"file": C3D, "section": section, "seed": int(rng.integers(1 << 30))},
            may_succeed=True,
        )
        for i in range(n)
    ]


def _cases() -> list[Case]:
    rng = np.random.default_rng(GENERATOR_SEED)
    cases: list[Case] = []
    # -- C3D: flipped bits in every section, truncation at random lengths
    cases += _flips("header", 10, rng) + _flips("parameters", 20, rng) + _flips("data", 25, rng)
    cases += [
        Case(
            f"c3d-truncated-{i}",
            ["steps", "{session}", "--out", "{out}/s.parquet"],
            "session",
            {"file": C3D, "truncate": float(rng.uniform(0.0, 0.999))},
        )
        for i in range(20)
    ]
    # -- the session's other files
    cases += [
        Case(
            f"gait-log-truncated-{i}",
            ["steps", "{session}", "--out", "{out}/s.parquet"],
            "session",
            {"file": GAIT_LOG, "truncate": float(rng.uniform(0.0, 0.99))},
        )
        for i in range(8)
    ]
    for i, (column, value) in enumerate(
        [("sagittal", 7.0), ("turn", np.nan), ("phase", np.inf), ("support", "middle")]
    ):
        cases.append(
            Case(
                f"gait-log-{column}-{i}",
                ["steps", "{session}", "--out", "{out}/s.parquet"],
                "session",
                {"file": GAIT_LOG, "column": column, "value": value},
            )
        )
    for path, value in [
        (("format",), "stepcast-session/9"),
        (("robot",), None),
        (("robot", "gait"), "fast"),
        (("robot", "gait", "step_frequency"), 1e9),
        (("robot", "gait", "step_frequency"), "x"),
        (("robot", "gait", "sagittal_gain"), None),
        (("robot", "gait", "trunk_lean"), math.nan),
        (("robot", "gait", "bogus"), 1.0),
        (("robot", "name"), ["a"]),
        (("robot", "gait"), [1, 2]),
        (("robot",), "ariane"),
        ((), [1, 2, 3]),
    ]:
        cases.append(
            Case(
                f"session-json-{'.'.join(path) or 'root'}-{value!r}",
                ["steps", "{session}", "--out", "{out}/s.parquet"],
                "session",
                {"file": METADATA, "json": path, "value": value},
            )
        )
    cases += [
        Case(
            f"session-json-truncated-{i}",
            ["steps", "{session}", "--out", "{out}/s.parquet"],
            "session",
            {"file": METADATA, "truncate": float(rng.uniform(0.0, 0.99))},
        )
        for i in range(3)
    ]
    # -- robot TOML, field by field, values no field accepts
    fields = (
        [("dimensions", f) for f in NOMINAL.to_dict()]
        + [("imperfections", f) for f in Imperfections().to_dict()]
        + [("gait", f) for f in GaitConfig().to_dict()]
    )
    bad_values = ['"text"', "nan", "-1e9", "1e9", "[1.0, 2.0]", "true", "{ a = 1 }"]
    for n, i in enumerate(rng.choice(len(fields), 40, replace=True)):
        section, name = fields[int(i)]
        value = bad_values[int(rng.integers(len(bad_values)))]
        if (section, name, value) in (("imperfections", "elasticity", "1e9"),):
            value = "-1e9"  # a gear this stiff is valid (rigid)
        if value == "[1.0, 2.0]" and name.endswith("_delta"):
            value = "[1.0, 2.0, 3.0]"  # per-leg fields take two numbers
        cases.append(
            Case(
                f"robot-{section}-{name}-{value}-{n}",
                ["walk", "--robot", "{input}/robot.toml", "--minutes", "0.05", "--out", "{out}/w"],
                "robot",
                {"section": section, "name": name, "value": value},
            )
        )
    cases.append(
        Case(
            "robot-toml-garbage",
            ["walk", "--robot", "{input}/robot.toml", "--minutes", "0.05", "--out", "{out}/w"],
            "robot",
            {"raw": "[dimensions\nthigh = "},
        )
    )
    # -- model JSON, leaf by leaf
    leaves = [("axes", a, k) for a in ("sagittal", "lateral", "yaw") for k in ("coef", "intercept")]
    leaves += [("axes", a, "residual_std") for a in ("sagittal", "lateral", "yaw")]
    leaves += [("configuration", "gait", "step_frequency"), ("configuration", "c")]
    leaves += [("provenance", "steps"), ("feature",), ("format",), ("axes",), ("configuration",)]
    model_values = [math.nan, None, "x", 1e300, -1e300, True, [], {}]
    for i in range(36):
        leaf = leaves[i % len(leaves)]
        value = model_values[int(rng.integers(len(model_values)))]
        cases.append(
            Case(
                f"model-{'.'.join(leaf)}-{value!r}-{i}",
                [
                    "predict",
                    "--model",
                    "{input}/model.json",
                    "--command",
                    "0.2,0,0",
                    "--leg",
                    "left",
                ],
                "model",
                {"json": leaf, "value": value},
            )
        )
    cases.append(
        Case(
            "model-truncated",
            ["predict", "--model", "{input}/model.json", "--command", "0.2,0,0", "--leg", "left"],
            "model",
            {"truncate": 0.5},
        )
    )
    # -- the steps table
    for column, value in [
        ("sagittal", 5.0),
        ("q_sagittal", 1e18),
        ("q_lateral", -30.0),
        ("leg", "middle"),
        ("q_yaw", "x"),
        ("lateral", -np.inf),
    ]:
        cases.append(
            Case(
                f"steps-{column}-{value!r}",
                ["fit", "{input}/steps.parquet", "--out", "{out}/m.json"],
                "steps",
                {"column": column, "value": value},
            )
        )
    cases += [
        Case(
            "steps-empty",
            ["fit", "{input}/steps.parquet", "--out", "{out}/m.json"],
            "steps",
            {"rows": 0},
        ),
        Case(
            "steps-two-rows",
            ["fit", "{input}/steps.parquet", "--out", "{out}/m.json"],
            "steps",
            {"rows": 2},
        ),
        Case(
            "steps-no-q",
            ["fit", "{input}/steps.parquet", "--out", "{out}/m.json"],
            "steps",
            {"drop": "q_sagittal"},
        ),
        Case(
            "steps-truncated",
            ["fit", "{input}/steps.parquet", "--out", "{out}/m.json"],
            "steps",
            {"truncate": 0.6},
        ),
    ]
    # -- numbers out of range or not finite
    walk = ["walk", "--minutes", "0.05", "--out", "{out}/w"]
    for option, value in [
        ("--minutes", "nan"),
        ("--minutes", "-1"),
        ("--minutes", "0"),
        ("--minutes", "inf"),
        ("--minutes", "601"),
        ("--minutes", "1e999"),
        ("--seed", "-1"),
        ("--seed", "1.5"),
        ("--seed", "x"),
        ("--physics-dt", "0"),
        ("--physics-dt", "0.5"),
        ("--physics-dt", "nan"),
        ("--physics-dt", "0.003"),
        ("--capture-rate", "1e6"),
        ("--capture-rate", "7"),
        ("--gait-rate", "0"),
        ("--gait-rate", "nan"),
        ("--gait-rate", "33"),
        ("--noise", "nan"),
        ("--noise", "-1"),
        ("--noise", "1e6"),
    ]:
        cases.append(Case(f"walk{option}={value}", [*walk, option, value]))
    predict = ["predict", "--model", "{input}/model.json", "--leg", "left"]
    for value in [
        "nan,0,0",
        "inf,0,0",
        "2,0,0",
        "-1.5,0,0",
        "a,b,c",
        "1,0",
        "",
        "1e999,0,0",
        "-inf,0,0",
        "0,0,0,0",
        "0;0;0",
    ]:
        cases.append(Case(f"command={value}", [*predict, "--command", value], "model"))
    plan = ["plan", "--foot", "left", "--out", "{out}/p"]
    for value in ["nan,0,0", "inf,0,0", "1e9,0,0", "0,0,nan", "0.0,-0.06,0", "-100,0,0", "1,2"]:
        cases.append(Case(f"target={value}", [*plan, "--target", value]))
    steps = ["steps", "{session}", "--out", "{out}/s.parquet"]
    for option, value in [
        ("--threshold", "nan"),
        ("--threshold", "-1"),
        ("--lookback", "1e9"),
        ("--lookback", "0"),
        ("--max-gap", "-1"),
        ("--max-gap", "inf"),
        ("--velocity-weight", "inf"),
    ]:
        cases.append(Case(f"steps{option}={value}", [*steps, option, value], "session"))
    # -- odd paths
    for name, argv, build in [
        ("out-empty", ["walk", "--minutes", "0.05", "--out", ""], ""),
        ("out-blank", ["walk", "--minutes", "0.05", "--out", " "], ""),
        ("out-proc", ["walk", "--minutes", "0.05", "--out", "/proc/stepcast/x"], ""),
        (
            "out-under-a-file",
            ["walk", "--minutes", "0.05", "--out", "{input}/robot.toml/x"],
            "robot-ok",
        ),
        ("out-is-a-file", ["walk", "--minutes", "0.05", "--out", "{input}/robot.toml"], "robot-ok"),
        ("out-too-long", ["walk", "--minutes", "0.05", "--out", "{out}/" + "x" * 300], ""),
        ("fit-out-is-a-directory", ["fit", "{input}/steps.parquet", "--out", "{input}"], "steps"),
        ("steps-out-not-parquet", ["steps", "{session}", "--out", "{out}/s.csv"], "session"),
        ("steps-input-missing", ["steps", "{out}/missing", "--out", "{out}/s.parquet"], ""),
        (
            "steps-input-a-file",
            ["steps", "{input}/robot.toml", "--out", "{out}/s.parquet"],
            "robot-ok",
        ),
        (
            "model-missing",
            ["predict", "--model", "{out}/none.json", "--command", "0,0,0", "--leg", "left"],
            "",
        ),
        (
            "model-a-directory",
            ["predict", "--model", "{input}", "--command", "0,0,0", "--leg", "left"],
            "model",
        ),
        (
            "robot-missing",
            ["walk", "--robot", "{out}/none.toml", "--minutes", "0.05", "--out", "{out}/w"],
            "",
        ),
        ("robot-unknown", ["walk", "--robot", "bob", "--minutes", "0.05", "--out", "{out}/w"], ""),
        (
            "robot-random-bad-seed",
            ["walk", "--robot", "random:-3", "--minutes", "0.05", "--out", "{out}/w"],
            "",
        ),
        (
            "render-session-missing",
            ["render", "--session", "{out}/none", "--out", "{out}/a.gif"],
            "",
        ),
        (
            "groups-with-session",
            ["steps", "{session}", "--groups", "{out}/g.toml", "--out", "{out}/s.parquet"],
            "session",
        ),
    ]:
        cases.append(Case(name, argv, build))
    # -- stepcast kick (issue 29): balls, goals and obstacles files it cannot use
    kick = ["kick", "--out", "{out}/k", "--no-gif"]
    one = "[[obstacle]]\nx = 1.0\ny = 0.0\n"
    for name, extra, raw in [
        ("kick-ball-inside-obstacle", ["--ball", "1.05,0", "--goal", "3,0"], one),
        ("kick-obstacle-on-robot", ["--ball", "1,0.5", "--goal", "3,0"], "[[obstacle]]\nx = 0.1\ny = 0\n"),
        ("kick-goal-nan", ["--ball", "1,0", "--goal", "nan,0"], ""),
        ("kick-ball-inf", ["--ball", "inf,0", "--goal", "3,0"], ""),
        ("kick-goal-on-ball", ["--ball", "1,0", "--goal", "1.01,0"], ""),
        ("kick-ball-out-of-reach", ["--ball", "30,0", "--goal", "31,0"], ""),
        ("kick-ball-three-values", ["--ball", "1,0,0", "--goal", "3,0"], ""),
        ("kick-obstacles-not-toml", ["--ball", "1,0", "--goal", "3,0"], "x = = 1\n"),
        ("kick-obstacles-no-y", ["--ball", "1,0", "--goal", "3,0"], "[[obstacle]]\nx = 0.5\n"),
        ("kick-obstacles-extra-key", ["--ball", "1,0", "--goal", "3,0"], one + "z = 1\n"),
        ("kick-obstacles-text", ["--ball", "1,0", "--goal", "3,0"], "[[obstacle]]\nx = 'a'\ny = 0\n"),
        ("kick-obstacles-too-fast", ["--ball", "1,0", "--goal", "3,0"], one + "vx = 1.0\n"),
        ("kick-obstacles-too-many", ["--ball", "2,0", "--goal", "3,0"], one * 4),
        ("kick-obstacles-other-table", ["--ball", "1,0", "--goal", "3,0"], "[robot]\nx = 1\n"),
        ("kick-obstacles-not-tables", ["--ball", "1,0", "--goal", "3,0"], "obstacle = 3\n"),
        ("kick-naive-and-model", ["--ball", "1,0", "--goal", "3,0", "--naive", "--model", "{input}/m.json"], ""),
    ]:  # fmt: skip
        obstacles = ["--obstacles", "{input}/obstacles.toml"] if raw else []
        cases.append(Case(name, [*kick, *extra, *obstacles], "obstacles", {"raw": raw}))
    cases.append(
        Case("kick-obstacles-missing", [*kick, "--ball", "1,0", "--goal", "3,0", "--obstacles",
                                         "{input}/none.toml"])
    )  # fmt: skip
    return cases


CASES = _cases()


def test_at_least_200_cases():
    assert len(CASES) >= 200 and len({c.name for c in CASES}) == len(CASES)


# -- building the inputs --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_session(tmp_path_factory) -> Path:
    from stepcast.robot.individuals import ariane
    from stepcast.sim.session import walk_session

    out = tmp_path_factory.mktemp("fuzz") / "small"
    walk_session(ariane(), minutes=0.25, seed=5, out=out)
    return out


@pytest.fixture(scope="module")
def good_files(ariane_session, tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("good")
    assert main(["steps", str(ariane_session), "--out", str(folder / "steps.parquet")]) == 0
    assert main(["fit", str(folder / "steps.parquet"), "--out", str(folder / "model.json")]) == 0
    return {"steps": folder / "steps.parquet", "model": folder / "model.json"}


def _set(doc, path, value):
    if not path:
        return value
    node = doc
    for key in path[:-1]:
        node = node[key] if isinstance(node, dict) else {}
    if isinstance(node, dict):
        node[path[-1]] = value
    return doc


def _damage_bytes(path: Path, mutation: dict) -> None:
    data = bytearray(path.read_bytes())
    if "truncate" in mutation:
        path.write_bytes(bytes(data[: int(mutation["truncate"] * len(data))]))
        return
    rng = np.random.default_rng(mutation["seed"])
    parameters = (data[0] - 1) * 512
    data_start = (int.from_bytes(data[16:18], "little") - 1) * 512
    low, high = {
        "header": (0, 512),
        "parameters": (parameters, data_start),
        "data": (data_start, len(data)),
    }[mutation["section"]]
    for byte in rng.integers(low, high, int(rng.integers(1, 200))):
        data[byte] ^= 1 << int(rng.integers(0, 8))
    path.write_bytes(bytes(data))


def _build(case: Case, tmp: Path, small_session: Path, good: dict[str, Path]) -> dict[str, str]:
    inputs, out = tmp / "input", tmp / "out"
    inputs.mkdir()
    out.mkdir()
    where = {"input": str(inputs), "out": str(out), "session": str(inputs / "session")}
    m = case.mutation
    if case.build == "session":
        session = inputs / "session"
        shutil.copytree(small_session, session)
        target = session / m["file"] if m else None
        if target is not None and "json" in m:
            doc = json.loads(target.read_text())
            target.write_text(json.dumps(_set(doc, m["json"], m["value"])))
        elif target is not None and "column" in m:
            table = pd.read_parquet(target)
            table[m["column"]] = m["value"]
            table.to_parquet(target)
        elif target is not None:
            _damage_bytes(target, m)
    elif case.build in ("robot", "robot-ok"):
        text = m.get("raw") or (
            f'name = "fuzz"\n[{m["section"]}]\n{m["name"]} = {m["value"]}\n'
            if m
            else "name = 'ok'\n"
        )
        (inputs / "robot.toml").write_text(text)
    elif case.build == "obstacles":
        if m["raw"]:
            (inputs / "obstacles.toml").write_text(m["raw"])
    elif case.build == "model":
        shutil.copy(good["model"], inputs / "model.json")
        if "json" in m:
            doc = json.loads((inputs / "model.json").read_text())
            (inputs / "model.json").write_text(json.dumps(_set(doc, m["json"], m["value"])))
        elif "truncate" in m:
            _damage_bytes(inputs / "model.json", m)
    elif case.build == "steps":
        table = pd.read_parquet(good["steps"])
        if "column" in m:
            table[m["column"]] = table[m["column"]].astype(object)
            table.loc[table.index[::3], m["column"]] = m["value"]
            if isinstance(m["value"], str):
                table[m["column"]] = table[m["column"]].astype(str)
        if "rows" in m:
            table = table.iloc[: m["rows"]]
        if "drop" in m:
            table = table.drop(columns=[m["drop"]])
        table.to_parquet(inputs / "steps.parquet")
        if "truncate" in m:
            _damage_bytes(inputs / "steps.parquet", m)
    return where


def _hashes(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _plausible_output(out: Path) -> None:
    """What a succeeding case wrote holds finite, physically possible numbers."""
    for table in out.rglob("*.parquet"):
        steps = pd.read_parquet(table)
        q = steps[["q_sagittal", "q_lateral", "q_yaw"]].to_numpy(dtype=float)
        assert np.isfinite(q).all(), f"non-finite footsteps in {table}"
        assert np.hypot(q[:, 0], q[:, 1]).max(initial=0) < KIDSIZE_REACH, f"implausible {table}"


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input_ends_in_one_line(case, tmp_path, small_session, good_files, capsys):
    where = _build(case, tmp_path, small_session, good_files)
    argv = [a.format(**where) for a in case.argv]
    before = _hashes(tmp_path / "input")
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    out, err = capsys.readouterr()
    assert "Traceback" not in err + out and "internal error" not in err, err
    assert _hashes(tmp_path / "input") == before, "an input file changed"
    leftovers = [p.name for p in tmp_path.rglob(".*") if ".tmp" in p.name]
    assert not leftovers, f"temporary files left behind: {leftovers}"
    if code == 0 and case.may_succeed:
        _plausible_output(tmp_path / "out")
        return
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, f"exit {code}, stderr {err!r}"
    assert lines[0].startswith("stepcast: error:")
