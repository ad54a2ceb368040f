"""The report of ``stepcast reproduce``, rendered from its results table alone (``report.tables``).

The renderer formats: every number, interval and verdict comes from the table or from a rule
beside the numbers (``report.claims``, ``intervals.compare``); a sentence that reads a result
is built from it, and turns or disappears with it (``tests/test_document.py``). Figures are drawn
by ``write_figures`` and placed next to their tables.
"""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from stepcast.intervals import BLOCK_SECONDS, RESAMPLES, compare
from stepcast.plan.ball import TOE_OVERLAP
from stepcast.plan.closed_loop import HIT_POSITION, HIT_YAW, TIGHTER_CM
from stepcast.plan.kick import DIRECTION_TOLERANCE, MIN_ROLL, OFFSETS
from stepcast.predict.validation import BASELINE_PREDICTORS, PREDICTORS
from stepcast.report.claims import PAPER_TABLE_1, interval_text, number_text, paper_claims
from stepcast.report.kick import BALL_DISTANCE, MAX_OBSTACLES
from stepcast.report.planning import METHODS, TARGET_DISTANCE
from stepcast.report.tables import DESIGNED, FEEDBACK, IMPORTED, OPEN_LOOP, one, select
from stepcast.sim.ball import KIDSIZE_BALL, TENNIS_BALL
from stepcast.sim.obstacles import MAX_SPEED as OBSTACLE_SPEED
from stepcast.sim.obstacles import RADIUS as OBSTACLE_RADIUS

#: the issue's goal for kicks on target with the learned planner
KICK_GOAL = 0.8

if TYPE_CHECKING:
    from stepcast.report.results import Results

STYLE = (
    "body{font-family:sans-serif;max-width:84em;margin:auto;padding:0 1em}"
    "table{border-collapse:collapse;margin:0.6em 0 1.2em}"
    "td,th{border:1px solid #ccc;padding:3px 8px;white-space:nowrap}"
    "td:first-child,th:first-child{white-space:normal}img{max-width:100%}"
    ".wrap td{white-space:normal}"
)
DRIFT_GOAL = 0.8  # the learned model's 5-s drift against the kinematic model's, both quantities
#: the planner's learned model (``results.PLANNING_MODEL``), said where it is used
PLANNER_MODEL = "the hybrid model on the footprint target"
MODES = (OPEN_LOOP, FEEDBACK)


# ---------------------------------------------------------------- formatting helpers


def _verdict(r: pd.Series | None, lower_is_better: bool = True) -> str:
    if r is None:
        return "-"
    v = compare(r["low"], r["high"], lower_is_better)
    return f"**{v}**" if v != "tie" else v


_PIPE = re.compile(r"(?<!\\)\|")  # a cell's own |, not yet escaped


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    if not rows:
        return []

    def line(cells: list[str]) -> str:
        return "| " + " | ".join(_PIPE.sub(r"\\|", c) for c in cells) + " |"

    return ["", line(header), "|" + "---|" * len(header), *(line(row) for row in rows), ""]


def _figure(name: str, title: str, shown: set[str]) -> list[str]:
    return [f"![{title}](figures/{name})", "", f"*{title}*", ""] if name in shown else []


def _robots(t: pd.DataFrame, group: str) -> list[str]:
    return list(
        select(t, section="steps", group=group, metric="usable").query("robot != 'all'")["robot"]
    )


def _robot_label(t: pd.DataFrame, group: str, robot: str) -> str:
    return " + ".join(_robots(t, group)) + " (pooled)" if robot == "all" else robot


def _models(t: pd.DataFrame) -> list[tuple[str, str, str]]:
    """(model, target, name) of each model in ``t``, in order: ``name`` is ``model/target``
    (the model alone without a target); rows of no model and paired comparisons left out."""
    pairs = dict.fromkeys(zip(t["model"], t["target"], strict=True))
    return [
        (m, target, f"{m}/{target}" if target else m)
        for m, target in pairs
        if m and " vs " not in m
    ]


def _groups(t: pd.DataFrame) -> list[str]:
    return [g for g in (DESIGNED, IMPORTED) if (t["group"] == g).any()]


# ---------------------------------------------------------------- sections


def _introduction(t: pd.DataFrame, about: dict) -> list[str]:
    config = about["config"]
    parts = []
    for group in _groups(t):
        per = select(t, section="steps", group=group, metric="usable")
        counts = ", ".join(f"{r.robot} {r.value:.0f}" for r in per.itertuples() if r.robot != "all")
        parts.append(counts)
    imported = (about.get("imported") or {}).get("robots") or []
    robots = list(config.get("robots", ()))
    designed = not robots or set(robots) <= {"ariane", "conny"}
    lines = [
        "# stepcast: footstep prediction on "
        + ("KidSize robots" if designed else ", ".join(robots)),
        "",
        f'The experiments of "Learning Footstep Prediction from Motion Capture" (RoboCup 2010, '
        f"Sec. 7) on simulated robots: {config['minutes']:g} minutes of random commands per robot, "
        f"seed {config['seed']}, stepcast {about['stepcast']}. Usable steps: "
        f"{'; '.join(parts)} (the paper had about 3000).",
        "",
        "Errors are the distance between predicted and measured footstep position in the support "
        "foot's frame, and the absolute yaw difference, against the motion capture. The paper's "
        "q_x is called *lateral* here, its q_y *sagittal* or forward, and θ *yaw*; every table "
        "and figure uses these names. Brackets are 95 % intervals; how they are made, and every "
        'other choice the report makes, is under "Choices" at the end.',
    ]
    if imported:
        lines += [
            "",
            f"Beside ariane and conny (stepcast's robots): {', '.join(imported)}, from the ROBOTIS "
            "OP3's published MuJoCo model with its own masses, joints and servos and the OP3 gait "
            "of `robot/op3.toml`; they share one gait, so the paper's experiments run on them as "
            "on ariane and conny, transfer between them included. Their rows are in the same "
            "tables; they walk open loop only.",
        ]
    return lines


def _claims(t: pd.DataFrame) -> list[str]:
    rows = [
        [str(i), c.claim, c.paper, c.ours, f"**{c.verdict}**: {c.reason}", c.rule]
        for i, c in enumerate(paper_claims(t), 1)
    ]
    return [
        "",
        "## The paper's claims",
        "",
        "Each verdict comes from the rule in its row, applied to the tables below.",
        '<div class="wrap">',
        *_table(["#", "claim", "paper", "ours", "verdict", "rule"], rows),
        "</div>",
    ]


def _prediction(t: pd.DataFrame, shown: set[str]) -> list[str]:
    """One section of the report, in reading order (long on purpose: its tables and its
    sentences, each made from the rows it reads)."""
    rows, yaw = [], []
    for group in _groups(t):
        mine = select(t, section="prediction", group=group)
        keys = mine[["robot", "folds", "detail"]].drop_duplicates()
        for robot, folds, detail in keys.itertuples(index=False):
            at = select(mine, robot=robot, folds=folds, detail=detail)
            label, folds_label = _data_label(t, group, robot, folds, detail)
            diff = one(at, model="learned vs kinematic", metric="position_difference_cm")
            rows.append(
                [label, folds_label]
                + [interval_text(one(at, model=n, metric="position_mean_cm")) for n in PREDICTORS]
                + [interval_text(diff, sign=True), _verdict(diff)]
            )
            yaw.append(
                [label, folds_label]
                + [interval_text(one(at, model=n, metric="yaw_mean_deg")) for n in PREDICTORS]
            )
    lines = [
        "",
        "## Prediction error (paper Sec. 7)",
        "",
        "The paper's table: every predictor on the full set and on each robot alone, by 4-fold "
        "cross-validation (the paper's random folds, and folds of contiguous time: a quarter of "
        "each session), and transferred (trained on random steps of the other robot). Mean "
        "position error [cm]; the last columns pair the learned lines with the kinematic model "
        "on the same steps (learned - kinematic; **beats**: the interval is below 0).",
        *_table(["data", "folds", *PREDICTORS, "learned - kinematic [cm]", "verdict"], rows),
        "Mean yaw error [deg], the same rows:",
        *_table(["data", "folds", *PREDICTORS], yaw),
    ]
    for group in _groups(t):
        keys = {"section": "prediction", "group": group, "robot": "all", "model": "learned"}
        a = one(t, folds="random", metric="position_mean_cm", **keys)
        b = one(t, folds="blocks", metric="position_mean_cm", **keys)
        if a is not None and b is not None:
            share = (b["value"] - a["value"]) / b["value"]
            label = _robot_label(t, group, "all")
            lines += [
                f"{label}: random folds give the learned lines {a['value']:.2f} cm, folds of "
                f"contiguous time {b['value']:.2f} cm: the random folds' error is "
                f"{abs(share):.0%} {'lower' if share > 0 else 'higher'}.",
                "",
            ]
    lines += _figure(
        "prediction_comparison.png",
        "Kinematic against learned error per experiment, 95 % intervals (paper Fig. 8, lower right)",
        shown,
    )
    lines += _figure(
        "fig8_fitted_lines.png",
        "Data and fitted lines, +-1 sigma (paper Fig. 8), ariane and conny",
        shown,
    )
    lines += _figure(
        "fig9_working_spaces.png",
        "Working spaces of the feet, coloured by the learned error (paper Fig. 9), ariane and conny",
        shown,
    )
    return lines


def _data_label(
    t: pd.DataFrame, group: str, robot: str, folds: str, detail: str
) -> tuple[str, str]:
    """A row of the paper's table: (data, folds), the transfer's training set with its folds."""
    if folds == "transfer" and detail.startswith("trained on "):
        return _robot_label(t, group, robot), f"transfer ({detail.split()[2]} steps)"
    return _robot_label(t, group, robot) + (f", {detail}" if detail else ""), folds


def _baselines(t: pd.DataFrame) -> list[str]:
    learned = [n for n in BASELINE_PREDICTORS if n not in ("kinematic", "calibrated kinematic")]
    errors, pairs = [], []
    for group in _groups(t):
        mine = select(t, section="baseline", group=group)
        keys = mine[["robot", "folds", "detail"]].drop_duplicates()
        for robot, folds, detail in keys.itertuples(index=False):
            at = select(mine, robot=robot, folds=folds, detail=detail)
            data = list(_data_label(t, group, robot, folds, detail))
            errors.append(
                data
                + [
                    interval_text(one(at, model=n, metric="position_mean_cm"))
                    for n in BASELINE_PREDICTORS
                ]
            )
            cells = []
            for n in learned:
                d = one(at, model=f"{n} vs calibrated kinematic", metric="position_difference_cm")
                cells.append(f"{interval_text(d, sign=True)} {_verdict(d)}")
            pairs.append(data + cells)
    if not errors:
        return []
    return [
        "",
        "## The paper's table with a calibrated kinematic model",
        "",
        "The same folds. *Calibrated kinematic* is the kinematic model plus a constant offset per "
        "axis fitted on the training folds: the strongest simple baseline. *linear (3 leg "
        "angles)* fits each axis on all three leg angles, *hybrid* the kinematic prediction plus "
        "a linear correction. Mean position error [cm]:",
        *_table(["data", "folds", *BASELINE_PREDICTORS], errors),
        "Each learned model minus the calibrated kinematic one on the same steps [cm], with its "
        "paired interval and verdict:",
        *_table(["data", "folds", *(f"{n} - calibrated" for n in learned)], pairs),
    ]


def _exhaustion(t: pd.DataFrame, shown: set[str]) -> list[str]:
    lines = [
        "",
        "## Does the linear model exhaust the data? (paper Table 1, eq. 15)",
        "",
        "Pearson r between the lines' residual on each axis and the stepping leg's angles: the "
        "paper's Table 1, ours with the lines fitted on every step (in-sample), and held out "
        "(each step's residual from the lines fitted on the other three quarters of time; Fisher "
        "interval). In-sample, a residual is uncorrelated with its own line's angle by "
        "construction.",
    ]
    for group in _groups(t):
        mine = select(t, section="correlation", group=group, metric="pearson_r")
        rows = []
        for axis, by in PAPER_TABLE_1.items():
            for angle, paper in by.items():
                inside = one(mine, folds="in-sample", target=axis, detail=angle)
                held = one(mine, folds="blocks", target=axis, detail=angle)
                rows.append(
                    [
                        axis,
                        angle,
                        f"{paper:.3f}",
                        interval_text(inside, sign=True),
                        interval_text(held, sign=True),
                    ]
                    if group == DESIGNED
                    else [
                        axis,
                        angle,
                        "",
                        interval_text(inside, sign=True),
                        interval_text(held, sign=True),
                    ]
                )
        lines += [
            "",
            f"**{_robot_label(t, group, 'all')}**",
            *_table(["residual", "leg angle", "paper", "in-sample", "held out"], rows),
        ]
    lines += [
        "Richer models on the same folds (contiguous time): mean position error [cm], and each "
        "minus the paper's lines on the same steps.",
    ]
    for group in _groups(t):
        mine = select(t, section="models", group=group)
        names = [n for n in dict.fromkeys(mine["model"]) if " vs " not in n]
        rows = []
        for n in names:
            d = one(mine, model=f"{n} vs linear (paper)", metric="position_difference_cm")
            rows.append(
                [
                    n,
                    interval_text(one(mine, model=n, metric="position_mean_cm")),
                    interval_text(d, sign=True),
                    _verdict(d),
                ]
            )
        lines += [
            "",
            f"**{_robot_label(t, group, 'all')}**",
            *_table(["model", "error [cm]", "minus the lines [cm]", "verdict"], rows),
            *_exhaustion_sentence(t, group),
        ]
    return lines + _figure(
        "error_vs_training_size.png",
        "Learned error against training-set size (held-out last quarter of time)",
        shown,
    )


def _exhaustion_sentence(t: pd.DataFrame, group: str) -> list[str]:
    mine = select(t, section="models", group=group)
    diffs = mine[mine["metric"] == "position_difference_cm"]
    better = diffs[diffs["high"] < 0]
    held = select(t, section="correlation", group=group, folds="blocks", metric="pearson_r")
    if better.empty:
        return ["No richer model here beats the paper's lines on the same steps.", ""]
    best = better.iloc[int(np.argmin(better["value"].to_numpy()))]
    top = held.iloc[int(np.argmax(np.abs(held["value"].to_numpy())))] if len(held) else None
    where = (
        f" The largest held-out correlation is the {top['target']} residual with the leg "
        f"{top['detail']} (r = {top['value']:+.2f}): what a 1-D line per axis cannot represent."
        if top is not None and abs(top["value"]) > 0.3
        else ""
    )
    return [
        f"The best, '{best['model'].removesuffix(' vs linear (paper)')}', is "
        f"{-best['value']:.2f} cm better than the lines (interval "
        f"[{-best['high']:.2f}, {-best['low']:.2f}] cm).{where}",
        "",
    ]


def _step_size(t: pd.DataFrame, shown: set[str]) -> list[str]:
    rows = []
    for group in _groups(t):
        mine = select(t, section="step_size", group=group)

        def value(metric: str, model: str = "", _m: pd.DataFrame = mine) -> pd.Series | None:
            return one(_m, metric=metric, model=model)

        shares = ", ".join(
            f"{n} {100 * value('error_share', n)['value']:.0f} %"
            for n in PREDICTORS
            if value("error_share", n) is not None
        )
        rows.append(
            [
                _robot_label(t, group, "all"),
                number_text(value("paper_sense_mean_cm")["value"], 1),
                number_text(value("zero_step_cm")["value"], 1),
                number_text(value("working_space_cm")["value"], 1),
                number_text(value("mean_cm")["value"], 1),
                shares,
                interval_text(value("spearman_rho", "learned"), sign=True),
            ]
        )
    return [
        "",
        "## Step size",
        "",
        "In the paper's sense a step is |p|, from the support foot to the landing foot (the "
        "paper: 14.4 cm mean, 12 cm at g = 0, a working space about 20 cm across per foot). The "
        "step size from the halt pose is |p - p_halt|, how far the command moved the foot; each "
        "predictor's in-sample error as a share of it, and Spearman's rho of the learned error "
        "with it.",
        *_table(
            [
                "robots",
                "mean \\|p\\| [cm]",
                "\\|p\\| at g = 0 [cm]",
                "working space [cm]",
                "mean \\|p - p_halt\\| [cm]",
                "error / \\|p - p_halt\\|",
                "rho (learned)",
            ],
            rows,
        ),
        *_figure(
            "error_vs_step_size.png",
            "Mean error against step size, in-sample (ariane and conny)",
            shown,
        ),
    ]


def _dead_reckoning(t: pd.DataFrame, shown: set[str]) -> list[str]:
    dr = select(t, section="dead_reckoning")
    if dr.empty:
        return []
    lines = [
        "",
        "## Dead reckoning: drift against horizon (time-block cross-validated)",
        "",
        "Each model is fitted on three quarters of a robot's session and chained on the fourth: "
        "*paper* models chain p = T(q) from the support foot, *footprint* models the landing "
        "foot's pose from where the other foot landed. Mean position [cm] / heading [deg] error "
        "after each horizon.",
    ]
    goal_rows = []
    for robot in dict.fromkeys(dr["robot"]):
        mine = select(dr, robot=robot)
        horizons = [d for d in dict.fromkeys(mine["detail"]) if "," not in d]
        rows = []
        for model, target, name in _models(mine):
            at = select(mine, model=model, target=target)
            cells = []
            for h in horizons:
                p = one(at, detail=h, metric="position_mean_cm")
                y = one(at, detail=h, metric="yaw_mean_deg")
                cells.append(
                    f"{number_text(p['value'], 1)} / {number_text(y['value'], 1)}"
                    if p["n"]
                    else "-"
                )
            rows.append([name, *cells])
            if name != "kinematic/paper":
                pr = one(at, detail="5 s", metric="position_ratio_to_kinematic")
                yr = one(at, detail="5 s", metric="yaw_ratio_to_kinematic")
                if pr is not None and yr is not None:
                    goal_rows.append(
                        [robot, name, interval_text(pr), interval_text(yr), _goal(pr, yr)]
                    )
        lines += [
            "",
            f"**{robot}**",
            *_table(["model/target", *horizons], rows),
        ]
    lines += [
        f"The 5-s drift against the kinematic model's, on the same windows (ratio of means; goal: "
        f"at most {DRIFT_GOAL:g} in both):",
        *_table(
            ["robot", "model/target", "position ratio", "heading ratio", f"goal {DRIFT_GOAL:g} x"],
            goal_rows,
        ),
        *_figure(
            "dead_reckoning.png",
            "Dead reckoning: drift against horizon, every robot (time-block cross-validated; shared axes per row)",
            shown,
        ),
    ]
    return lines + _regions(dr) + _drift_limits(t)


def _goal(pr: pd.Series, yr: pd.Series) -> str:
    """Reached where both intervals lie at or below the goal, missed where either lies above."""
    if pr["high"] <= DRIFT_GOAL and yr["high"] <= DRIFT_GOAL:
        return "**reached**"
    above = [q for q, r in (("position", pr), ("heading", yr)) if r["low"] > DRIFT_GOAL]
    return f"missed ({' and '.join(above)})" if above else "undecided (an interval spans it)"


def _regions(dr: pd.DataFrame) -> list[str]:
    rows = []
    for robot in dict.fromkeys(dr["robot"]):
        mine = select(dr, robot=robot, metric="position_mean_cm")
        for model, target, name in _models(mine):
            at = select(mine, model=model, target=target)
            cells = []
            for region in ("straight", "lateral", "turning", "mixed"):
                r = one(at, detail=f"5 s, {region}")
                cells.append(
                    f"{number_text(r['value'], 1)} ({r['n']:.0f})"
                    if r is not None and r["n"]
                    else "-"
                )
            rows.append([robot, name, *cells])
    return [
        "5-s position drift [cm] per command region (windows):",
        *_table(["robot", "model/target", "straight", "lateral", "turning", "mixed"], rows),
    ]


def _drift_limits(t: pd.DataFrame) -> list[str]:
    lim = select(t, section="drift_limits")
    if lim.empty:
        return []
    lines = [
        "### What limits dead reckoning",
        "",
        "Chaining sums the footprints' errors, so what drift sees is the error of a stride (two "
        "consecutive steps, one of each leg). Per-step residuals of the footprint models (time-"
        "block cross-validated), the correlation of consecutive steps' yaw errors, and the "
        "stride's error; *hybrid + boosted trees* adds gradient-boosted trees on the hybrid's "
        "residual from the command at the step and the two before, the leg and the step "
        "interval: what a function of the command history can still explain.",
    ]
    rows = []
    for robot in dict.fromkeys(lim["robot"]):
        mine = select(lim, robot=robot)
        for model, target, name in _models(mine):
            at = select(mine, model=model, target=target)

            def v(metric: str, digits: int = 2, sign: bool = False, _at: pd.DataFrame = at) -> str:
                r = one(_at, metric=metric)
                return number_text(r["value"], digits, sign) if r is not None else "-"

            rows.append(
                [robot, name, v("position_mean_cm"), v("yaw_sd_deg"), v("yaw_lag1", sign=True),
                 v("stride_yaw_sd_deg"), v("stride_position_sd_cm")]
            )  # fmt: skip
    lines += _table(
        ["robot", "model", "per step: position [cm]", "yaw sd [deg]", "lag-1 r (yaw)",
         "stride: yaw sd [deg]", "position sd [cm]"],
        rows,
    )  # fmt: skip
    for robot in dict.fromkeys(lim["robot"]):
        lines += _limits_sentence(select(lim, robot=robot), robot)
    return lines


def _limits_sentence(lim: pd.DataFrame, robot: str) -> list[str]:
    """What the numbers say of one robot's drift: whether the kinematic error alternates
    between the legs (a negative lag-1 r whose stride cancels), and whether the command history
    explains more (the boosted trees' stride yaw against the hybrid's)."""

    def value(model: str, metric: str) -> float:
        r = one(lim, model=model, metric=metric, target="footprint" if "/" not in model else "")
        return float(r["value"]) if r is not None else math.nan

    kin_lag = value("kinematic", "yaw_lag1")
    kin_step, kin_stride = value("kinematic", "yaw_sd_deg"), value("kinematic", "stride_yaw_sd_deg")
    hyb_stride = value("hybrid", "stride_yaw_sd_deg")
    trees = one(lim, model="hybrid + boosted trees", metric="stride_yaw_sd_deg")
    out = []
    if np.isfinite(kin_lag):
        independent = kin_step * math.sqrt(2)  # the stride of independent steps
        if kin_lag < -0.2:
            out.append(
                f"On {robot} the kinematic model's yaw error alternates between the legs (lag-1 "
                f"r = {kin_lag:+.2f}): its stride error, {kin_stride:.2f}°, is below the "
                f"{independent:.2f}° of independent steps, so part of its per-step error cancels "
                f"and never reaches the heading."
            )
        else:
            out.append(
                f"On {robot} consecutive yaw errors of the kinematic model are "
                f"{'positively correlated' if kin_lag > 0.2 else 'nearly independent'} (lag-1 r = "
                f"{kin_lag:+.2f}): its stride error ({kin_stride:.2f}°) is "
                f"{'above' if kin_stride > independent else 'about'} that of independent steps "
                f"({independent:.2f}°), and reaches the heading."
            )
    if trees is not None and np.isfinite(hyb_stride):
        gain = 1 - trees["value"] / hyb_stride
        out.append(
            f"The command history explains {'little' if gain < 0.1 else 'part'} of the rest: the "
            f"boosted trees change the hybrid's stride yaw error by {-gain:+.0%} "
            f"({hyb_stride:.2f}° -> {trees['value']:.2f}°)"
            + (
                "; what remains needs the robot's own state (trunk attitude, joint angles), "
                "which a predictor of the command F(g, phase) does not see."
                if gain < 0.1
                else "."
            )
        )
    return ["", " ".join(out), ""] if out else []


def _hit_differences(robot: str, mode: str, mine: pd.DataFrame) -> list[list[str]]:
    """The rows "A vs B, A - B [pp], verdict" of one robot and mode's paired hit-share
    differences (the planning and the tennis-ball sections)."""
    out = []
    for r in mine[mine["metric"] == "hit_share_difference"].itertuples():
        d = pd.Series(r._asdict())
        out.append([robot, mode, r.model, interval_text(d, 0, 100, sign=True),
                    _verdict(d, lower_is_better=False)])  # fmt: skip
    return out


def _ball(t: pd.DataFrame, about: dict) -> list[str]:
    """The walks onto a tennis ball: each method's hits, clean hits, touches, falls, steps."""
    ball = select(t, section="ball")
    if ball.empty:
        return []
    low, high = TARGET_DISTANCE
    rows, pairs = [], []
    for (robot, mode), mine in ball.groupby(["robot", "mode"], sort=False):
        for method in [m for m in METHODS if (mine["model"] == m).any()]:
            at = select(mine, model=method)
            v = functools.partial(one, at)
            rows.append(
                [robot, mode, method, interval_text(v(metric="hit_share"), 0, 100),
                 interval_text(v(metric="clean_hit_share"), 0, 100),
                 number_text(100 * v(metric="touched_share")["value"], 0),
                 f"{v(metric='falls')['value']:.0f}", number_text(v(metric="steps_median")["value"], 0)]
            )  # fmt: skip
        pairs += _hit_differences(robot, mode, mine)
    return [
        "",
        "## Stepping on a tennis ball (beyond the paper)",
        "",
        f"A tennis ball ({100 * TENNIS_BALL.diameter:g} cm, {1000 * TENNIS_BALL.mass:g} g, rolling "
        f"on the field) at each of the first {about['config']['ball_placements']} planning "
        f"targets' positions ({low:g}-{high:g} m away); the robot walks to bring a foot down on "
        "it, re-planned from every measured footstep and the ball as the capture sees it before "
        "each step. The planners choose the foot whose plan needs fewer steps, the naive "
        "controller the foot on the ball's side. The ball is taller than these robots lift a "
        "foot, so no foot lands on top of it: a hit is the chosen foot touching the ball while "
        "it comes down (the simulator's contacts, every physics step), aimed to meet it with "
        f"the toe ({100 * TOE_OVERLAP:g} cm into it). A clean hit touched it with nothing "
        "before (a push moves the ball, and the walk follows it); a fall is a miss. Hits with "
        "the exact binomial 95 % interval.",
        *_table(
            [
                "robot",
                "mode",
                "method",
                "hit [%]",
                "clean hit [%]",
                "touched it before [% of walks]",
                "falls",
                "steps (median)",
            ],
            rows,
        ),
        "Methods on the same placements: the difference of hit shares [percentage points] with "
        "the paired bootstrap interval over placements.",
        *_table(["robot", "mode", "A vs B", "A - B [pp]", "verdict"], pairs),
    ]


def _kick(t: pd.DataFrame, about: dict) -> list[str]:
    """The kicks: each method's successes, the ball's direction and roll, obstacle touches, and
    the issue's goals judged on their intervals."""
    kick = select(t, section="kick")
    if kick.empty:
        return []
    rows, pairs, goals = [], [], []
    low, high = BALL_DISTANCE
    for (robot, mode), mine in kick.groupby(["robot", "mode"], sort=False):
        for method in [m for m in METHODS if (mine["model"] == m).any()]:
            at = select(mine, model=method)
            v = functools.partial(one, at)

            def value(metric: str, v=v) -> float:
                return v(metric=metric)["value"]

            rows.append(
                [robot, mode, method, interval_text(v(metric="hit_share"), 0, 100),
                 interval_text(v(metric="on_target_share"), 0, 100),
                 number_text(100 * value("kicked_share"), 0),
                 f"{number_text(value('direction_error_median_deg'), 1)} / "
                 f"{number_text(value('direction_error_p95_deg'), 1)}",
                 number_text(value("deflection_median_deg"), 1),
                 number_text(value("roll_median_m"), 2),
                 f"{value('obstacle_touch_steps'):.0f} / {value('kicks_touching_obstacles'):.0f}",
                 f"{value('falls'):.0f}", number_text(value("steps_median"), 0)]
            )  # fmt: skip
        pairs += _hit_differences(robot, mode, mine)
        aimed = one(mine, model=METHODS[0], metric="on_target_share")
        verdict = (
            "met" if aimed["low"] >= KICK_GOAL
            else f"not met (the interval lies below {KICK_GOAL:.0%})" if aimed["high"] < KICK_GOAL
            else f"undecided (the interval spans {KICK_GOAL:.0%})"
        )  # fmt: skip
        goals.append(f"{robot} {interval_text(aimed, 0, 100)} %: {verdict}")
    touches = select(kick, metric="kicks_touching_obstacles")["value"].sum()
    with_obstacles = select(kick, metric="kicks_with_obstacles")["value"].sum()
    return [
        "",
        "## Kicking a ball toward a goal, around other robots (beyond the paper)",
        "",
        f"A KidSize ball ({100 * KIDSIZE_BALL.diameter:g} cm, {1000 * KIDSIZE_BALL.mass:g} g) "
        f"{low:g}-{high:g} m from the robot in any direction, a goal in any direction from it, "
        f"and 0-{MAX_OBSTACLES} other robots ({100 * 2 * OBSTACLE_RADIUS:g} cm cylinders, half "
        f"of them walking to and fro at {100 * OBSTACLE_SPEED:g} cm/s) between the robot and the "
        f"ball: {about['config']['kicks']} kicks per robot and method. The robot walks around "
        "the obstacles and the ball to a staging pose behind the ball, facing the goal, "
        "re-planned from every measured footstep, ball and obstacle, then walks on through the "
        "ball: the kicking foot's swing meets it. The planners choose the kicking foot and "
        f"the kick's heading (within {max(abs(np.degrees(OFFSETS))):g}° of the goal's "
        "direction) by forecasting the steps of each of the 8 approaches with their own model; "
        "the naive controller kicks straight at the goal with the foot on the ball's side, on "
        "the same path around the obstacles. A success: the ball rolls within "
        f"{np.degrees(DIRECTION_TOLERANCE):g}° of the goal's direction and at least "
        f"{MIN_ROLL:g} m, nothing of the robot touches an obstacle, and it does not fall. "
        "Shares with the exact binomial 95 % interval; the direction and roll of the kicks "
        "that met the ball; deflection: how far outward of the kick's heading (toward the "
        "kicking foot's side) the ball left.",
        *_table(
            [
                "robot",
                "mode",
                "method",
                "success [%]",
                "on target [%]",
                "met the ball [%]",
                "direction error, median / p95 [°]",
                "deflection, median [°]",
                "roll, median [m]",
                "obstacle touches (steps / kicks)",
                "falls",
                "steps (median)",
            ],
            rows,
        ),
        "Methods on the same kicks: the difference of success shares [percentage points] with "
        "the paired bootstrap interval over kicks.",
        *_table(["robot", "mode", "A vs B", "A - B [pp]", "verdict"], pairs),
        f"The goal of at least {KICK_GOAL:.0%} of kicks on target with the learned planner: "
        + "; ".join(goals)
        + f". No contact with an obstacle: {touches:.0f} of {with_obstacles:.0f} kicks with "
        "obstacles (every robot and method) touched one.",
    ]


def _planning(t: pd.DataFrame, about: dict, shown: set[str]) -> list[str]:
    """One section of the report, in reading order (long on purpose: its tables and its
    sentences, each made from the rows it reads)."""
    plan = select(t, section="planning")
    if plan.empty:
        return []
    low, high = TARGET_DISTANCE
    config = about["config"]
    fb = about.get("feedback")
    rows, tighter, pairs = [], [], []
    for (robot, mode), mine in plan.groupby(["robot", "mode"], sort=False):
        for method in [m for m in METHODS if (mine["model"] == m).any()]:
            at = select(mine, model=method)

            def v(
                metric: str, digits: int = 2, detail: str = "", _at: pd.DataFrame = at
            ) -> pd.Series:
                return one(_at, metric=metric, detail=detail)

            rows.append(
                [robot, mode, method, interval_text(v("hit_share"), 0, 100), f"{v('falls')['value']:.0f}",
                 number_text(100 * v("hit_share_standing")["value"], 0),
                 f"{number_text(v('position_mean_cm')['value'])} / {number_text(v('position_p95_cm')['value'])}",
                 f"{number_text(v('yaw_mean_deg')['value'])} / {number_text(v('yaw_p95_deg')['value'])}",
                 number_text(v("steps_median")["value"], 0)]
            )  # fmt: skip
            tighter.append(
                [robot, mode, method]
                + [
                    number_text(100 * v("hit_share", detail=f"within {cm:g} cm")["value"], 0)
                    for cm in TIGHTER_CM
                ]
            )
        pairs += _hit_differences(robot, mode, mine)
    walked = set(plan[["robot", "mode", "model"]].itertuples(index=False, name=None))
    missing = []
    for robot, mode in sorted({(r, m) for r, m, _ in walked}):
        left = [m for m in METHODS if (robot, mode, m) not in walked]
        if left:
            missing.append(f"{robot} {mode}: {', '.join(left)}")
    limit = f" (|g|_1 up to {fb['command_limit']:g} with feedback)" if fb else ""
    lines = [
        "",
        "## Footstep planning to a target (beyond the paper)",
        "",
        f"{config['planning_targets']} random targets per robot and mode, {low:g}-{high:g} m away "
        f"with any heading, for either foot; walked in closed loop{limit}, re-planning from every "
        f"measured footstep. The planner's learned model is {PLANNER_MODEL}. A hit is within "
        f"{100 * HIT_POSITION:g} cm (half a tennis ball) and {np.degrees(HIT_YAW):g}°; a fall is "
        "a miss. Hits with the exact binomial 95 % interval; position and heading error of the "
        "walks that arrived, mean / 95th percentile.",
        *_table(
            [
                "robot",
                "mode",
                "method",
                "hit [%]",
                "falls",
                "hit, walks that did not fall [%]",
                "position [cm]",
                "heading [deg]",
                "steps (median)",
            ],
            rows,
        ),
    ]
    if missing:
        lines += [f"Not walked (to keep the run short): {'; '.join(missing)}.", ""]
    lines += [
        "Methods on the same targets: the difference of hit shares [percentage points] with the "
        "paired bootstrap interval over targets.",
        *_table(["robot", "mode", "A vs B", "A - B [pp]", "verdict"], pairs),
        f"The same walks at tighter position tolerances (heading within {np.degrees(HIT_YAW):g}°), "
        "hits [%]:",
        *_table(["robot", "mode", "method", *(f"within {cm:g} cm" for cm in TIGHTER_CM)], tighter),
        *_figure(
            "planning.png",
            f"Final foot position error of every target, every robot and mode (dashed: {100 * HIT_POSITION:g} cm, a hit)",
            shown,
        ),
    ]
    return lines


def _feedback(t: pd.DataFrame, about: dict, shown: set[str]) -> list[str]:
    """One section of the report, in reading order (long on purpose: its tables and its
    sentences, each made from the rows it reads)."""
    fb = about.get("feedback")
    modes = select(t, section="modes")
    if fb is None or modes.empty:
        return []
    gains = ", ".join(
        f"{k.removeprefix('feedback_')} {v:g}" for k, v in sorted(fb["gains"].items())
    )
    walked = select(t, section="walked", group=DESIGNED)
    falls = [
        [robot, mode] + [number_text(one(walked, robot=robot, mode=mode, metric=m)["value"], 0)
                         for m in ("falls", "stumbles", "steps")]
        for robot in dict.fromkeys(walked["robot"]) for mode in MODES
        if one(walked, robot=robot, mode=mode, metric="falls") is not None
    ]  # fmt: skip
    rows, pairs = [], []
    for robot in dict.fromkeys(modes["robot"]):
        mine = select(modes, robot=robot)
        for model, target, name in _models(mine):
            at = select(mine, model=model, target=target)
            cells = [
                interval_text(one(at, mode=mode, detail=detail, metric="position_mean_cm"))
                for detail in ("per step", "5 s")
                for mode in MODES
            ]
            rows.append([robot, name, *cells])
        for r in mine[mine["metric"] == "position_difference_cm"].itertuples():
            s = pd.Series(r._asdict())
            pairs.append([robot, r.mode, r.model, interval_text(s, sign=True), _verdict(s)])
    inputs = select(t, section="inputs")
    input_rows = []
    for (robot, target), mine in inputs.groupby(["robot", "target"], sort=False):
        alone = select(mine, model="hybrid + one input", metric="position_mean_cm").sort_values(
            "value"
        )
        best = "; ".join(
            f"{r.detail} {r.value:.2f} cm ("
            + ", ".join(
                number_text(
                    one(mine, model="hybrid", detail=r.detail, metric=f"pearson_r_{a}")["value"],
                    2,
                    True,
                )
                for a in ("sagittal", "lateral", "yaw")
            )
            + ")"
            for r in alone.head(3).itertuples()
        )
        input_rows.append(
            [robot, target, interval_text(one(mine, model="hybrid", detail="", metric="position_mean_cm")),
             interval_text(one(mine, model="hybrid + every input", metric="position_mean_cm")), best]
        )  # fmt: skip
    return [
        "",
        "## Trunk-attitude feedback beside the open loop (beyond the paper)",
        "",
        "Each robot walked the same commands (the same seed) a second time with the gait's "
        "trunk-attitude feedback on (docs/gait.md): the IMU's roll and pitch (20 ms late, biased "
        f"and noisy) correct the leg and foot angles. Gains: {gains}.",
        *_table(["robot", "mode", "falls", "stumbles", "steps"], falls),
        "Every model fitted on each mode's own steps, cross-validated on contiguous time blocks: "
        "mean position error [cm] per step (against each model's own target: *paper* p = T(q), "
        "*footprint* the foot from the other foot's landing) and after 5 s of chained steps.",
        *_table(
            [
                "robot",
                "model/target",
                "per step, open loop",
                "per step, feedback",
                "5-s drift, open loop",
                "5-s drift, feedback",
            ],
            rows,
        ),
        "Learned against baseline models of the same target, on the same steps (learned - "
        "baseline [cm]):",
        *_table(["robot", "mode", "A vs B", "A - B [cm]", "verdict"], pairs),
        "Which feedback inputs matter (feedback on): the hybrid model plus a linear term in the "
        "feedback corrections, all together and each alone, cross-validated; the three that help "
        "most alone, with the correlation r of the hybrid's residual with the input (sagittal, "
        "lateral, yaw). Inputs the gains hold at 0 are left out.",
        *_table(
            ["robot", "target", "hybrid [cm]", "with every input [cm]", "the three best alone"],
            input_rows,
        ),
        *_figure(
            "feedback.png",
            "Open loop beside feedback: per-step error and 5-s drift of every model (shared axes per row)",
            shown,
        ),
    ]


def _detection(t: pd.DataFrame) -> list[str]:
    det = select(t, section="detection")
    rows = []
    for (session, _mode), mine in det.groupby(["detail", "mode"], sort=False):
        for model, label in (("paper", "paper (τ = 1 s)"), ("stepcast", "stepcast (τ = 0.01 s)")):
            at = select(mine, model=model)

            def v(metric: str, digits: int = 3, _at: pd.DataFrame = at) -> str:
                r = one(_at, metric=metric)
                return number_text(r["value"], digits) if r is not None else "-"

            rows.append(
                [session, label, v("detected", 0), v("precision"), v("recall"), v("recall_observable"),
                 v("timing_median_frames", 0), v("position_median_mm", 1), v("yaw_median_deg", 2)]
            )  # fmt: skip
    return [
        "",
        "## Step detection against ground truth (paper eq. 9)",
        "",
        "A step is an interval where |h_l - h_r| + τ |v_l - v_r| is below 0.01 m. The paper adds "
        "heights and velocities as they are (τ = 1 s); stepcast weighs velocity by τ = 0.01 s. "
        "Both are measured against the simulator's true touch-downs; recall over every true "
        "step, and over those the capture could see. Timing [frames], footstep position [mm] and "
        "yaw [deg]: medians over matched steps.",
        *_detection_sentence(det),
        *_table(
            [
                "session",
                "weighting",
                "detected",
                "precision",
                "recall",
                "recall (seen)",
                "timing",
                "position",
                "yaw",
            ],
            rows,
        ),
    ]


def _detection_sentence(det: pd.DataFrame) -> list[str]:
    recall = det[det["metric"] == "recall"].groupby("model")["value"].mean()
    if not {"paper", "stepcast"} <= set(recall.index):
        return []
    paper, ours = recall["paper"], recall["stepcast"]
    better = (
        "stepcast's weighting" if ours > paper else "the paper's" if paper > ours else "neither"
    )
    return [
        "",
        f"Mean recall: {paper:.3f} with the paper's weighting, {ours:.3f} with stepcast's: "
        f"{better} finds more of the true steps.",
    ]


def _choices() -> list[str]:
    return [
        "",
        "## Choices",
        "",
        f"- **Intervals.** A mean over steps: block bootstrap, the steps cut into spans of "
        f"{BLOCK_SECONDS:g} s of one session, {RESAMPLES} resamples, percentile interval. Two "
        "models on the same steps: the same bootstrap of their per-step difference (paired). "
        "Drift: windows resampled by the span they start in; ratios as ratios of means. Hits: "
        "exact binomial; two methods on the same targets: bootstrap of the paired difference. "
        "Correlations: Fisher z (steps taken as independent). **beats** only where the paired "
        "interval excludes 0; otherwise **tie**.",
        f"- **The planner's model**: {PLANNER_MODEL} (it chains from where each foot landed, "
        "which is what the closed loop measures), against the kinematic model and a naive "
        "controller.",
        "- **Step detection**: eq. 9 with velocity weighted by τ = 0.01 s; the paper's τ = 1 s "
        "is measured beside it in the detection table.",
        "- **In-sample or cross-validated**: the fitted lines and their R^2, Fig. 8 and 9, the "
        "step-size shares and rho, and Table 1's in-sample column are on the steps the lines "
        "were fitted on; every other error is cross-validated (the paper's random folds, folds "
        "of contiguous time, or transfer), per robot or pooled as its row says.",
    ]


def _times(times: dict[str, float] | None) -> list[str]:
    if not times:
        return []
    return ["", "## Time of each stage", "", "| stage | seconds |", "|---|---|"] + [
        f"| {stage} | {seconds:.1f} |" for stage, seconds in times.items()
    ]


def report_markdown(
    table: pd.DataFrame,
    about: dict[str, object],
    times: dict[str, float] | None = None,
    figures: set[str] | None = None,
) -> str:
    """The report of a results ``table`` (``report.tables``): every section in reading order,
    each figure in ``figures`` (file names) next to its table."""
    shown = set(figures or ())
    sections = (
        _introduction(table, about),
        _claims(table),
        _prediction(table, shown),
        _baselines(table),
        _exhaustion(table, shown),
        _step_size(table, shown),
        _dead_reckoning(table, shown),
        _planning(table, about, shown),
        _ball(table, about),
        _kick(table, about),
        _feedback(table, about, shown),
        _detection(table),
        _choices(),
        _times(times),
    )
    return "\n".join(line for section in sections for line in section) + "\n"


def markdown_to_html(markdown: str) -> str:
    """A standalone HTML page of the Markdown (CommonMark with tables, by markdown-it-py)."""
    from markdown_it import MarkdownIt

    body = MarkdownIt("commonmark", {"html": True}).enable("table").render(markdown)
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>stepcast report</title>"
        f"<style>{STYLE}</style></head><body>\n{body}</body></html>\n"
    )


def write_report(
    folder: Path, table: pd.DataFrame, about: dict, times: dict[str, float] | None = None
) -> None:
    """``report.md`` and ``report.html`` in ``folder``, with the figures found in
    ``folder/figures``."""
    from stepcast.atomic import atomic_file

    figures = {p.name for p in (Path(folder) / "figures").glob("*.png")}
    markdown = report_markdown(table, about, times, figures)
    for name, text in (("report.md", markdown), ("report.html", markdown_to_html(markdown))):
        with atomic_file(Path(folder) / name) as tmp:
            Path(tmp).write_text(text, encoding="utf-8")


def render_results(folder: Path) -> Path:
    """``report.md`` and ``report.html`` of a results folder again, from its ``metrics.json``
    alone (the stage times are not in it, so the report has none); returns the HTML's path.
    Raises ``ResultsTableError`` (one line) for a folder that is not one reproduce wrote."""
    from stepcast.atomic import written_by_stepcast
    from stepcast.report.tables import ResultsTableError, read_results

    folder = Path(folder)
    if not folder.is_dir() or not written_by_stepcast(folder):
        raise ResultsTableError(
            f"{str(folder)!r} is not a results folder stepcast wrote (`stepcast reproduce --out`)"
        )
    table, about = read_results(folder)
    write_report(folder, table, about)
    return folder / "report.html"


def write_figures(folder: Path, results: Results) -> None:
    """Every figure of the report, as PNG files in ``folder`` (created).

    Long on purpose: one block per figure, in the report's order.
    """
    import matplotlib.pyplot as plt

    from stepcast.predict.validation import step_arrays
    from stepcast.report.figures import (
        plot_drift,
        plot_error_vs_step_size,
        plot_feedback,
        plot_fitted_line,
        plot_learning_curve,
        plot_planning,
        plot_prediction_comparison,
        plot_working_space,
        save_figure,
    )

    folder = Path(folder)
    folder.mkdir()
    steps, ex, table = results.steps, results.experiments, results.table
    gait = next(iter(results.gaits.values()))
    fig, ax = plt.subplots(figsize=(12, 4))
    plot_prediction_comparison(table[table["section"] == "prediction"], ax)
    save_figure(fig, folder / "prediction_comparison.png")
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for ax, axis in zip(axes, ("lateral", "sagittal", "yaw"), strict=True):
        plot_fitted_line(steps, gait, axis, ax)
    save_figure(fig, folder / "fig8_fitted_lines.png")
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    g, leg, _, _ = step_arrays(steps)
    predicted = ex.predictors["learned"].footsteps(g, leg)
    for ax, side in zip(axes, ("left", "right"), strict=True):
        m = (steps["leg"] == side).to_numpy()
        plot_working_space(steps[m], predicted[m], ax)
        ax.set_title(f"{side} foot steps")
    save_figure(fig, folder / "fig9_working_spaces.png")
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_learning_curve(ex.learning_curve, 100 * ex.errors["kinematic"][0].mean(), ax)
    save_figure(fig, folder / "error_vs_training_size.png")
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_error_vs_step_size(ex.sizes, {n: e[0] for n, e in ex.errors.items()}, ax)
    save_figure(fig, folder / "error_vs_step_size.png")
    walks = results.planning_walks()
    fig, axes = plt.subplots(
        1, len(walks), figsize=(4.2 * len(walks), 4), sharex=True, sharey=True, squeeze=False
    )
    plot_planning(walks, axes[0], METHODS)
    save_figure(fig, folder / "planning.png")
    dr = table[table["section"] == "dead_reckoning"]
    robots = list(dict.fromkeys(dr["robot"]))
    fig, axes = plt.subplots(
        2, max(1, len(robots)), figsize=(4.5 * max(1, len(robots)), 8), squeeze=False,
        sharex=True, sharey="row", layout="constrained",
    )  # fmt: skip
    for column, robot in enumerate(robots):
        for row, quantity in enumerate(("position", "heading")):
            plot_drift(dr[dr["robot"] == robot], axes[row, column], quantity)
            axes[row, column].set_title(f"{robot}: {quantity} drift")
    save_figure(fig, folder / "dead_reckoning.png")
    modes = table[table["section"] == "modes"]
    if len(modes):
        robots = list(dict.fromkeys(modes["robot"]))
        fig, axes = plt.subplots(
            2, len(robots), figsize=(6 * len(robots), 8), squeeze=False, sharey="row",
            layout="constrained",
        )  # fmt: skip
        for column, robot in enumerate(robots):
            for row, detail in enumerate(("per step", "5 s")):
                plot_feedback(modes[modes["robot"] == robot], detail, axes[row, column])
                title = "per-step error" if detail == "per step" else "5-s drift"
                axes[row, column].set_title(f"{robot}: {title}")
        save_figure(fig, folder / "feedback.png")
