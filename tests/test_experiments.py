import dataclasses
import json
import shutil

import numpy as np
import pandas as pd
import pytest

from stepcast.cli import main
from stepcast.errors import StepcastError
from stepcast.gait.control import GaitConfig
from stepcast.plan.closed_loop import is_hit
from stepcast.predict import KinematicPredictor
from stepcast.predict.base import leg_angle_features, unmirror
from stepcast.predict.validation import cross_validate, folds, step_arrays, usable_steps
from stepcast.report.experiments import residual_correlations
from stepcast.report.feedback import COMPARED
from stepcast.report.reproduce import ReproduceConfig, reproduce
from stepcast.report.tables import (
    KEYS,
    OPEN_LOOP,
    TABLES_FORMAT,
    about_run,
    metrics_document,
    read_results,
    tidy,
)
from stepcast.sim.robots import op3_available

needs_op3 = pytest.mark.skipif(not op3_available(), reason="the OP3's op3.xml is not found")


def synthetic_steps(rng, n=400, robot="ariane"):
    g = rng.uniform(-1, 1, (n, 3))
    leg = np.where(rng.integers(0, 2, n) == 0, "left", "right")
    q = KinematicPredictor(GaitConfig()).predict(g, leg) + rng.normal(0, 0.002, (n, 3))
    return pd.DataFrame(
        {
            "robot": robot,
            "session": f"{robot}-1",
            "time": np.arange(n) * 0.28,
            "leg": leg,
            "sagittal": g[:, 0],
            "lateral": g[:, 1],
            "turn": g[:, 2],
            "q_sagittal": q[:, 0],
            "q_lateral": q[:, 1],
            "q_yaw": q[:, 2],
            "gait_valid": True,
        }
    )


def test_block_folds_are_contiguous_in_time(rng):
    steps = synthetic_steps(rng, 100)
    blocks = folds(steps, 4, "blocks", rng)
    assert [len(b) for b in blocks] == [25, 25, 25, 25]
    assert all(np.all(np.diff(b) == 1) for b in blocks)
    random = folds(steps, 4, "random", rng)
    assert sorted(np.concatenate(random)) == list(range(100))


def test_cross_validation_on_data_the_kinematics_made(rng):
    result = cross_validate(synthetic_steps(rng), GaitConfig(), 4, "blocks", rng)
    assert result["kinematic"][0].mean() < 0.004  # only the 2 mm noise
    assert result["learned"][0].mean() < 0.01
    assert len(result["learned"][0]) == 400


def test_residual_correlations_are_those_of_the_least_squares_lines(rng):
    steps = synthetic_steps(rng)
    table = residual_correlations(steps, GaitConfig())
    assert set(table) == {"sagittal", "lateral", "yaw"}
    assert abs(table["sagittal"]["pitch"]) < 1e-9  # least squares: residuals orthogonal to x
    # the lateral residual against the leg yaw, from an independent least-squares line
    g, leg, q, _ = step_arrays(steps)
    X = leg_angle_features(g, leg, GaitConfig())
    y = unmirror(q, leg)[:, 1]
    A = np.column_stack([X[:, 0], np.ones(len(X))])
    residual = y - A @ np.linalg.lstsq(A, y, rcond=None)[0]
    expected = np.corrcoef(residual, X[:, 2])[0, 1]
    assert table["lateral"]["yaw"] == pytest.approx(expected, abs=1e-9)


def test_missing_columns_and_too_few_steps(rng):
    with pytest.raises(StepcastError, match="lacks column"):
        usable_steps(synthetic_steps(rng).drop(columns=["q_yaw"]))
    with pytest.raises(StepcastError, match="too few"):
        cross_validate(synthetic_steps(rng, 5), GaitConfig(), 4, "random", rng)


@pytest.fixture(scope="module")
def quick_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "results"
    results = reproduce(out, ReproduceConfig.quick(seed=3))
    return out, results.metrics


def test_reproduce_quick_writes_the_report(quick_results):
    out, metrics = quick_results
    for name in (
        "report.md",
        "report.html",
        "metrics.json",
        "steps.parquet",
        "models/ariane.json",
        "models/ariane-footprint.json",
        "figures/fig8_fitted_lines.png",
        "figures/fig9_working_spaces.png",
        "figures/planning.png",
        "planning.parquet",
        "planning-feedback.parquet",
        "steps-feedback.parquet",
        "tables.parquet",
        "figures/prediction_comparison.png",
        "figures/dead_reckoning.png",
    ):
        assert (out / name).is_file(), name
    assert json.loads((out / "metrics.json").read_text())["format"] == TABLES_FORMAT
    rows = {(r["data"], r["folds"]) for r in metrics["table"]}
    assert ("full set", "random") in rows and ("conny", "blocks") in rows
    assert "| stage | seconds |" in (out / "report.md").read_text()
    html = (out / "report.html").read_text()  # markdown-it renders the tables and figures
    assert html.count("<table>") >= 6 and '<img src="figures/fig8_fitted_lines.png"' in html
    assert "<th>stage</th>" in html and "| stage |" not in html


def test_the_footprint_models_and_what_limits_their_drift(quick_results):
    out, metrics = quick_results
    doc = json.loads((out / "models" / "conny-footprint.json").read_text())
    assert (doc["model"], doc["target"]) == ("hybrid", "footprint")
    for robot in ("ariane", "conny"):
        found = metrics["drift_limits"][robot]
        assert found["steps_per_5s"] > 5
        for name, r in found["models"].items():
            # a stride sums two steps: var(a + b) = var a + var b + 2 r sd_a sd_b
            expected = r["yaw_sd_deg"] * np.sqrt(2 * (1 + r["yaw_lag1"]))
            assert r["stride_yaw_sd_deg"] == pytest.approx(expected, rel=0.25), name
    assert "### What limits dead reckoning" in (out / "report.md").read_text()


def test_metrics_are_what_the_run_returned(quick_results):
    """metrics.json and tables.parquet are the returned metrics as one tidy table, with no
    timings in them (determinism of the stages is tested where it is cheap: a session walked
    twice, test_cli)."""
    out, metrics = quick_results
    table = tidy(metrics)
    doc = json.loads((out / "metrics.json").read_text())
    expected = json.loads(json.dumps(metrics_document(table, about_run(metrics))))
    assert {k: v for k, v in doc.items() if k != "signature"} == expected
    assert "seconds" not in (out / "metrics.json").read_text()
    pd.testing.assert_frame_equal(pd.read_parquet(out / "tables.parquet"), table)
    read, about = read_results(out)
    pd.testing.assert_frame_equal(read, table)
    assert about["config"] == json.loads(json.dumps(metrics["config"]))
    assert not table.duplicated(list(KEYS)).any()  # one number per name
    # every robot is rows of the same sections (the OP3 where its model file is found)
    for robot in ("ariane", "conny", *(("op3",) if op3_available() else ())):
        assert {"prediction", "planning", "dead_reckoning"} <= set(
            table[table.robot == robot].section
        )


def test_report_renders_again_from_metrics_alone(quick_results, tmp_path, capsys):
    """`stepcast report DIR` writes the same report from metrics.json (without the stage
    times, which metrics.json does not hold)."""
    out, _ = quick_results
    copy = tmp_path / "results"
    shutil.copytree(out, copy)
    (copy / "report.md").unlink()
    assert main(["report", str(copy)]) == 0
    again = (copy / "report.md").read_text()
    first = (out / "report.md").read_text()
    assert again == first[: first.index("\n## Time of each stage")]
    assert "<table>" in (copy / "report.html").read_text()


@pytest.mark.parametrize(
    "change, said",
    [
        (lambda doc: doc.update(rows=[{("val" if k == "value" else k): v for k, v in r.items()}
                                      for r in doc["rows"]]),
         "no column 'value'"),
        (lambda doc: doc.update(rows=[r for r in doc["rows"] if r["section"] != "planning"]),
         "section(s) 'planning'"),
        (lambda doc: doc.pop("rows"), "has no 'rows'"),
        (lambda doc: doc.update(format="stepcast-metrics/1"), "format 'stepcast-metrics/1'"),
    ],
)  # fmt: skip
def test_report_of_a_broken_results_folder(quick_results, tmp_path, capsys, change, said):
    out, _ = quick_results
    copy = tmp_path / "results"
    shutil.copytree(out, copy)
    doc = json.loads((copy / "metrics.json").read_text())
    change(doc)
    (copy / "metrics.json").write_text(json.dumps(doc))
    before = (copy / "report.md").read_bytes()
    assert main(["report", str(copy)]) == 2
    err = capsys.readouterr().err.strip()
    assert said in err and len(err.splitlines()) == 1
    assert (copy / "report.md").read_bytes() == before  # nothing written
    (copy / "metrics.json").unlink()
    assert main(["report", str(copy)]) == 2
    assert "metrics.json' is missing" in capsys.readouterr().err


def test_planning_evaluation_rows_and_summary(quick_results):
    """Every method walks the same targets; hits follow the errors; the summary counts the rows."""
    out, metrics = quick_results
    rows = pd.read_parquet(out / "planning.parquet")
    targets = ReproduceConfig.quick().planning_targets
    assert len(rows) == 2 * 3 * targets  # robots x methods x targets
    for _, walks in rows.groupby(["robot", "method"]):
        assert sorted(walks["target"]) == list(range(targets))
    for _, walks in rows.groupby(["robot", "target"]):
        assert walks["leg"].nunique() == 1  # the same target foot for every method
    assert all(r.hit == is_hit(r.position_error, r.yaw_error) for r in rows.itertuples(index=False))
    assert np.isinf(rows.loc[rows["fell"], "position_error"]).all()
    summary = metrics["planning"]["summary"]
    for (robot, method), walks in rows.groupby(["robot", "method"]):
        s = summary[robot][method]
        assert s["hit_share"] == pytest.approx(walks["hit"].mean())
        assert s["falls"] == walks["fell"].sum()


def test_feedback_beside_the_open_loop(quick_results):
    """The feedback section: both modes per robot, its own sessions, models and planning walks,
    and sessions whose gait log carries the feedback terms."""
    out, metrics = quick_results
    fb = metrics["feedback"]
    assert fb["gains"] == GaitConfig().with_feedback().feedback_gains
    for robot in ("ariane", "conny"):
        r = fb["robots"][robot]
        assert set(r["walked"]) == {"open_loop", "feedback"}
        assert set(r["predictors"]["feedback"]) == {f"{m}/{t}" for m, t in COMPARED}
        for inputs in r["inputs"].values():
            assert inputs["alone"] and set(inputs["alone"]) == set(inputs["correlation"])
        assert (out / "models" / f"{robot}-feedback-footprint.json").is_file()
        log = pd.read_parquet(out / "sessions" / f"{robot}-feedback-3" / "session.gait.parquet")
        assert {"imu_pitch", "fb_foot_pitch"} <= set(log.columns)
    rows = pd.read_parquet(out / "planning-feedback.parquet")
    assert (
        len(rows) == 2 * 2 * ReproduceConfig.quick().planning_targets
    )  # robots x planners x targets
    assert "## Trunk-attitude feedback beside the open loop" in (out / "report.md").read_text()


def test_the_run_steps_on_tennis_balls_and_reports_it(quick_results):
    """Issue 29: every method walks onto a real ball on ariane and conny (with feedback) and the
    OP3 (open loop, where its model is found); each walk is a row of ball.parquet, the report
    has the section, and the tennis-ball claim is judged on those walks."""
    out, metrics = quick_results
    robots = ["ariane", "conny"] + (["op3"] if op3_available() else [])
    rows = pd.read_parquet(out / "ball.parquet")
    assert sorted(rows["robot"].unique()) == robots
    assert len(rows) == len(robots) * 3 * ReproduceConfig.quick().ball_placements
    assert (rows["touches"] >= 0).all() and rows["hit"].dtype == bool
    assert {r["mode"] for r in metrics["ball"]["robots"].values()} <= {"feedback", OPEN_LOOP}
    report = (out / "report.md").read_text()
    assert "## Stepping on a tennis ball (beyond the paper)" in report
    assert "came down on a tennis ball" in report  # the claim's rule


def test_the_run_kicks_balls_around_obstacles_and_reports_it(quick_results):
    """Issue 29: every method kicks a KidSize ball on the same robots; each kick is a row of
    kick.parquet with what the ball did and the obstacles it met, and the report judges the
    issue's goals (80 % on target, no obstacle touched) in its kick section."""
    out, metrics = quick_results
    robots = ["ariane", "conny"] + (["op3"] if op3_available() else [])
    rows = pd.read_parquet(out / "kick.parquet")
    assert sorted(rows["robot"].unique()) == robots
    assert len(rows) == len(robots) * 3 * ReproduceConfig.quick().kicks
    assert (rows["obstacle_touches"] >= 0).all() and rows["hit"].dtype == bool
    assert (rows["hit"] <= rows["on_target"]).all()  # a success is on target, and more
    summary = metrics["kick"]["summary"]["ariane"]["planner, learned model"]
    assert summary["kicks"] == ReproduceConfig.quick().kicks
    report = (out / "report.md").read_text()
    assert "## Kicking a ball toward a goal, around other robots (beyond the paper)" in report
    assert "of kicks on target with the learned planner: ariane" in report


def test_feedback_off_leaves_every_other_metric_as_it_was(quick_results, tmp_path, monkeypatch):
    """Issue 13: with feedback off, metrics.json of the paper's experiments is the same, bit for
    bit: everything but the feedback section, the tennis ball's and the kick's (walked with
    feedback where the run has it, open loop without). Run in this process, against the fixture's run on a
    local cluster: the engine does not change a bit either."""
    from stepcast.engine import Engine
    from stepcast.report import document

    _, metrics = quick_results
    # the figures (a third of the run) are drawn from the metrics, and are not compared here
    monkeypatch.setattr(document, "write_figures", lambda folder, results: folder.mkdir())
    off = reproduce(
        tmp_path / "off",
        dataclasses.replace(ReproduceConfig.quick(seed=3), feedback=False, imported=()),
        engine=Engine(),
    )
    assert "feedback" not in off.metrics and "imported" not in off.metrics
    off.metrics["config"].pop("imported")
    for section in ("ball", "kick"):
        assert {r["mode"] for r in off.metrics.pop(section)["robots"].values()} == {OPEN_LOOP}
    expected = {
        k: v for k, v in metrics.items() if k not in ("feedback", "imported", "ball", "kick")
    }
    expected["config"] = {k: v for k, v in metrics["config"].items() if k != "imported"}
    assert json.dumps(off.metrics) == json.dumps(expected)


@needs_op3
def test_the_op3_rows_beside_ariane_and_conny(quick_results):
    """Issue 12: the OP3 group's paper experiments, models, steps and planning walks, and its
    rows in the report's tables."""
    out, metrics = quick_results
    imported = metrics["imported"]
    assert imported["robots"] == ["op3", "op3:worn"]
    assert set(imported["steps"]["per_robot"]) == {"op3", "op3:worn"}
    datas = [row["data"] for row in imported["table"]]
    assert "op3 (trained on" in " ".join(datas) and "full set" in datas
    for key in ("correlations", "models", "dead_reckoning", "drift_limits"):
        assert imported[key], key
    for stem in ("op3", "op3-worn"):
        assert (out / "models" / f"{stem}.json").is_file()
        assert (out / "models" / f"{stem}-footprint.json").is_file()
    assert set(pd.read_parquet(out / "steps-imported.parquet")["robot"]) == {"op3", "op3:worn"}
    rows = pd.read_parquet(out / "planning-imported.parquet")
    assert (
        set(rows["robot"]) == {"op3"} and len(rows) == 2 * ReproduceConfig.quick().planning_targets
    )
    report = (out / "report.md").read_text()
    assert "| op3 | random |" in report and "| op3 + op3:worn (pooled) | blocks |" in report
    assert "| op3 | open loop | planner, learned model |" in report
    assert "**op3:worn**" in report  # its block of the dead-reckoning tables
    # the kinematic rows are the OP3's own skeleton, not stepcast's robots': its zero step is
    # its stance width (hip spacing 0.07 m plus the halt pose's outward roll)
    assert imported["step_size"]["zero_step_cm"] != metrics["step_size"]["zero_step_cm"]


def test_fit_and_predict_cli(quick_results, tmp_path, capsys):
    out, _ = quick_results
    model = tmp_path / "model.json"
    assert main(["fit", str(out / "steps.parquet"), "--robot", "ariane", "--out", str(model)]) == 0
    assert main(["predict", "--model", str(model), "--command", "0.5,0,0.2", "--leg", "left"]) == 0
    assert "left foot lands at" in capsys.readouterr().out
    # a model for another configuration c
    other = tmp_path / "other.toml"
    other.write_text("[gait]\nsagittal_gain = 0.2\n")
    assert (
        main(
            [
                "predict",
                "--model",
                str(model),
                "--command",
                "0,0,0",
                "--leg",
                "left",
                "--robot",
                str(other),
            ]
        )
        == 2
    )
    assert "fitted for configuration c" in capsys.readouterr().err


def test_fit_cli_bad_tables(tmp_path, capsys, rng):
    bad = tmp_path / "bad.parquet"
    synthetic_steps(rng).drop(columns=["q_lateral"]).to_parquet(bad)
    assert main(["fit", str(bad), "--out", str(tmp_path / "m.json")]) == 2
    assert "lacks column(s) q_lateral" in capsys.readouterr().err
    few = tmp_path / "few.parquet"
    synthetic_steps(rng, 2).to_parquet(few)
    assert main(["fit", str(few), "--out", str(tmp_path / "m.json")]) == 2
    assert "too few" in capsys.readouterr().err
    assert not (tmp_path / "m.json").exists()


def test_held_out_residual_correlations_come_from_the_other_blocks(rng):
    steps = synthetic_steps(rng)
    table = residual_correlations(steps, GaitConfig(), held_out=True)
    # held out, the residuals are no longer exactly orthogonal to the fitted angle
    assert 1e-6 < abs(table["sagittal"]["pitch"]) < 0.3
    # the sagittal residuals, each block's from a line fitted on the other three, by hand
    g, leg, q, _ = step_arrays(steps)
    X = leg_angle_features(g, leg, GaitConfig())
    y = unmirror(q, leg)[:, 0]
    A = np.column_stack([X[:, 1], np.ones(len(X))])
    residual = np.empty(len(y))
    for test in folds(steps, 4, "blocks", rng):
        train = np.setdiff1d(np.arange(len(y)), test)
        residual[test] = y[test] - A[test] @ np.linalg.lstsq(A[train], y[train], rcond=None)[0]
    expected = np.corrcoef(residual, X[:, 2])[0, 1]
    assert table["sagittal"]["yaw"] == pytest.approx(expected, abs=1e-9)


def _set(table, value, low, high, **keys):
    """``table`` with ``value``, ``low``, ``high`` in every row matching ``keys``."""
    out = table.copy()
    mask = np.ones(len(out), dtype=bool)
    for k, v in keys.items():
        mask &= (out[k] == v).to_numpy()
    assert mask.any(), keys
    out.loc[mask, ["value", "low", "high"]] = (value, low, high)
    return out


def test_verdicts_and_sentences_turn_with_the_numbers(quick_results):
    """Issue 26: the report's verdicts and sentences come from the numbers. Each result below is
    set one way, then the opposite way, and the claim or the sentence must turn with it."""
    from stepcast.report.claims import CONFIRMED, REFUTED, UNDECIDED, paper_claims
    from stepcast.report.document import _drift_limits, _prediction

    def prediction(t, about):  # the sections that hold the sentences (the whole report: 2 s)
        return "\n".join(_prediction(t, set()))

    def limits(t, about):
        return "\n".join(_drift_limits(t))

    _, metrics = quick_results
    table, about = tidy(metrics), about_run(metrics)
    claims = {c.claim: c for c in paper_claims(table)}
    assert len(claims) == 15 and all(c.verdict and c.reason and c.rule for c in claims.values())

    def claim(t, start):
        return next(c for c in paper_claims(t) if c.claim.startswith(start))

    beats = _set(table, -0.5, -0.6, -0.4, section="prediction", model="learned vs kinematic",
                 metric="position_difference_cm")  # fmt: skip
    loses = _set(beats, 0.5, 0.4, 0.6, section="prediction", model="learned vs kinematic",
                 metric="position_difference_cm")  # fmt: skip
    assert claim(beats, "The learned model beats").verdict == CONFIRMED
    turned = claim(loses, "The learned model beats")
    assert turned.verdict == REFUTED and "beats in 0 of" in turned.ours and "loses" in turned.reason
    ties = _set(beats, -0.5, -0.6, 0.1, section="prediction", folds="transfer",
                model="learned vs kinematic", metric="position_difference_cm")  # fmt: skip
    assert claim(ties, "Models trained on 500").verdict == REFUTED  # an interval across 0: tie

    keys = {"section": "models", "model": "non-linear (3 leg angles) vs linear (paper)",
            "metric": "position_difference_cm"}  # fmt: skip
    assert claim(_set(table, -0.3, -0.4, -0.2, **keys), "A non-linear").verdict == REFUTED
    assert claim(_set(table, 0.3, 0.2, 0.4, **keys), "A non-linear").verdict == CONFIRMED

    keys = {"section": "step_size", "model": "learned", "metric": "spearman_rho"}
    assert claim(_set(table, 0.4, 0.3, 0.5, **keys), "The error grows").verdict == CONFIRMED
    assert claim(_set(table, -0.4, -0.5, -0.3, **keys), "The error grows").verdict == REFUTED

    keys = {"section": "lines", "target": "yaw", "metric": "slope"}
    assert claim(_set(table, 1.02, np.nan, np.nan, **keys), "The yaw map").verdict == CONFIRMED
    assert claim(_set(table, 0.5, np.nan, np.nan, **keys), "The yaw map").verdict == REFUTED

    keys = {"section": "ball", "model": "planner, learned model", "metric": "hit_share"}
    ball = "Accurate enough to plan steps onto a tennis ball"
    assert claim(_set(table, 0.97, 0.92, 0.99, **keys), ball).verdict == CONFIRMED
    assert claim(_set(table, 0.93, 0.86, 0.97, **keys), ball).verdict == UNDECIDED
    assert claim(_set(table, 0.8, 0.7, 0.88, **keys), ball).verdict == REFUTED

    # prose: random folds flatter the lines, or they do not
    keys = {
        "section": "prediction",
        "robot": "all",
        "model": "learned",
        "metric": "position_mean_cm",
    }
    flatter = _set(
        _set(table, 0.5, 0.4, 0.6, folds="random", **keys), 0.7, 0.6, 0.8, folds="blocks", **keys
    )
    honest = _set(
        _set(table, 0.7, 0.6, 0.8, folds="random", **keys), 0.5, 0.4, 0.6, folds="blocks", **keys
    )
    assert "the random folds' error is 29% lower" in prediction(flatter, about)
    assert "the random folds' error is 40% higher" in prediction(honest, about)

    # prose: the kinematic yaw error alternates between the legs, or it does not
    keys = {
        "section": "drift_limits",
        "robot": "ariane",
        "model": "kinematic",
        "metric": "yaw_lag1",
    }
    assert "On ariane the kinematic model's yaw error alternates" in limits(
        _set(table, -0.5, np.nan, np.nan, **keys), about
    )
    text = limits(_set(table, 0.5, np.nan, np.nan, **keys), about)
    assert "On ariane the kinematic model's yaw error alternates" not in text
    assert "On ariane consecutive yaw errors of the kinematic model are positively" in text

    # prose: the command history explains little, or part, of what remains
    keys = {"section": "drift_limits", "robot": "ariane", "metric": "stride_yaw_sd_deg"}
    hybrid = table[(table.section == "drift_limits") & (table.robot == "ariane")
                   & (table.model == "hybrid") & (table.metric == "stride_yaw_sd_deg")]  # fmt: skip
    sd = float(hybrid["value"].iloc[0])
    little = _set(table, sd, np.nan, np.nan, model="hybrid + boosted trees", **keys)
    part = _set(table, sd / 2, np.nan, np.nan, model="hybrid + boosted trees", **keys)
    assert "On ariane" in limits(little, about)
    said = limits(little, about).split("On ariane", 1)[1].split("\n")[0]
    assert "explains little" in said and "robot's own state" in said
    said = limits(part, about).split("On ariane", 1)[1].split("\n")[0]
    assert "explains part" in said and "robot's own state" not in said
