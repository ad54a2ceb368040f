"""The model family and the two footstep targets (issue 11: dead reckoning).

Targets, what a model predicts for each step:

- ``paper``: q, the landing foot in the trunk frame at the support exchange; p = T(q) (paper
  eqs. 10-11). The reproduction's target.
- ``footprint``: f, the landing foot's pose in the frame of the pose where the other foot itself
  landed (footprint to footprint). Chaining f is dead reckoning: the support foot's pivot during
  stance is inside f, and never seen by q.

Every model is linear in named terms, per axis, on steps mirrored to a left step (right steps:
lateral and yaw negated), so that a robot's controller can evaluate it from the model file alone:

    y_a = sum_j coef_a[j] * term_j + intercept_a        (then unmirrored; p = T(y) for ``paper``)

with terms ``kinematic`` (the nominal skeleton's prediction on axis a, in the target's frame, with
coefficient 1), ``swing_roll``, ``swing_pitch``, ``swing_yaw`` (the stepping leg's angles at the
exchange [rad]) and ``g_sagittal``, ``g_lateral``, ``g_turn`` (the mirrored command).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from stepcast.errors import FitError
from stepcast.gait.control import GaitConfig, validate_command
from stepcast.geometry import relative_pose
from stepcast.predict.base import (
    AXES,
    AXIS_ANGLE,
    FOOTPRINT,
    PAPER,
    leg_angle_features,
    leg_indices,
    mirror_command,
    unmirror,
)
from stepcast.predict.kinematic import KinematicPredictor
from stepcast.robot.dimensions import NOMINAL
from stepcast.robot.kinematics import BodyPlan
from stepcast.step_transform import step_transform

TARGETS = (PAPER, FOOTPRINT)
#: A longer pause between two steps [s] leaves the footprint target of the second undefined.
FOOTPRINT_BREAK = 0.6
ANGLE_TERMS = ("swing_roll", "swing_pitch", "swing_yaw")
COMMAND_TERMS = ("g_sagittal", "g_lateral", "g_turn")


@dataclass(frozen=True)
class ModelSpec:
    """Which terms each axis uses; ``kinematic`` terms have the fixed coefficient 1."""

    name: str
    description: str
    kinematic: bool  # the nominal skeleton's prediction as the base
    terms: tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]  # per axis, fitted terms
    intercept: bool = True


MODELS: dict[str, ModelSpec] = {
    spec.name: spec
    for spec in (
        ModelSpec(
            "lines",
            "the paper's three lines: each axis from one leg angle (eqs. 12-14)",
            False,
            tuple((ANGLE_TERMS[AXIS_ANGLE[a]],) for a in AXES),  # type: ignore[arg-type]
        ),
        ModelSpec("linear", "each axis linear in all three leg angles", False, (ANGLE_TERMS,) * 3),
        ModelSpec(
            "hybrid",
            "the kinematic prediction plus a linear correction in the three leg angles",
            True,
            (ANGLE_TERMS,) * 3,
        ),
        ModelSpec("kinematic", "the nominal skeleton's kinematics", True, ((), (), ()), False),
        ModelSpec(
            "calibrated",
            "the kinematic prediction plus a constant offset per axis (a calibrated skeleton)",
            True,
            ((), (), ()),
        ),
        ModelSpec(
            "scaled",
            "the command read as a step, one scale factor per axis (what teams hand-tune)",
            False,
            (("g_sagittal",), ("g_lateral",), ("g_turn",)),
        ),
    )
}


def footprint_targets(steps: pd.DataFrame) -> NDArray[np.float64]:
    """The footprint target f of every step (n, 3): its landing foot pose in the frame of the
    previous step's landing foot; NaN where the previous step is missing, of the same leg, in
    another session, or more than ``FOOTPRINT_BREAK`` earlier. Rows in the table's own order."""
    out = np.full((len(steps), 3), np.nan)
    order = np.lexsort(
        (steps["time"].to_numpy(), steps["session"].astype(str), steps["robot"].astype(str))
    )
    s = steps.iloc[order]
    pose = s[["swing_foot_x", "swing_foot_y", "swing_foot_yaw"]].to_numpy(dtype=float)
    key = (s["robot"].astype(str) + "/" + s["session"].astype(str)).to_numpy()
    t, leg = s["time"].to_numpy(dtype=float), s["leg"].to_numpy()
    ok = np.zeros(len(s), dtype=bool)
    ok[1:] = (key[1:] == key[:-1]) & (leg[1:] != leg[:-1]) & (np.diff(t) <= FOOTPRINT_BREAK)
    f = np.full((len(s), 3), np.nan)
    f[1:] = relative_pose(pose[:-1, :2], pose[:-1, 2], pose[1:, :2], pose[1:, 2])
    f[~ok] = np.nan
    out[order] = f
    return out


def target_values(steps: pd.DataFrame, target: str) -> NDArray[np.float64]:
    """What a model for ``target`` learns from each step (n, 3), NaN where undefined."""
    if target == "paper":
        return steps[["q_sagittal", "q_lateral", "q_yaw"]].to_numpy(dtype=float)
    if target == "footprint":
        return footprint_targets(steps)
    raise FitError(f"unknown footstep target {target!r}; valid: {', '.join(TARGETS)}")


class TermPredictor:
    """A model of ``MODELS`` for one target, fitted by least squares (one regression per axis)."""

    def __init__(self, model: str, target: str, gait: GaitConfig, dims: BodyPlan = NOMINAL) -> None:
        if model not in MODELS:
            raise FitError(f"unknown model {model!r}; valid: {', '.join(MODELS)}")
        if target not in TARGETS:
            raise FitError(f"unknown footstep target {target!r}; valid: {', '.join(TARGETS)}")
        self.spec = MODELS[model]
        self.name = model
        self.target = target
        self.gait = gait
        self.dims = dims
        self.kinematic = KinematicPredictor(gait, dims)
        if not self.spec.terms[0] and not self.spec.intercept:  # nothing to fit
            self.coef_ = [np.zeros(0)] * 3
            self.intercept_ = np.zeros(3)
            self.residual_std_ = np.full(3, np.nan)

    def _terms(self, g: NDArray, leg: NDArray) -> tuple[dict[str, NDArray], NDArray]:
        """Named mirrored terms (n,) and the mirrored kinematic base (n, 3) in the target frame."""
        angles = leg_angle_features(g, leg, self.gait)
        m = mirror_command(g, leg)
        terms = {name: angles[:, i] for i, name in enumerate(ANGLE_TERMS)}
        terms.update({name: m[:, i] for i, name in enumerate(COMMAND_TERMS)})
        base = np.zeros((len(g), 3))
        if self.spec.kinematic:
            q = unmirror(self.kinematic.predict(g, leg), leg)  # mirrored (left-step) q
            base = q if self.target == "paper" else step_transform(q)
        return terms, base

    def fit(self, g: ArrayLike, leg: ArrayLike, y: ArrayLike) -> TermPredictor:
        g = validate_command(g).reshape(-1, 3)
        leg = leg_indices(leg).reshape(-1)
        y = np.asarray(y, dtype=float)
        keep = np.isfinite(y).all(axis=1)
        if keep.sum() < 3:
            raise FitError(f"{keep.sum()} steps with a {self.target} target; need at least 3")
        g, leg, y = g[keep], leg[keep], unmirror(y[keep], leg[keep])
        terms, base = self._terms(g, leg)
        self.coef_, intercepts, spread = [], [], []
        for axis in range(3):
            names = self.spec.terms[axis]
            X = np.column_stack([terms[n] for n in names] + [np.ones(len(g))])
            if not self.spec.intercept:
                X = X[:, :-1]
            residual = y[:, axis] - base[:, axis]
            if X.shape[1] == 0:
                self.coef_.append(np.zeros(0))
                intercepts.append(0.0)
                spread.append(float(np.std(residual)))
                continue
            if any(np.ptp(X[:, j]) < 1e-9 for j in range(len(names))):
                raise FitError(
                    f"the steps do not vary enough to fit {self.name} on the {AXES[axis]} axis; "
                    "the data need varied commands"
                )
            solution = np.linalg.lstsq(X, residual, rcond=None)[0]
            self.coef_.append(solution[: len(names)])
            intercepts.append(float(solution[len(names)]) if self.spec.intercept else 0.0)
            spread.append(float(np.std(residual - X @ solution, ddof=X.shape[1])))
        self.intercept_ = np.array(intercepts)
        self.residual_std_ = np.array(spread)
        return self

    def predict_target(self, g: ArrayLike, leg: ArrayLike) -> NDArray[np.float64]:
        """The target of each step (n, 3): q for ``paper``, f for ``footprint``."""
        g = validate_command(g).reshape(-1, 3)
        leg = leg_indices(leg).reshape(-1)
        terms, base = self._terms(g, leg)
        y = base.copy()
        for axis in range(3):
            for name, c in zip(self.spec.terms[axis], self.coef_[axis], strict=True):
                y[:, axis] += c * terms[name]
            y[:, axis] += self.intercept_[axis]
        return unmirror(y, leg)

    def predict(self, g: ArrayLike, leg: ArrayLike) -> NDArray[np.float64]:
        """q in the trunk frame (``paper`` target only)."""
        if self.target != "paper":
            raise FitError(f"a {self.target} model predicts no trunk-frame footstep q")
        return self.predict_target(g, leg)

    def footsteps(self, g: ArrayLike, leg: ArrayLike) -> NDArray[np.float64]:
        """p = T(q) for ``paper``; f (from the other foot's landing) for ``footprint``."""
        y = self.predict_target(g, leg)
        return step_transform(y) if self.target == "paper" else y

    def to_dict(self) -> dict[str, object]:
        """The fitted terms and coefficients, per axis, for the model file."""
        return {
            axis: {
                "kinematic": self.spec.kinematic,
                "terms": dict(
                    zip(self.spec.terms[i], (float(c) for c in self.coef_[i]), strict=True)
                ),
                "intercept": float(self.intercept_[i]),
                "residual_std": float(self.residual_std_[i]),
            }
            for i, axis in enumerate(AXES)
        }

    def set_coefficients(self, axes: dict[str, dict[str, object]]) -> TermPredictor:
        """The coefficients ``to_dict`` wrote (a model file's ``axes``); the terms must be the
        model's own, per axis."""
        coef, intercepts, spread = [], [], []
        for i, axis in enumerate(AXES):
            entry = axes[axis]
            terms = entry["terms"]
            if (
                sorted(terms) != sorted(self.spec.terms[i])
                or entry["kinematic"] != self.spec.kinematic
            ):
                raise FitError(
                    f"axes.{axis}: the {self.name} model has terms "
                    f"{', '.join(self.spec.terms[i]) or 'none'} (kinematic: {self.spec.kinematic})"
                )
            coef.append(np.array([float(terms[n]) for n in self.spec.terms[i]]))
            intercepts.append(float(entry["intercept"]))
            spread.append(float(entry["residual_std"]))
        self.coef_, self.intercept_, self.residual_std_ = (
            coef,
            np.array(intercepts),
            np.array(spread),
        )
        return self
