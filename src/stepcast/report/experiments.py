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
from stepcast.geometry import dead_reckon, wrap_angle
from stepcast.predict.base import (
    AXES,
    AXIS_ANGLE,
    Predictor,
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
DRIFT_BREAK = 0.6  # [s]: a longer pause between steps ends a stretch of walking
DRIFT_START_EVERY = 5  # a drift window starts at every fifth step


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
    for scheme in ("random", "blocks"):
        result = cross_validate(steps, gait, k, scheme, rng, names, dims)
        rows.append(
            {"data": "full set", "folds": scheme, **{n: summary(e) for n, e in result.items()}}
        )
        for robot in robots:
            alone = steps[steps["robot"] == robot]
            result = cross_validate(alone, gaits[robot], k, scheme, rng, names, dims)
            rows.append(
                {"data": robot, "folds": scheme, **{n: summary(e) for n, e in result.items()}}
            )
    for robot in robots:
        others = steps[steps["robot"] != robot]
        if not len(others):
            continue
        pick = rng.choice(len(others), size=min(transfer_steps, len(others)), replace=False)
        train = others.iloc[np.sort(pick)]
        result = evaluate(
            make_predictors(train, gaits[robot], names, dims), steps[steps["robot"] == robot]
        )
        rows.append(
            {
                "data": f"{robot} (trained on {len(train)} steps of the other robot)",
                "folds": "transfer",
                **{n: summary(e) for n, e in result.items()},
            }
        )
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
    return {name: summary(footstep_errors(step_transform(q), p_all)) for name, q in preds.items()}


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


def step_sizes(
    steps: pd.DataFrame, gait: GaitConfig, dims: BodyPlan = NOMINAL
) -> NDArray[np.float64]:
    """Step size [m]: how far each footstep lands from where the halt pose would put it, |p - p_halt|."""
    g, leg, _, p = step_arrays(steps)
    halt = KinematicPredictor(gait, dims).footsteps(np.zeros_like(g), leg)
    return np.hypot(*(p[:, :2] - halt[:, :2]).T)


def drift(
    steps: pd.DataFrame, predictors: dict[str, Predictor], horizon: float = DRIFT_HORIZON
) -> dict[str, dict[str, float]]:
    """Dead reckoning: chain predicted footsteps over ``horizon`` seconds of walking and compare the
    end with the measured foot pose. Windows start at every fifth step of uninterrupted walking (no
    pause over ``DRIFT_BREAK`` between steps); errors in [cm] and [deg]."""
    out: dict[str, list[tuple[float, float]]] = {name: [] for name in predictors}
    for _, session in steps.groupby(["robot", "session"], sort=True):
        session = session.sort_values("time")
        t = session["time"].to_numpy()
        g, leg, _, _ = step_arrays(session)
        xy = session[["swing_foot_x", "swing_foot_y"]].to_numpy()
        yaw = session["swing_foot_yaw"].to_numpy()
        support_xy = session[["support_foot_x", "support_foot_y"]].to_numpy()
        support_yaw = session["support_foot_yaw"].to_numpy()
        predicted = {name: pr.footsteps(g, leg) for name, pr in predictors.items()}
        breaks = np.concatenate([[0], np.cumsum(np.diff(t) > DRIFT_BREAK)])
        for start in range(0, len(t), DRIFT_START_EVERY):
            end = np.searchsorted(t, t[start] + horizon)
            if end >= len(t) or breaks[end] != breaks[start]:
                continue
            for name, p in predicted.items():
                # start from the measured support foot of the first step, chain the footsteps
                pos, heading = dead_reckon(
                    support_xy[start], support_yaw[start], p[start : end + 1]
                )
                out[name].append(
                    (float(np.hypot(*(pos - xy[end]))), float(abs(wrap_angle(heading - yaw[end]))))
                )
    return {
        name: {
            "windows": len(v),
            "position_mean_cm": float(100 * np.mean([e[0] for e in v])) if v else float("nan"),
            "yaw_mean_deg": float(np.degrees(np.mean([e[1] for e in v]))) if v else float("nan"),
        }
        for name, v in out.items()
    }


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
    """Step size in the paper's sense, |p| from support to landing foot [cm], and the zero step
    (the kinematic footstep at g = 0, the stance width) beside the paper's 12 cm."""
    *_, p = step_arrays(steps)
    zero = KinematicPredictor(gait, dims).footsteps(np.zeros((1, 3)), np.array([0]))[0]
    return {
        "paper_sense_mean_cm": float(100 * np.hypot(p[:, 0], p[:, 1]).mean()),
        "zero_step_cm": float(100 * np.hypot(zero[0], zero[1])),
        "paper_zero_step_cm": 12.0,
        "paper_mean_cm": 14.4,
    }
