"""Prediction with trunk-attitude feedback on (issue 13): every predictor, and the feedback terms.

Feedback moves where a foot lands for the same command: the gait corrects its leg and foot angles
from the trunk's measured tilt (``gait.feedback``). A predictor of the command alone cannot see
that; the steps of a session with feedback carry the corrections at the touch-down and their mean
over the step (``mocap.steps.FEEDBACK_STEP_COLUMNS``). Here:

- ``compare_predictors``: every model of the dead-reckoning comparison on its target, per-step
  error and drift, cross-validated on contiguous time blocks as everywhere in the report;
- ``feedback_inputs``: the hybrid model plus a linear term in the feedback inputs, all together
  and each alone, and the correlation of the hybrid model's residual with each input: which inputs
  matter.

The terms are mirrored with the step (a right step's roll corrections negated, as its lateral and
yaw), so that one coefficient serves both legs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from stepcast.errors import FitError
from stepcast.gait.control import GaitConfig
from stepcast.gait.cpg import RIGHT
from stepcast.intervals import difference_interval, mean_interval, time_blocks
from stepcast.mocap.steps import FEEDBACK_STEP_COLUMNS
from stepcast.predict.base import AXES, footstep_errors, unmirror
from stepcast.predict.models import TermPredictor, target_values
from stepcast.predict.odometry import cross_validated_drift, cross_validated_footsteps
from stepcast.predict.validation import folds, step_arrays
from stepcast.step_transform import step_transform

#: The models compared with feedback on: those of the dead-reckoning comparison.
COMPARED = (
    ("kinematic", "paper"),
    ("calibrated", "paper"),
    ("scaled", "footprint"),
    ("lines", "paper"),
    ("linear", "footprint"),
    ("hybrid", "paper"),
    ("hybrid", "footprint"),
)
DRIFT_HORIZON = 5.0  # [s]
FEEDBACK_MODEL = "hybrid + feedback"


def _truth(steps: pd.DataFrame, target: str) -> NDArray[np.float64]:
    """What a ``target``'s footsteps are measured against: p = T(q), or the footprint f."""
    y = target_values(steps, target)
    return step_transform(y) if target == "paper" else y


def _summary(
    position: NDArray[np.float64], yaw: NDArray[np.float64], blocks: NDArray[np.int64] | None = None
) -> dict[str, object]:
    """Mean errors [cm, deg] of the steps that have both; with ``blocks`` their 95 % intervals."""
    ok = np.isfinite(position) & np.isfinite(yaw)
    out: dict[str, object] = {
        "steps": int(ok.sum()),
        "position_mean_cm": float(100 * position[ok].mean()) if ok.any() else float("nan"),
        "yaw_mean_deg": float(np.degrees(yaw[ok].mean())) if ok.any() else float("nan"),
    }
    if blocks is not None:
        keep = np.where(ok, 1.0, np.nan)
        out["position_mean_ci_cm"] = [100 * v for v in mean_interval(position * keep, blocks)[1:]]
        out["yaw_mean_ci_deg"] = [
            float(np.degrees(v)) for v in mean_interval(yaw * keep, blocks)[1:]
        ]
    return out


#: per target, the learned models compared with the baselines of that target
_LEARNED = ("lines", "linear", "hybrid")


def compare_predictors(
    steps: pd.DataFrame, gait: GaitConfig, models: Sequence[tuple[str, str]] = COMPARED
) -> dict[str, dict[str, object]]:
    """Per ``"model/target"``: its per-step error against its own target and its drift after
    ``DRIFT_HORIZON`` of chained steps, both fitted on the other time blocks of the steps."""
    steps = steps.reset_index(drop=True)
    predicted, _ = cross_validated_footsteps(steps, gait, models)
    drift = cross_validated_drift(steps, gait, models, (DRIFT_HORIZON,))
    blocks = time_blocks(steps)
    out: dict[str, dict[str, object]] = {}
    errors = {}
    for name, (p, target) in predicted.items():
        errors[name] = position, yaw = footstep_errors(p, _truth(steps, target))
        out[name] = {
            "per_step": _summary(position, yaw, blocks),
            "drift_5s": {
                k: v for k, v in drift[name][f"{DRIFT_HORIZON:g}"].items() if k != "regions"
            },
        }
    for name, (_, target) in predicted.items():  # same steps, same target: paired [cm]
        if name.split("/")[0] not in _LEARNED:
            continue
        for base, (_, base_target) in predicted.items():
            if base_target == target and base.split("/")[0] not in _LEARNED:
                d = difference_interval(errors[name][0], errors[base][0], blocks)
                out[name]["per_step"][f"vs {base}_cm"] = [100 * v for v in d]
    return out


def feedback_features(steps: pd.DataFrame, names: Sequence[str]) -> NDArray[np.float64]:
    """The named feedback inputs of every step (n, k), mirrored to a left step [rad]."""
    missing = [n for n in names if n not in steps.columns]
    if missing:
        raise FitError(
            f"the steps have no feedback input(s) {', '.join(missing)}: they come from a gait log "
            "with trunk-attitude feedback (docs/gait.md)"
        )
    X = steps[list(names)].to_numpy(dtype=float)
    right = (step_arrays(steps)[1] == RIGHT)[:, None]
    roll = np.array(["roll" in n for n in names], dtype=bool)
    return np.where(right & roll, -X, X)


def _cross_validated(
    steps: pd.DataFrame, gait: GaitConfig, target: str, inputs: dict[str, tuple[str, ...]]
) -> dict[str, dict]:
    """Per entry of ``inputs`` (a name: feedback inputs), the cross-validated per-step error of
    the hybrid model of ``target`` plus, per axis, a linear term in those inputs, fitted by least
    squares on the hybrid model's residual (both mirrored to a left step). The folds are those of
    every model here; in each, the hybrid model is fitted once and shared by every entry."""
    g, leg, _, _ = step_arrays(steps)
    used = sorted({name for names in inputs.values() for name in names})
    features = dict(zip(used, feedback_features(steps, used).T, strict=True))
    predicted = {key: np.full((len(steps), 3), np.nan) for key in inputs}
    for test in folds(steps, 4, "blocks", np.random.default_rng(0)):
        train = np.setdiff1d(np.arange(len(steps)), test)
        # the training steps' own targets: a footprint whose previous step is held out is not one
        y = target_values(steps.iloc[train], target)
        base = TermPredictor("hybrid", target, gait).fit(g[train], leg[train], y)
        fitted = base.predict_target(g, leg)
        known = np.isfinite(y).all(axis=1)
        keep = train[known]
        residual = unmirror(y[known] - fitted[keep], leg[keep])
        for key, names in inputs.items():
            X = np.column_stack([features[n] for n in names] + [np.ones(len(steps))])
            coef = np.linalg.lstsq(X[keep], residual, rcond=None)[0]  # (k + 1, 3)
            p = fitted[test] + unmirror(X[test] @ coef, leg[test])
            predicted[key][test] = step_transform(p) if target == "paper" else p
    truth = _truth(steps, target)
    return {key: _summary(*footstep_errors(p, truth)) for key, p in predicted.items()}


def feedback_inputs(
    steps: pd.DataFrame, gait: GaitConfig, target: str = "footprint"
) -> dict[str, object]:
    """Which feedback inputs matter for the footsteps of ``target``.

    Returns:
        ``hybrid``: the hybrid model's cross-validated per-step error; ``with_all``: with every
        feedback input; ``alone``: per input, with that input only; ``correlation``: per input and
        axis, Pearson's r of the hybrid model's residual (fitted on all steps) with the input.
    """
    steps = steps.reset_index(drop=True)
    names = FEEDBACK_STEP_COLUMNS
    g, leg, _, _ = step_arrays(steps)
    y = target_values(steps, target)
    base = TermPredictor("hybrid", target, gait).fit(g, leg, y)
    keep = np.isfinite(y).all(axis=1)
    residual = unmirror(y[keep] - base.predict_target(g[keep], leg[keep]), leg[keep])
    X = feedback_features(steps, names)[keep]
    correlation = {
        name: {
            axis: float(np.corrcoef(X[:, j], residual[:, a])[0, 1])
            if np.ptp(X[:, j]) > 0
            else float("nan")
            for a, axis in enumerate(AXES)
        }
        for j, name in enumerate(names)
    }
    varied = [name for j, name in enumerate(names) if np.ptp(X[:, j]) > 0]  # gains not 0
    alone = {name: (name,) for name in varied}
    errors = _cross_validated(
        steps, gait, target, {"hybrid": (), "with_all": tuple(varied), **alone}
    )
    return {
        "target": target,
        "hybrid": errors["hybrid"],
        "with_all": errors["with_all"],
        "alone": {name: errors[name] for name in varied},
        "correlation": {name: correlation[name] for name in varied},
    }


__all__ = ["COMPARED", "compare_predictors", "feedback_inputs"]
