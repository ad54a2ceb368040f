"""The paper's claims, each with the paper's value, ours, and a verdict computed by a rule.

Every claim is a function of the results table (``report.tables``): it reads its numbers, says
them, and applies the rule written beside it. A verdict is ``confirmed``, ``refuted`` or ``not
comparable`` (with the reason); nothing is a fixed string that another result would leave standing
(``tests/test_claims.py`` feeds results of the opposite sign). The paper's numbers are restated
from ``shared/PAPER-NUMBERS.md``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from stepcast.intervals import compare
from stepcast.plan.closed_loop import HIT_POSITION
from stepcast.report.tables import one, select

CONFIRMED, REFUTED, NOT_COMPARABLE = "confirmed", "refuted", "not comparable"
UNDECIDED = "undecided"  # a 95 % interval spans the claim's threshold

#: the paper's numbers (Schmitz, Missura, Behnke, RoboCup 2010; ``shared/PAPER-NUMBERS.md``)
PAPER_CV_ERROR_CM = 1.3
PAPER_MEAN_STEP_CM = 14.4
PAPER_ACCURACY = 0.9097  # "1.3 / 14.4 -> 90.97 % accurate"
PAPER_ZERO_STEP_CM = 12.0
PAPER_WORKING_SPACE_CM = 20.0
#: paper Table 1: Pearson r of the residual (lateral, sagittal, yaw) with each leg angle
PAPER_TABLE_1 = {
    "lateral": {"roll": 0.022, "pitch": 0.070, "yaw": 0.241},
    "sagittal": {"roll": 0.043, "pitch": 0.028, "yaw": 0.013},
    "yaw": {"roll": 0.037, "pitch": 0.020, "yaw": 0.001},
}
#: rules' thresholds
DETECTED = 0.95  # precision and recall of "identifies the steps"
LINEAR_R2 = 0.9  # a line explains at least this share of an axis's variance
IDENTITY_SLOPE = 0.1  # |slope - 1| of "almost identity"
NO_CORRELATION = 0.3  # |r| the paper reads as none (its largest, 0.241, it calls small)
TENNIS_BALL_HITS = 0.9  # the share of targets a planner hits to be "good enough"


@dataclass(frozen=True)
class Claim:
    claim: str
    paper: str
    ours: str
    verdict: str  # CONFIRMED, REFUTED or NOT_COMPARABLE
    reason: str  # why, from the numbers
    rule: str  # how the verdict is decided


NBSP = "\u00a0"  # inside a value with its interval, so that a table never breaks it


def number_text(v: float | None, digits: int = 2, sign: bool = False) -> str:
    """A number as the report writes it; ``-`` where there is none."""
    if v is None or not np.isfinite(v):
        return "-"
    return f"{v:+.{digits}f}" if sign else f"{v:.{digits}f}"


def interval_text(r, digits: int = 2, scale: float = 1.0, sign: bool = False) -> str:
    """A row's ``value [low, high]`` (the value alone where it has no interval), held together
    by no-break spaces; ``-`` for no row."""
    if r is None:
        return "-"
    value = number_text(scale * r["value"], digits, sign)
    if not (np.isfinite(r["low"]) and np.isfinite(r["high"])):
        return value
    low, high = (
        number_text(scale * r["low"], digits, sign),
        number_text(scale * r["high"], digits, sign),
    )
    return f"{value}{NBSP}[{low},{NBSP}{high}]"


def _has_interval(r) -> bool:
    return bool(np.isfinite(r["low"]) and np.isfinite(r["high"]))


#: the reason of a claim that needs intervals on a run too short to give them
NO_INTERVALS = "no 95 % intervals: the run is too short (fewer than 5 spans of 20 s of walking)"


def _listed(names: list[str], most: int = 4) -> str:
    return ", ".join(names[:most]) + (f" and {len(names) - most} more" if len(names) > most else "")


def _detection(t: pd.DataFrame) -> Claim:
    rule = f"confirmed if precision and recall are at least {DETECTED:.0%} in the paper's form"
    claim, paper = "Eq. 9 identifies the steps", "|h_l - h_r| + |v_l - v_r| < 0.01 (units unstated)"
    rows = select(t, section="detection", group="designed", mode="open loop")

    def worst(model: str) -> tuple[float, float]:
        mine = rows[rows["model"] == model]
        return (
            float(mine.loc[mine["metric"] == "precision", "value"].min()),
            float(mine.loc[mine["metric"] == "recall", "value"].min()),
        )

    if rows.empty:
        return Claim(claim, paper, "-", NOT_COMPARABLE, "no detection rows", rule)
    (pp, pr), (sp, sr) = worst("paper"), worst("stepcast")
    ours = (
        f"paper's weighting (τ = 1 s): precision {pp:.3f}, recall {pr:.3f}; stepcast's "
        f"(τ = 0.01 s): {sp:.3f}, {sr:.3f} (worst session)"
    )
    if min(pp, pr) >= DETECTED:
        return Claim(claim, paper, ours, CONFIRMED, "both at least 0.95 as the paper weighs", rule)
    return Claim(
        claim, paper, ours, REFUTED,
        f"below {DETECTED:.0%} in the paper's form; "
        + ("re-weighted (τ = 0.01 s) it identifies them" if min(sp, sr) >= DETECTED
           else "re-weighted too it misses steps"),
        rule,
    )  # fmt: skip


def _linear(t: pd.DataFrame) -> Claim:
    rule = f"confirmed if each line has R^2 of at least {LINEAR_R2:g} on the steps"
    claim = "Each footstep component is a linear function of one leg angle (Fig. 8)"
    r2 = select(t, section="lines", group="designed", metric="r2")
    ours = ", ".join(f"{r.target} R^2 {r.value:.2f}" for r in r2.itertuples())
    low = r2[r2["value"] < LINEAR_R2]
    if r2.empty:
        return Claim(claim, "linear relations", "-", NOT_COMPARABLE, "no fitted lines", rule)
    if low.empty:
        return Claim(
            claim, "linear relations", ours, CONFIRMED, "every line explains the axis", rule
        )
    return Claim(
        claim, "linear relations", ours, REFUTED,
        f"the {', '.join(low['target'])} line(s) explain less than {LINEAR_R2:g}", rule,
    )  # fmt: skip


def _yaw_identity(t: pd.DataFrame) -> Claim:
    rule = f"confirmed if the yaw line's slope is within {IDENTITY_SLOPE:g} of 1"
    claim = "The yaw map is almost the identity"
    r = one(t, section="lines", group="designed", target="yaw", metric="slope")
    if r is None:
        return Claim(claim, "almost identity", "-", NOT_COMPARABLE, "no yaw line", rule)
    ours = f"slope {r['value']:.3f}"
    off = abs(r["value"] - 1)
    verdict = CONFIRMED if off <= IDENTITY_SLOPE else REFUTED
    return Claim(claim, "almost identity", ours, verdict, f"|slope - 1| = {off:.3f}", rule)


def _beats(t: pd.DataFrame, folds: tuple[str, ...]) -> dict[str, list[str]]:
    """The rows of the prediction table (``folds``) by the verdict of learned - kinematic:
    ``beats``, ``tie``, ``loses``, or ``none`` (no interval)."""
    rows = select(
        t, section="prediction", model="learned vs kinematic", metric="position_difference_cm"
    )
    out: dict[str, list[str]] = {"beats": [], "tie": [], "loses": [], "none": []}
    for r in rows[rows["folds"].isin(folds)].to_dict("records"):
        verdict = compare(r["low"], r["high"]) if _has_interval(r) else "none"
        out[verdict].append(f"{r['robot']} {r['folds']}")
    return out


def _judge_rows(found: dict[str, list[str]], claim: str, paper: str, rule: str) -> Claim:
    """A claim that the learned lines beat kinematics in every row of ``found``."""
    total = sum(len(v) for v in found.values())
    ours = f"beats in {len(found['beats'])} of {total} rows"
    if total == 0:
        return Claim(claim, paper, "-", NOT_COMPARABLE, "no rows", rule)
    if found["none"] and not (found["tie"] or found["loses"]):
        return Claim(claim, paper, ours, NOT_COMPARABLE, NO_INTERVALS, rule)
    if found["tie"] or found["loses"] or found["none"]:
        said = [f"{v} in {_listed(found[v])}" for v in ("loses", "tie") if found[v]]
        said += [f"no interval in {_listed(found['none'])}"] if found["none"] else []
        return Claim(claim, paper, ours, REFUTED, "; ".join(said), rule)
    return Claim(claim, paper, ours, CONFIRMED, "every interval excludes 0", rule)


def _learned_everywhere(t: pd.DataFrame) -> Claim:
    rule = "confirmed if in every row the paired 95 % interval of learned - kinematic is below 0"
    claim = "The learned model beats the kinematic model in every experiment"
    found = _beats(t, ("random", "blocks", "transfer"))
    return _judge_rows(found, claim, "every learned model", rule)


def _cv_error(t: pd.DataFrame) -> Claim:
    rule = (
        f"confirmed if our interval's upper end is at most the paper's {PAPER_CV_ERROR_CM:g} cm; "
        "refuted if its lower end is above it"
    )
    claim = "4-fold cross-validated error of the learned model, full set"
    keys = {"section": "prediction", "group": "designed", "robot": "all", "model": "learned"}
    r = one(t, folds="random", metric="position_mean_cm", **keys)
    b = one(t, folds="blocks", metric="position_mean_cm", **keys)
    paper = f"about {PAPER_CV_ERROR_CM:g} cm"
    if r is None:
        return Claim(claim, paper, "-", NOT_COMPARABLE, "no full-set row", rule)
    ours = f"{interval_text(r)} cm (random folds)" + (
        f"; {interval_text(b)} cm (folds of time)" if b is not None else ""
    )
    if not _has_interval(r):
        return Claim(claim, paper, ours, NOT_COMPARABLE, NO_INTERVALS, rule)
    if r["high"] <= PAPER_CV_ERROR_CM:
        verdict, reason = CONFIRMED, "at least as accurate as the paper's"
    elif r["low"] > PAPER_CV_ERROR_CM:
        verdict, reason = REFUTED, "less accurate than the paper's"
    else:
        verdict, reason = CONFIRMED, "the paper's value is inside our interval"
    return Claim(claim, paper, ours, verdict, reason, rule)


def _ariane_conny(t: pd.DataFrame) -> Claim:
    rule = "confirmed if ariane's error is lower and the two intervals do not overlap"
    claim = "Ariane is predicted better than Conny (Conny stumbles)"
    keys = {"section": "prediction", "group": "designed", "folds": "random", "model": "learned",
            "metric": "position_mean_cm"}  # fmt: skip
    a, c = one(t, robot="ariane", **keys), one(t, robot="conny", **keys)
    paper = "ariane 1.1 cm, conny worse"
    if a is None or c is None:
        return Claim(claim, paper, "-", NOT_COMPARABLE, "ariane or conny missing", rule)
    ours = f"ariane {interval_text(a)} cm, conny {interval_text(c)} cm"
    if not (_has_interval(a) and _has_interval(c)):
        return Claim(claim, paper, ours, NOT_COMPARABLE, NO_INTERVALS, rule)
    if a["high"] < c["low"]:
        return Claim(claim, paper, ours, CONFIRMED, "ariane's interval lies below conny's", rule)
    if a["value"] >= c["value"]:
        return Claim(claim, paper, ours, REFUTED, "conny is predicted as well or better", rule)
    return Claim(claim, paper, ours, REFUTED, "ariane is lower, but the intervals overlap", rule)


def _transfer(t: pd.DataFrame) -> Claim:
    rule = "confirmed if every transfer row's learned - kinematic interval is below 0"
    claim = "Models trained on 500 steps of the other robot still beat kinematics"
    judged = _judge_rows(_beats(t, ("transfer",)), claim, "all beat", rule)
    rows = select(
        t, section="prediction", folds="transfer", model="learned", metric="position_mean_cm"
    )
    trained = sorted({d.split()[2] for d in rows["detail"] if d})
    if not trained:
        return judged
    return Claim(
        judged.claim, judged.paper, f"{judged.ours} (trained on {', '.join(trained)} steps)",
        judged.verdict, judged.reason, rule,
    )  # fmt: skip


def _exhausted(t: pd.DataFrame) -> Claim:
    rule = (
        f"confirmed if every held-out |r| (Table 1) is at most {NO_CORRELATION:g} (the paper's "
        "largest, 0.241, it reads as small)"
    )
    claim = (
        "Table 1: the residuals do not correlate with the leg angles: the lines exhaust the data"
    )
    rows = select(t, section="correlation", group="designed", folds="blocks", metric="pearson_r")
    if rows.empty:
        return Claim(claim, "largest |r| 0.241", "-", NOT_COMPARABLE, "no correlations", rule)
    top = rows.iloc[int(np.argmax(np.abs(rows["value"].to_numpy())))]
    paper = PAPER_TABLE_1[top["target"]][top["detail"]]
    ours = f"largest: {top['target']} residual with leg {top['detail']}, r = {interval_text(top)}"
    if abs(top["value"]) <= NO_CORRELATION:
        return Claim(claim, "largest |r| 0.241", ours, CONFIRMED, "no |r| above the rule's", rule)
    return Claim(
        claim, "largest |r| 0.241", ours, REFUTED,
        f"the paper has {paper:.3f} there: a coupling the 1-D lines cannot represent", rule,
    )  # fmt: skip


def _non_linear(t: pd.DataFrame) -> Claim:
    rule = "refuted if the paired interval of non-linear - lines lies below 0, else confirmed"
    claim = "A non-linear model (eq. 15) is not significantly better"
    r = one(t, section="models", group="designed", model="non-linear (3 leg angles) vs linear (paper)",
             metric="position_difference_cm")  # fmt: skip
    lines = one(
        t, section="models", group="designed", model="linear (paper)", metric="position_mean_cm"
    )
    if r is None or lines is None:
        return Claim(claim, "no better", "-", NOT_COMPARABLE, "no model comparison", rule)
    share = abs(r["value"]) / lines["value"]
    side = "below" if r["value"] < 0 else "above"
    ours = f"non-linear - lines = {interval_text(r)} cm ({share:.0%} {side} the lines' {lines['value']:.2f} cm)"
    if not _has_interval(r):
        return Claim(claim, "no better", ours, NOT_COMPARABLE, NO_INTERVALS, rule)
    verdict = compare(r["low"], r["high"])
    if verdict == "beats":
        return Claim(claim, "no better", ours, REFUTED, "the non-linear model is better", rule)
    why = "a tie" if verdict == "tie" else "the non-linear model is worse"
    return Claim(claim, "no better", ours, CONFIRMED, why, rule)


def _grows(t: pd.DataFrame) -> Claim:
    rule = "confirmed if Spearman's rho of the learned error with the step size has its interval above 0"
    claim = "The error grows with the distance from the zero step (Fig. 9)"
    r = one(t, section="step_size", group="designed", model="learned", metric="spearman_rho")
    if r is None:
        return Claim(claim, "grows", "-", NOT_COMPARABLE, "no step sizes", rule)
    ours = f"rho = {interval_text(r)} (in-sample errors)"
    if not _has_interval(r):
        return Claim(claim, "grows", ours, NOT_COMPARABLE, NO_INTERVALS, rule)
    if r["low"] > 0:
        return Claim(claim, "grows", ours, CONFIRMED, "larger steps have larger errors", rule)
    if r["high"] < 0:
        return Claim(claim, "grows", ours, REFUTED, "larger steps have smaller errors", rule)
    return Claim(claim, "grows", ours, REFUTED, "no rank correlation found", rule)


def _gait_property(t: pd.DataFrame, claim: str, paper: float, metric: str, what: str) -> Claim:
    rule = "not comparable: set by the gait's settings, not by the method; ours is shown"
    r = one(t, section="step_size", group="designed", metric=metric)
    ours = "-" if r is None else f"{r['value']:.1f} cm"
    return Claim(claim, f"{paper:g} cm", ours, NOT_COMPARABLE, what, rule)


def _accuracy(t: pd.DataFrame) -> Claim:
    rule = f"confirmed if 1 - error / mean |p| is at least the paper's {PAPER_ACCURACY:.2%}"
    claim = "Prediction is '90.97 % accurate' (error / mean step)"
    e = one(t, section="prediction", group="designed", robot="all", folds="random", model="learned",
             metric="position_mean_cm")  # fmt: skip
    p = one(t, section="step_size", group="designed", metric="paper_sense_mean_cm")
    if e is None or p is None:
        return Claim(claim, "90.97 %", "-", NOT_COMPARABLE, "no error or step size", rule)
    accuracy = 1 - e["value"] / p["value"]
    if not _has_interval(e):
        ours = f"{accuracy:.2%} (mean |p| {p['value']:.1f} cm)"
        return Claim(claim, "90.97 %", ours, NOT_COMPARABLE, NO_INTERVALS, rule)
    worst = 1 - e["high"] / p["value"]
    ours = (
        f"{accuracy:.2%} (at the interval's upper error {worst:.2%}; mean |p| {p['value']:.1f} cm)"
    )
    verdict = CONFIRMED if worst >= PAPER_ACCURACY else REFUTED
    reason = "as accurate or more" if verdict == CONFIRMED else "less accurate than the paper's"
    return Claim(claim, "90.97 %", ours, verdict, reason, rule)


def _tennis_ball(t: pd.DataFrame) -> Claim:
    if not select(t, section="ball").empty:
        return _real_ball(t)
    rule = (
        f"confirmed if on every robot the learned planner's 95 % lower bound of hits (within "
        f"{100 * HIT_POSITION:g} cm and 5 deg) is at least {TENNIS_BALL_HITS:.0%} in some mode"
    )
    claim = "Accurate enough to plan steps onto a tennis ball (future work)"
    rows = select(
        t, section="planning", model="planner, learned model", metric="hit_share", detail=""
    )
    if rows.empty:
        return Claim(claim, "an open question", "-", NOT_COMPARABLE, "no planning rows", rule)
    parts, short = [], []
    for robot, mine in rows.groupby("robot", sort=False):
        best = mine.iloc[int(np.argmax(mine["low"].to_numpy()))]
        parts.append(f"{robot} {interval_text(best, 0, 100)} % ({best['mode']})")
        if not best["low"] >= TENNIS_BALL_HITS:
            short.append(robot)
    ours = "; ".join(parts)
    if short:
        return Claim(claim, "an open question", ours, REFUTED, f"not on {', '.join(short)}", rule)
    return Claim(claim, "an open question", ours, CONFIRMED, "on every robot", rule)


def _real_ball(t: pd.DataFrame) -> Claim:
    """The tennis-ball claim where a real ball lay in the world (``report.planning``, ball)."""
    rule = (
        "confirmed if on every robot the learned planner's 95 % interval of walks whose foot came "
        f"down on a tennis ball lies at or above {TENNIS_BALL_HITS:.0%}, refuted if on some robot "
        "it lies below, undecided otherwise"
    )
    claim = "Accurate enough to plan steps onto a tennis ball (future work)"
    rows = select(t, section="ball", model="planner, learned model", metric="hit_share")
    parts, below, spans = [], [], []
    for r in rows.itertuples():
        parts.append(f"{r.robot} {interval_text(pd.Series(r._asdict()), 0, 100)} % ({r.mode})")
        if r.high < TENNIS_BALL_HITS:
            below.append(r.robot)
        elif not r.low >= TENNIS_BALL_HITS:
            spans.append(r.robot)
    ours = "; ".join(parts)
    if below:
        return Claim(claim, "an open question", ours, REFUTED, f"not on {', '.join(below)}", rule)
    if spans:
        reason = f"the intervals of {', '.join(spans)} include {TENNIS_BALL_HITS:.0%}"
        return Claim(claim, "an open question", ours, UNDECIDED, reason, rule)
    return Claim(claim, "an open question", ours, CONFIRMED, "on every robot", rule)


CLAIMS: tuple[Callable[[pd.DataFrame], Claim], ...] = (
    _detection,
    _linear,
    _yaw_identity,
    _learned_everywhere,
    _cv_error,
    _ariane_conny,
    _transfer,
    _exhausted,
    _non_linear,
    _grows,
    lambda t: _gait_property(
        t,
        "The working space of a foot is about 20 cm across",
        PAPER_WORKING_SPACE_CM,
        "working_space_cm",
        "the command gains c set it",
    ),
    lambda t: _gait_property(
        t,
        "The mean step is 14.4 cm",
        PAPER_MEAN_STEP_CM,
        "paper_sense_mean_cm",
        "the gait's gains and stance set it",
    ),
    lambda t: _gait_property(
        t,
        "At g = 0 the feet are 12 cm apart",
        PAPER_ZERO_STEP_CM,
        "zero_step_cm",
        "the halt pose's stance sets it",
    ),
    _accuracy,
    _tennis_ball,
)


def paper_claims(table: pd.DataFrame) -> list[Claim]:
    """Every claim of ``CLAIMS`` judged on ``table`` (``report.tables``)."""
    return [judge(table) for judge in CLAIMS]


__all__ = [
    "CLAIMS",
    "CONFIRMED",
    "NOT_COMPARABLE",
    "PAPER_TABLE_1",
    "REFUTED",
    "Claim",
    "paper_claims",
]
