"""Predictors against measured footsteps: the steps table as arrays, folds, cross-validation.

Every error is measured in the support foot's frame against p = T(q) of the measured footstep,
position as the Euclidean distance [m] and yaw as the absolute angle [rad]. Randomness comes from
one ``np.random.Generator`` passed in, so a seed gives the same numbers on the same machine.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from stepcast.errors import FitError, RecordingError
from stepcast.gait.control import COMMAND_FIELDS, GaitConfig
from stepcast.intervals import difference_interval, mean_interval
from stepcast.predict.base import Predictor, footstep_errors, leg_indices
from stepcast.predict.baselines import CommandedPredictor, ScaledCommandPredictor
from stepcast.predict.kinematic import KinematicPredictor
from stepcast.predict.linear import LearnedPredictor
from stepcast.predict.models import TermPredictor
from stepcast.robot.dimensions import NOMINAL
from stepcast.robot.kinematics import BodyPlan
from stepcast.step_transform import step_transform

Q_COLUMNS = ("q_sagittal", "q_lateral", "q_yaw")
REQUIRED_COLUMNS = ("robot", "session", "time", "leg", *COMMAND_FIELDS, *Q_COLUMNS)
PREDICTORS = ("kinematic", "commanded", "scaled command", "learned")
#: The paper table's rows again, with the calibrated kinematic baseline and the richer models.
BASELINE_PREDICTORS = (
    "kinematic",
    "calibrated kinematic",
    "learned",
    "linear (3 leg angles)",
    "hybrid",
)
FOLDS = 4  # the paper's k
#: The learned models each table row compares with a baseline, and those baselines.
LEARNED = ("learned", "linear (3 leg angles)", "hybrid")
BASELINES = ("kinematic", "calibrated kinematic")

Errors = tuple[NDArray[np.float64], NDArray[np.float64]]  # position [m], yaw [rad] per step


def usable_steps(steps: pd.DataFrame) -> pd.DataFrame:
    """Steps fit for learning: complete, paired with a valid gait log, commands in [-1, 1]."""
    missing = [c for c in REQUIRED_COLUMNS if c not in steps.columns]
    if missing:
        raise RecordingError(
            f"the steps table lacks column(s) {', '.join(missing)}; it needs {', '.join(REQUIRED_COLUMNS)} "
            "(made by 'stepcast steps' with a gait log)"
        )
    try:
        values = steps[[*COMMAND_FIELDS, *Q_COLUMNS]].to_numpy(dtype=float)
    except (TypeError, ValueError):
        raise RecordingError(
            f"the steps table's {', '.join((*COMMAND_FIELDS, *Q_COLUMNS))} columns must be numbers"
        ) from None
    if np.isinf(values).any():
        raise RecordingError(
            f"{int(np.isinf(values).any(axis=1).sum())} steps of the table hold infinite commands "
            "or footsteps: the table is corrupt"
        )
    ok = np.isfinite(values).all(axis=1)  # NaN: not paired with a gait log, or not measured
    outside = ok & (np.abs(values[:, :3]) > 1.0 + 1e-9).any(axis=1)
    if outside.any():
        raise RecordingError(
            f"{outside.sum()} steps of the table have commands outside [-1, 1] (e.g. "
            f"{values[outside][0, :3].tolist()}): the table is corrupt"
        )
    if "gait_valid" in steps.columns:
        ok &= steps["gait_valid"].to_numpy(dtype=bool)
    return steps[ok].reset_index(drop=True)


def step_arrays(steps: pd.DataFrame) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """(g (n, 3), leg (n,), q (n, 3), p = T(q) (n, 3)) of a steps table."""
    g = np.clip(steps[list(COMMAND_FIELDS)].to_numpy(dtype=float), -1.0, 1.0)
    leg = leg_indices(steps["leg"].to_numpy())
    q = steps[list(Q_COLUMNS)].to_numpy(dtype=float)
    return g, leg, q, step_transform(q)


def make_predictors(
    train: pd.DataFrame,
    gait: GaitConfig,
    names: Sequence[str] = PREDICTORS,
    dims: BodyPlan = NOMINAL,
) -> dict[str, Predictor]:
    """The named predictors, those that learn fitted on ``train``; ``dims`` is the nominal body
    the kinematic ones know."""
    g, leg, q, _ = step_arrays(train)
    makers = {
        "kinematic": lambda: KinematicPredictor(gait, dims),
        "commanded": lambda: CommandedPredictor(gait),
        "scaled command": lambda: ScaledCommandPredictor().fit(g, leg, q),
        "learned": lambda: LearnedPredictor(gait).fit(g, leg, q),
        # the family of ``models``, on the paper's target, for the tables with baselines
        "calibrated kinematic": lambda: TermPredictor("calibrated", "paper", gait, dims).fit(
            g, leg, q
        ),
        "linear (3 leg angles)": lambda: TermPredictor("linear", "paper", gait, dims).fit(
            g, leg, q
        ),
        "hybrid": lambda: TermPredictor("hybrid", "paper", gait, dims).fit(g, leg, q),
    }
    return {name: makers[name]() for name in names}


def evaluate(predictors: dict[str, Predictor], test: pd.DataFrame) -> dict[str, Errors]:
    """Per-step errors of each predictor on ``test``."""
    g, leg, _, p = step_arrays(test)
    return {name: footstep_errors(pr.footsteps(g, leg), p) for name, pr in predictors.items()}


def folds(
    steps: pd.DataFrame, k: int, scheme: str, rng: np.random.Generator
) -> list[NDArray[np.int64]]:
    """Test positions (rows, whatever the table's index) of k folds: ``random`` (the paper's), or
    ``blocks``: the k-th quarter (for k = 4) of every session's time, so that neighbouring steps
    stay in one fold."""
    n = len(steps)
    if n < 2 * k:
        raise FitError(f"{n} steps are too few for {k}-fold cross-validation; need {2 * k}")
    if scheme == "random":
        return np.array_split(rng.permutation(n), k)
    if scheme == "blocks":
        fold = np.empty(n, dtype=np.int64)
        t = steps["time"].to_numpy(dtype=float)
        for index in steps.groupby(["robot", "session"], sort=True).indices.values():
            index = index[np.argsort(t[index], kind="stable")]  # positions, in time order
            fold[index] = np.arange(len(index)) * k // len(index)
        return [np.flatnonzero(fold == i) for i in range(k)]
    raise ValueError(f"fold scheme {scheme!r}; valid: random, blocks")


def cross_validate(
    steps: pd.DataFrame,
    gait: GaitConfig,
    k: int,
    scheme: str,
    rng: np.random.Generator,
    names: Sequence[str] = PREDICTORS,
    dims: BodyPlan = NOMINAL,
) -> dict[str, Errors]:
    """Out-of-fold errors of the named predictors, one per step of ``steps`` ordered by robot,
    session and time (so that ``blocks`` are spans of time, and the rows of
    ``steps.sort_values(["robot", "session", "time"], kind="stable")``)."""
    steps = steps.sort_values(["robot", "session", "time"], kind="stable").reset_index(drop=True)
    out = {name: (np.empty(len(steps)), np.empty(len(steps))) for name in names}
    for test_index in folds(steps, k, scheme, rng):
        mask = np.zeros(len(steps), dtype=bool)
        mask[test_index] = True
        result = evaluate(make_predictors(steps[~mask], gait, names, dims), steps[mask])
        for name, (position, yaw) in result.items():
            out[name][0][mask], out[name][1][mask] = position, yaw
    return out


def summary(err: Errors, blocks: NDArray[np.int64] | None = None) -> dict[str, object]:
    """Mean and standard deviation of position [cm] and yaw [deg] errors; with ``blocks`` (each
    step's span of time, ``intervals.time_blocks``) the means' 95 % intervals too."""
    position, yaw = err
    out: dict[str, object] = {
        "position_mean_cm": float(100 * position.mean()),
        "position_std_cm": float(100 * position.std()),
        "yaw_mean_deg": float(np.degrees(yaw.mean())),
        "yaw_std_deg": float(np.degrees(yaw.std())),
        "steps": len(position),
    }
    if blocks is not None:
        out["position_mean_ci_cm"] = [100 * v for v in mean_interval(position, blocks)[1:]]
        out["yaw_mean_ci_deg"] = [float(np.degrees(v)) for v in mean_interval(yaw, blocks)[1:]]
    return out


def compare_errors(
    errors: dict[str, Errors], blocks: NDArray[np.int64]
) -> dict[str, dict[str, object]]:
    """Every learned model of ``errors`` against every baseline in it, on the same steps: the
    mean difference (learned - baseline; negative: the learned model is better) of position [cm]
    and yaw [deg] with its paired block-bootstrap 95 % interval (``intervals``)."""
    out: dict[str, dict[str, object]] = {}
    for a in (n for n in LEARNED if n in errors):
        for b in (n for n in BASELINES if n in errors):
            position = difference_interval(errors[a][0], errors[b][0], blocks)
            yaw = difference_interval(errors[a][1], errors[b][1], blocks)
            out[f"{a} vs {b}"] = {
                "steps": len(errors[a][0]),
                "position_cm": [100 * v for v in position],
                "yaw_deg": [float(np.degrees(v)) for v in yaw],
            }
    return out
