import dataclasses
import itertools
import json
import math

import numpy as np
import pytest

from stepcast.cli import main
from stepcast.errors import PlanningError, TargetError
from stepcast.gait.control import GaitConfig
from stepcast.gait.cpg import LEFT, RIGHT
from stepcast.geometry import compose as _compose
from stepcast.plan.closed_loop import walk_to
from stepcast.plan.footstep_model import GRID, FootstepModel
from stepcast.plan.naive import limit_command
from stepcast.plan.planner import FootstepPlanner, check_target
from stepcast.predict import KinematicPredictor, LearnedPredictor, save_model
from stepcast.predict.model_file import save_term_model
from stepcast.predict.models import TermPredictor
from stepcast.report.planning import summarise_planning
from stepcast.robot.individuals import ariane
from stepcast.sim.walker import Walker

GAIT = GaitConfig()
FEET = np.array([[0.03, 0.086, 0.0], [0.03, -0.078, 0.0]])


@pytest.fixture(scope="module")
def model():
    return FootstepModel(KinematicPredictor(GAIT), GAIT)


def test_the_table_is_the_predictor_where_it_is_read(rng):
    """The table is evaluated ahead where the planner reads it and the rest when read: the
    footsteps are the predictor's, bit for bit, and reach is the whole grid's."""
    predictor = KinematicPredictor(GAIT)
    lazy = FootstepModel(predictor, GAIT)
    known = np.isfinite(lazy.table[..., 0])
    assert 0.05 < known.mean() < 0.15  # ahead: a tenth of the grid
    g = np.stack(np.meshgrid(GRID, GRID, GRID, indexing="ij"), axis=-1).reshape(-1, 3)
    full = np.stack([predictor.footsteps(g, np.full(len(g), leg)) for leg in (LEFT, RIGHT)])
    full = full.reshape(lazy.table.shape)
    np.testing.assert_array_equal(lazy.table[known], full[known])
    assert lazy.reach == float(np.hypot(full[..., 0], full[..., 1]).max())
    far = np.array([0.9, -0.8, 0.7])  # beyond the command limit: filled when read
    np.testing.assert_allclose(lazy.footstep(far, RIGHT), predictor.footsteps([far], [RIGHT])[0])
    for leg in (LEFT, RIGHT):
        lazy._fill(leg, np.arange(g.shape[0]))
    np.testing.assert_array_equal(lazy.table, full)


def test_the_table_inverts_the_predictor(model, rng):
    for _ in range(30):
        g_true = limit_command(rng.uniform(-0.5, 0.5, 3), 0.6)
        leg = int(rng.integers(0, 2))
        p = KinematicPredictor(GAIT).footsteps(g_true[None], np.array([leg]))[0]
        # the box around the true command contains it: the inverse must find the footstep
        _g, p_found, err = model.best_command(p, leg, g_true)
        assert err < 1e-3  # [m, weighted]: the search resolves 1/8 of a grid step, 0.006 in g
        np.testing.assert_allclose(p_found[:2], p[:2], atol=1e-3)


def test_footstep_lookup_matches_the_predictor(model, rng):
    g = rng.uniform(-1, 1, (40, 3))
    for leg in (LEFT, RIGHT):
        exact = KinematicPredictor(GAIT).footsteps(g, np.full(40, leg))
        looked_up = np.array([model.footstep(gi, leg) for gi in g])
        np.testing.assert_allclose(looked_up, exact, atol=1e-4)  # [m, rad]


def test_plans_respect_the_rate_limit_and_reach_the_target(model):
    planner = FootstepPlanner(model)
    target = np.array([1.0, 0.4, 0.8])
    steps = planner.plan(FEET, LEFT, np.zeros(3), target, RIGHT)
    assert steps[-1].final and steps[-1].leg == RIGHT
    miss = steps[-1].pose - target
    assert np.hypot(miss[0], miss[1]) <= planner.config.place_tolerance  # [m]
    assert abs(miss[2]) <= planner.config.place_yaw  # [rad]
    commands = np.array([np.zeros(3)] + [s.command for s in steps])
    assert np.abs(np.diff(commands, axis=0)).max() <= model.max_change + 1e-9
    assert (np.abs(commands).sum(axis=1) <= model.command_limit + 1e-9).all()
    assert [s.leg for s in steps] == [RIGHT if i % 2 == 0 else LEFT for i in range(len(steps))]


def test_two_steps_find_where_the_first_foot_must_go(model, rng):
    n = len(GRID)
    for _ in range(20):
        leg = int(rng.integers(0, 2))
        i1 = rng.integers(12, n - 12, 3)
        i2 = i1 + rng.integers(-2, 3, 3)  # two grid steps: within the rate limiter's box
        g1, g2 = GRID[i1], GRID[i2]
        if np.abs(g1).sum() > model.command_limit or np.abs(g2).sum() > model.command_limit:
            continue
        first = model.table[leg][tuple(i1)]
        goal = _compose(first, model.table[1 - leg][tuple(i2)])  # the other foot's landing
        g, _p, err = model.best_two_steps(goal, leg, g1 + rng.uniform(-0.02, 0.02, 3))
        assert err < 1e-9  # the exact pair is among the candidates (others may tie)
        assert np.abs(g).sum() <= model.command_limit + 1e-9


def test_braking_at_the_command_limit_turns_back(model):
    """Walking right at the L1 limit with the goal to the left: the command must turn toward the
    goal while staying inside both the rate limiter's box and the limit (it once froze there)."""
    planner = FootstepPlanner(model)
    g_now = np.array([0.0, -model.command_limit, 0.0])
    target = np.array([0.2, 0.6, -0.3])
    g, _pose, final = planner.choose(FEET, RIGHT, g_now, target, LEFT)
    assert not final and g[1] > g_now[1] + 0.05
    assert np.abs(g).sum() <= model.command_limit + 1e-9
    assert np.all(np.abs(g - g_now) <= model.max_change + 1e-9)


def test_bad_targets(model):
    with pytest.raises(PlanningError, match="finite"):
        check_target([np.nan, 0, 0], FEET, RIGHT)
    with pytest.raises(PlanningError, match="inside the robot's own footprint"):
        check_target([0.03, 0.09, 0.0], FEET, RIGHT)
    with pytest.raises(PlanningError, match="three finite numbers"):
        FootstepPlanner(model).plan(FEET, LEFT, np.zeros(3), [1.0, 2.0], RIGHT)


def test_the_planner_refuses_a_model_for_the_paper_target(rng):
    g = rng.uniform(-1, 1, (300, 3))
    leg = rng.integers(0, 2, 300)
    paper = LearnedPredictor(GAIT).fit(g, leg, KinematicPredictor(GAIT).predict(g, leg))
    with pytest.raises(TargetError, match="needs the footprint target"):
        FootstepModel(paper, GAIT)
    kinematic = TermPredictor("kinematic", "paper", GAIT)
    with pytest.raises(TargetError, match="predicts the paper target"):
        FootstepModel(kinematic, GAIT)
    # the design's prediction serves either target
    FootstepModel(TermPredictor("kinematic", "footprint", GAIT), GAIT)


def test_a_gait_whose_forward_command_walks_backward_is_refused_in_one_line(rng):
    """A tuned-too-little gait can step backward on a forward command (issue 28 saw one): its
    model's advance is negative, and the braking curve would take a square root of it."""
    g = rng.uniform(-1, 1, (400, 3))
    leg = rng.integers(0, 2, 400)
    steps = KinematicPredictor(GAIT).footsteps(g, leg)
    backward = steps.copy()
    backward[:, 0] = 2 * steps[:, 0].mean() - steps[:, 0]  # forward commands step back
    model = TermPredictor("hybrid", "footprint", GAIT).fit(g, leg, backward)
    with pytest.raises(PlanningError, match="do not advance forward with the command"):
        FootstepModel(model, GAIT)


def test_closed_loop_walk_hits_a_target():
    planner = FootstepPlanner(FootstepModel(KinematicPredictor(GAIT), GAIT))
    target = np.array([0.6, 0.2, 0.4])
    walk = walk_to(Walker(ariane(), rng=np.random.default_rng(1)), planner, target, LEFT)
    assert not walk.fell and walk.final is not None
    assert walk.hit, (walk.position_error, walk.yaw_error)
    # the walked footsteps are the measured landings: they alternate, as the gait does
    legs = [leg for leg, *_ in walk.walked]
    assert all(a != b for a, b in itertools.pairwise(legs))
    naive = walk_to(Walker(ariane(), rng=np.random.default_rng(1)), None, target, LEFT)
    assert not naive.fell and naive.position_error < 0.1  # it stops near the goal stance


def test_plan_cli_and_its_errors(tmp_path, capsys, rng):
    g = rng.uniform(-1, 1, (300, 3))
    leg = rng.integers(0, 2, 300)
    kinematic = KinematicPredictor(GAIT)
    learned = TermPredictor("lines", "footprint", GAIT).fit(g, leg, kinematic.footsteps(g, leg))
    model = tmp_path / "model.json"
    save_term_model(model, learned, {"robot": "ariane", "steps": 300})
    paper = tmp_path / "paper.json"  # the reproduction's target: the planner needs footprints
    save_model(paper, LearnedPredictor(GAIT).fit(g, leg, kinematic.predict(g, leg)), {"steps": 300})
    argv = ["plan", "--model", str(paper), "--target", "1,0,0", "--foot", "left"]
    assert main([*argv, "--out", str(tmp_path / "x")]) == 2
    assert "predicts the paper target; the planner" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    out = tmp_path / "plan"
    code = main(
        [
            "plan",
            "--robot",
            "ariane",
            "--model",
            str(model),
            "--target",
            "0.6,-0.2,-0.3",
            "--foot",
            "right",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    doc = json.loads((out / "plan.json").read_text())
    assert doc["hit"] and doc["walked"] and (out / "plan.png").stat().st_size > 1000
    for target, message in (("nan,0,0", "finite"), ("0.03,0.08,0", "own footprint")):
        assert (
            main(["plan", "--target", target, "--foot", "right", "--out", str(tmp_path / "x")]) == 2
        )
        assert message in capsys.readouterr().err
    other = dataclasses.replace(GAIT, sagittal_gain=0.2)
    save_model(
        tmp_path / "other.json",
        LearnedPredictor(other).fit(g, leg, KinematicPredictor(other).predict(g, leg)),
        {"robot": "other", "steps": 300},
    )
    assert (
        main(
            [
                "plan",
                "--model",
                str(tmp_path / "other.json"),
                "--target",
                "1,0,0",
                "--foot",
                "left",
                "--out",
                str(tmp_path / "x"),
            ]
        )
        == 2
    )
    assert "fitted for configuration c" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_the_planning_evaluation_is_the_same_on_a_cluster_as_here():
    from stepcast.engine import open_engine
    from stepcast.report.planning import evaluate_planning

    kinematic = KinematicPredictor(ariane().gait)
    predictors = {"ariane": {"learned": kinematic, "kinematic": kinematic}}
    here = evaluate_planning(predictors, 1, seed=2)
    with open_engine(workers=2) as engine:  # the walker and planners go to the workers
        cluster = evaluate_planning(predictors, 1, seed=2, engine=engine)
    assert here == cluster and len(here) == 3
    # one method alone needs only its predictor, and walks as it does beside the others
    method = "planner, kinematic model"
    alone = evaluate_planning({"ariane": {"kinematic": kinematic}}, 1, seed=2, methods=(method,))
    assert alone == [r for r in here if r["method"] == method]


def test_planning_summary_counts_falls_as_misses():
    def row(method, hit, fell, error):
        return {
            "robot": "ariane",
            "method": method,
            "steps": 40,
            "position_error": error,
            "yaw_error": 0.01 if fell is False else math.inf,
            "hit": hit,
            "fell": fell,
        }

    rows = [
        row("naive controller", True, False, 0.01),
        row("naive controller", False, False, 0.05),
        row("naive controller", False, True, math.inf),
        row("naive controller", True, False, 0.02),
    ]
    s = summarise_planning(rows)["ariane"]["naive controller"]
    assert s["targets"] == 4 and s["falls"] == 1
    assert s["hit_share"] == 0.5 and s["hit_share_standing"] == pytest.approx(2 / 3)
    assert s["position_mean_cm"] == pytest.approx(100 * 0.08 / 3)  # falls have no final error
    assert s["hit_share_within_cm"] == {"1": 0.25, "1.5": 0.25, "2": 0.5}


def test_the_interpolation_is_scipys_trilinear_one(model, rng):
    """One interpolation path: the table's trilinear interpolation against scipy's
    ``RegularGridInterpolator`` (an independent implementation) within the command limit, and
    a single footstep is the batch's row."""
    from scipy.interpolate import RegularGridInterpolator

    g, leg = rng.uniform(-0.5, 0.5, (600, 3)), 1
    g = g[np.abs(g).sum(axis=1) <= 0.5]
    found = model.interpolate(g, leg)  # first: it fills the cells it reads
    scipy = RegularGridInterpolator((GRID, GRID, GRID), model.table[leg], method="linear")
    np.testing.assert_allclose(found, scipy(g), atol=1e-12)  # [m], [rad]: rounding only
    # the scalar code of one footstep gives the batch's numbers, bit for bit, everywhere on the
    # grid (its edges and beyond clipped alike)
    g = np.vstack([g, rng.uniform(-1.2, 1.2, (300, 3)), GRID[[0, -1, 20]][:, None].repeat(3, 1)])
    for leg in (LEFT, RIGHT):
        batch = model.interpolate(g, leg)
        np.testing.assert_array_equal(np.array([model.footstep(c, leg) for c in g]), batch)


def test_the_error_bound_never_exceeds_the_search(model, rng):
    """The planner skips the search where ``error_bound`` says nothing usable lies in the box:
    the bound must be below the error the search finds, and tight enough to skip far goals."""
    skipped = 0
    for _ in range(300):
        leg = int(rng.integers(0, 2))
        g_now = limit_command(rng.uniform(-0.6, 0.6, 3), 0.6)
        goal = np.array([*rng.uniform(-0.3, 0.3, 2), rng.uniform(-math.pi, math.pi)])
        bound = model.error_bound(goal.tolist(), leg, g_now.tolist())
        _g, _p, err = model.best_command(goal, leg, g_now)
        assert bound <= err
        skipped += bound > 0.06
    assert skipped > 100
