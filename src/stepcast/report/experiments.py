"""The paper's experiments (Sec. 7) on stepcast's robots: pure functions of a steps table.

Errors as in ``predict.validation``. Randomness comes from one ``np.random.Generator`` passed in,
so a seed gives the same numbers on the same machine and build.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from stepcast.errors import FitError, StepcastError
from stepcast.gait.control import GaitConfig
from stepcast.geometry import wrap_angle
from stepcast.intervals import difference_interval, time_blocks
from stepcast.predict.base import (
    AXES,
    AXIS_ANGLE,
    footstep_errors,
    leg_angle_features,
    mirror_command,
    unmirror,
)
from stepcast.predict.kinematic import KinematicPredictor
from stepcast.predict.linear import LearnedPredictor
from stepcast.predict.models import TermPredictor, target_values
from stepcast.predict.odometry import HORIZONS, cross_validated_drift, cross_validated_footsteps
from stepcast.predict.validation import (
    FOLDS,
    PREDICTORS,
    Errors,
    compare_errors,
    cross_validate,
    evaluate,
    folds,
    make_predictors,
    step_arrays,
    summary,
)
from stepcast.robot.dimensions import NOMINAL
from stepcast.robot.kinematics import BodyPlan
from stepcast.step_transform import step_transform

DRIFT_HORIZON = 5.0  # [s] of dead reckoning, how the field compares odometry


def paper_table(
    steps: pd.DataFrame,
    gaits: dict[str, GaitConfig],
    rng: np.random.Generator,
    transfer_steps: int = 500,
    k: int = FOLDS,
    names: tuple[str, ...] = PREDICTORS,
    dims: BodyPlan = NOMINAL,
) -> list[dict[str, object]]:
    """Rows of the paper's table: full set, each robot alone (both fold schemes), and transfer,
    for the ``names`` of ``validation.make_predictors`` (``dims``: the robots' nominal body)."""
    robots = sorted(steps["robot"].unique())
    gait = _common_gait(gaits, robots)
    rows = []

    def row(
        data: str,
        folds: str,
        found: dict[str, Errors],
        tested: pd.DataFrame,
        robot: str,
        trained_on: int | None = None,
    ) -> dict:
        blocks = time_blocks(tested)
        return {
            "data": data,
            "folds": folds,
            "robot": robot,  # "all": the robots pooled
            "trained_on": trained_on,  # transfer: steps of the other robot
            **{n: summary(e, blocks) for n, e in found.items()},
            "comparisons": compare_errors(found, blocks),
        }

    def by_time(table: pd.DataFrame) -> pd.DataFrame:  # the order of cross_validate's errors
        return table.sort_values(["robot", "session", "time"], kind="stable")

    for scheme in ("random", "blocks"):
        result = cross_validate(steps, gait, k, scheme, rng, names, dims)
        rows.append(row("full set", scheme, result, by_time(steps), "all"))
        for robot in robots:
            alone = steps[steps["robot"] == robot]
            result = cross_validate(alone, gaits[robot], k, scheme, rng, names, dims)
            rows.append(row(robot, scheme, result, by_time(alone), robot))
    for robot in robots:
        others = steps[steps["robot"] != robot]
        if not len(others):
            continue
        pick = rng.choice(len(others), size=min(transfer_steps, len(others)), replace=False)
        train = others.iloc[np.sort(pick)]
        mine = steps[steps["robot"] == robot]
        result = evaluate(make_predictors(train, gaits[robot], names, dims), mine)
        data = f"{robot} (trained on {len(train)} steps of the other robot)"
        rows.append(row(data, "transfer", result, mine, robot, len(train)))
    return rows


def _common_gait(gaits: dict[str, GaitConfig], robots: list[str]) -> GaitConfig:
    configs = {gaits[r] for r in robots}
    if len(configs) != 1:
        raise StepcastError("pooling robots needs one gait configuration; these robots differ")
    return configs.pop()


def residual_correlations(
    steps: pd.DataFrame, gait: GaitConfig, held_out: bool = False, k: int = FOLDS
) -> dict[str, dict[str, float]]:
    """Paper Table 1: Pearson r between the linear model's residuals (per axis) and the stepping
    leg's roll, pitch and yaw at the exchange (mirrored to left steps). The model is fitted on all
    the steps, or with ``held_out`` each step's residual comes from the model fitted on the other
    k - 1 contiguous time blocks (what the model would miss on new data)."""
    g, leg, q, _ = step_arrays(steps)
    X = leg_angle_features(g, leg, gait)
    if held_out:
        predicted = np.empty_like(q)
        for test in folds(steps, k, "blocks", np.random.default_rng(0)):  # blocks draw nothing
            train = np.setdiff1d(np.arange(len(steps)), test)
            fold = LearnedPredictor(gait).fit(g[train], leg[train], q[train])
            predicted[test] = fold.model.predict(X[test])
    else:
        predicted = LearnedPredictor(gait).fit(g, leg, q).model.predict(X)
    residual = unmirror(q, leg) - predicted
    residual[:, 2] = wrap_angle(residual[:, 2])
    return {
        axis: {
            angle: float(np.corrcoef(residual[:, a], X[:, i])[0, 1])
            for i, angle in enumerate(("roll", "pitch", "yaw"))
        }
        for a, axis in enumerate(AXES)
    }


def _design(
    steps: pd.DataFrame, gait: GaitConfig, previous: bool
) -> tuple[NDArray, NDArray, NDArray]:
    g, leg, q, _ = step_arrays(steps)
    X = leg_angle_features(g, leg, gait)[:, :3]
    if previous:  # the command of the step before, as the stepping leg sees it
        ordered = steps[["robot", "session"]].astype(str).agg("/".join, axis=1).to_numpy()
        prev = np.vstack([g[:1], g[:-1]])
        same = np.concatenate([[False], ordered[1:] == ordered[:-1]])
        prev[~same] = g[~same]
        X = np.column_stack([X, mirror_command(g - prev, leg)])
    return X, unmirror(q, leg), leg


def model_comparison(
    steps: pd.DataFrame, gait: GaitConfig, rng: np.random.Generator, k: int = 4
) -> dict[str, dict[str, float]]:
    """The paper's linear model against richer ones: each axis from all three leg angles, linear
    and non-linear (gradient boosting, paper eq. 15), and the paper's line plus the change of
    command since the previous step. Same folds (contiguous blocks of time), same error measure."""
    from sklearn.ensemble import HistGradientBoostingRegressor
    from sklearn.linear_model import LinearRegression

    steps = steps.sort_values(["robot", "session", "time"], kind="stable").reset_index(drop=True)
    _, _, q_all, p_all = step_arrays(steps)
    designs = {
        "linear (3 leg angles)": _design(steps, gait, False),
        "non-linear (3 leg angles)": _design(steps, gait, False),
        "linear + previous command": _design(steps, gait, True),
    }
    preds = {name: np.empty_like(q_all) for name in ("linear (paper)", *designs)}
    for test_index in folds(steps, k, "blocks", rng):
        mask = np.zeros(len(steps), dtype=bool)
        mask[test_index] = True
        g, leg, q, _ = step_arrays(steps[~mask])
        g_test, leg_test, _, _ = step_arrays(steps[mask])
        preds["linear (paper)"][mask] = (
            LearnedPredictor(gait).fit(g, leg, q).predict(g_test, leg_test)
        )
        for name, (X, y, legs) in designs.items():
            out = np.empty((mask.sum(), 3))
            for axis in range(3):
                if name.startswith("non-linear"):
                    reg = HistGradientBoostingRegressor(max_iter=200, random_state=0)
                else:
                    reg = LinearRegression()
                columns = (
                    list(range(X.shape[1]))
                    if not name.startswith("linear +")
                    else [AXIS_ANGLE[AXES[axis]], 3, 4, 5]
                )
                reg.fit(X[~mask][:, columns], y[~mask, axis])
                out[:, axis] = reg.predict(X[mask][:, columns])
            preds[name][mask] = unmirror(out, legs[mask])
    blocks = time_blocks(steps)
    errors = {name: footstep_errors(step_transform(q), p_all) for name, q in preds.items()}
    out = {name: summary(e, blocks) for name, e in errors.items()}
    for name in designs:  # paired with the paper's lines on the same steps [cm]
        d = difference_interval(errors[name][0], errors["linear (paper)"][0], blocks)
        out[name]["vs linear (paper)_cm"] = [100 * v for v in d]
    return out


def learning_curve(
    steps: pd.DataFrame,
    gait: GaitConfig,
    sizes: list[int],
    rng: np.random.Generator,
    repeats: int = 5,
) -> dict[int, dict[str, float]]:
    """Learned error on a held-out last quarter (in time) against the size of a random training set."""
    steps = steps.sort_values(["robot", "session", "time"], kind="stable").reset_index(drop=True)
    test = np.zeros(len(steps), dtype=bool)
    for _, index in steps.groupby(["robot", "session"]).groups.items():
        index = np.asarray(index)
        test[index[int(0.75 * len(index)) :]] = True
    pool = np.flatnonzero(~test)
    out = {}
    for size in sizes:
        if size > len(pool):
            continue
        position = []
        for _ in range(10 * repeats):  # a small sample may lack, say, every turning step: redraw
            if len(position) == repeats:
                break
            train = steps.iloc[np.sort(rng.choice(pool, size=size, replace=False))]
            g, leg, q, _ = step_arrays(train)
            try:
                learned = LearnedPredictor(gait).fit(g, leg, q)
            except FitError:
                continue
            position.append(evaluate({"learned": learned}, steps[test])["learned"][0].mean())
        if not position:
            continue
        out[size] = {
            "position_mean_cm": float(100 * np.mean(position)),
            "position_std_cm": float(100 * np.std(position)),
        }
    return out


def fitted_lines(steps: pd.DataFrame, gait: GaitConfig) -> dict[str, dict[str, float]]:
    """The paper's three lines (eqs. 12-14) fitted on every step, per axis: slope (m/rad, or
    rad/rad for yaw), intercept, and R^2 of the line on the steps it was fitted on."""
    g, leg, q, _ = step_arrays(steps)
    learned = LearnedPredictor(gait).fit(g, leg, q)
    X, y = leg_angle_features(g, leg, gait), unmirror(q, leg)
    out = {}
    for a, axis in enumerate(AXES):
        x = X[:, AXIS_ANGLE[axis]]
        fit = learned.model.coef_[a] * x + learned.model.intercept_[a]
        residual = wrap_angle(y[:, a] - fit) if axis == "yaw" else y[:, a] - fit
        out[axis] = {
            "slope": float(learned.model.coef_[a]),
            "intercept": float(learned.model.intercept_[a]),
            "r2": float(1 - residual.var() / y[:, a].var()),
            "steps": len(steps),
        }
    return out


def error_against_step_size(
    sizes: NDArray[np.float64], errors: dict[str, Errors]
) -> dict[str, dict[str, object]]:
    """Per predictor, Spearman's rank correlation of its position error with the step size,
    with a Fisher-z 95 % interval (standard error 1.06 / sqrt(n - 3), Fieller et al. 1957)."""
    from scipy.stats import spearmanr

    out = {}
    for name, (position, _) in errors.items():
        rho = float(spearmanr(sizes, position).statistic)
        half = 1.96 * 1.06 / np.sqrt(max(len(sizes) - 3, 1))
        z = np.arctanh(np.clip(rho, -1 + 1e-15, 1 - 1e-15))
        out[name] = {
            "spearman": [rho, float(np.tanh(z - half)), float(np.tanh(z + half))],
            "steps": len(sizes),
        }
    return out


def step_sizes(
    steps: pd.DataFrame, gait: GaitConfig, dims: BodyPlan = NOMINAL
) -> NDArray[np.float64]:
    """Step size [m]: how far each footstep lands from where the halt pose would put it, |p - p_halt|."""
    g, leg, _, p = step_arrays(steps)
    halt = KinematicPredictor(gait, dims).footsteps(np.zeros_like(g), leg)
    return np.hypot(*(p[:, :2] - halt[:, :2]).T)


#: The models whose dead reckoning the report compares, each on the target it chains best.
DEAD_RECKONING_MODELS = (
    ("kinematic", "paper"),
    ("calibrated", "paper"),
    ("scaled", "footprint"),
    ("lines", "paper"),
    ("linear", "footprint"),
    ("hybrid", "footprint"),
)


def dead_reckoning(
    steps: pd.DataFrame, gaits: dict[str, GaitConfig], dims: BodyPlan = NOMINAL
) -> dict[str, dict[str, dict[str, dict[str, object]]]]:
    """Per robot, each model's drift over ``odometry.HORIZONS`` (and per command region) with
    time-block cross-validation (``odometry.cross_validated_drift``)."""
    return {
        robot: cross_validated_drift(
            steps[steps["robot"] == robot].reset_index(drop=True),
            gaits[robot],
            DEAD_RECKONING_MODELS,
            HORIZONS,
            dims=dims,
        )
        for robot in sorted(steps["robot"].unique())
    }


#: The models whose per-step residuals ``drift_limits`` examines, all on the footprint target.
LIMIT_MODELS = (("kinematic", "footprint"), ("calibrated", "footprint"), ("hybrid", "footprint"))
FLEXIBLE = "hybrid + boosted trees"  # on the command now and two steps before, leg, step interval


def drift_limits(
    steps: pd.DataFrame, gait: GaitConfig, dims: BodyPlan = NOMINAL
) -> dict[str, object]:
    """What limits dead reckoning with a predictor of the command: the per-step residuals of the
    footprint models (time-block cross-validated), their lag-1 correlation between consecutive
    steps, and the error of a stride (two consecutive steps, one of each leg), which is what
    chaining sums. ``FLEXIBLE`` (the hybrid plus gradient-boosted trees on its residual, from the
    command at the step and the two steps before, the leg and the interval since the previous
    step) tests whether any function of the command history explains the rest.

    Returns:
        ``{"steps_per_5s": median, "models": {name: {"position_mean_cm", "yaw_sd_deg",
        "yaw_lag1", "stride_yaw_sd_deg", "stride_position_sd_cm"}}}``.
    """
    from sklearn.ensemble import HistGradientBoostingRegressor

    steps = steps.sort_values(["session", "time"], kind="stable").reset_index(drop=True)
    y = target_values(steps, "footprint")
    predicted, fold = cross_validated_footsteps(steps, gait, LIMIT_MODELS, dims=dims)
    g, leg, _, _ = step_arrays(steps)
    t = steps["time"].to_numpy(dtype=float)
    session = steps["session"].astype(str).to_numpy()
    same = np.concatenate([[False], session[1:] == session[:-1]])  # row i - 1 is the step before
    before = [np.where(same[:, None], np.roll(g, 1, axis=0), 0.0)]
    before.append(np.where((same & np.roll(same, 1))[:, None], np.roll(g, 2, axis=0), 0.0))
    interval = np.where(same, np.concatenate([[0.0], np.diff(t)]), 0.0)
    X = np.column_stack([g, *before, leg, interval])
    base = predicted["hybrid/footprint"][0]
    flexible = base.copy()
    defined = np.isfinite(y).all(axis=1)
    for i in range(int(fold.max()) + 1):
        train, test = (fold != i) & defined, fold == i
        # the trees learn the hybrid's in-sample residual on the training blocks
        hybrid = TermPredictor("hybrid", "footprint", gait, dims)
        hybrid.fit(g[fold != i], leg[fold != i], y[fold != i])
        residual = y[train] - hybrid.footsteps(g[train], leg[train])
        residual[:, 2] = wrap_angle(residual[:, 2])
        for axis in range(3):
            reg = HistGradientBoostingRegressor(max_iter=200, random_state=0)
            reg.fit(X[train], residual[:, axis])
            flexible[test, axis] = base[test, axis] + reg.predict(X[test])
    out: dict[str, dict[str, float]] = {}
    for name, p in {**{n: p for n, (p, _) in predicted.items()}, FLEXIBLE: flexible}.items():
        e = p - y
        e[:, 2] = wrap_angle(e[:, 2])
        pair = same & defined & np.roll(defined, 1)  # step i and the step before it
        stride = e[pair] + e[np.flatnonzero(pair) - 1]
        a, b = e[pair, 2], e[np.flatnonzero(pair) - 1, 2]
        out[name] = {
            "position_mean_cm": float(100 * np.hypot(e[defined, 0], e[defined, 1]).mean()),
            "yaw_sd_deg": float(np.degrees(e[defined, 2].std())),
            "yaw_lag1": float(np.corrcoef(a, b)[0, 1]),
            "stride_yaw_sd_deg": float(np.degrees(stride[:, 2].std())),
            "stride_position_sd_cm": float(100 * np.hypot(*stride[:, :2].std(axis=0))),
        }
    per_5s = [
        int(((t > t0) & (t <= t0 + DRIFT_HORIZON) & (session == s0)).sum())
        for t0, s0 in zip(t[::25], session[::25], strict=True)
    ]
    return {"steps_per_5s": float(np.median(per_5s)), "models": out}


def paper_step_sizes(
    steps: pd.DataFrame, gait: GaitConfig, dims: BodyPlan = NOMINAL
) -> dict[str, float]:
    """Step size in the paper's sense, |p| from support to landing foot [cm], the zero step
    (the kinematic footstep at g = 0, the stance width) beside the paper's 12 cm, and the working
    space of a foot across [cm] (the larger 95 % range of its footsteps, forward or sideways)."""
    _, leg, _, p = step_arrays(steps)
    zero = KinematicPredictor(gait, dims).footsteps(np.zeros((1, 3)), np.array([0]))[0]
    extent = [  # per foot, the larger of its footsteps' 95 % ranges forward and sideways
        np.ptp(np.percentile(p[leg == side, :2], [2.5, 97.5], axis=0), axis=0).max()
        for side in np.unique(leg)
    ]
    return {
        "paper_sense_mean_cm": float(100 * np.hypot(p[:, 0], p[:, 1]).mean()),
        "working_space_cm": float(100 * np.mean(extent)),
        "zero_step_cm": float(100 * np.hypot(zero[0], zero[1])),
        "paper_zero_step_cm": 12.0,
        "paper_mean_cm": 14.4,
    }
