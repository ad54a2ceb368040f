"""Fitting the learned predictor to a robot's steps, with its provenance and cross-validated error."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from stepcast.errors import FitError
from stepcast.predict.base import footstep_errors
from stepcast.predict.linear import LearnedPredictor
from stepcast.predict.model_file import save_model, save_term_model
from stepcast.predict.models import TermPredictor, target_values
from stepcast.predict.validation import (
    FOLDS,
    cross_validate,
    folds,
    step_arrays,
    summary,
    usable_steps,
)
from stepcast.robot.individuals import Individual
from stepcast.step_transform import step_transform


@dataclass(frozen=True)
class FittedModel:
    """A fitted learned predictor and where it came from (what the model file records)."""

    predictor: LearnedPredictor | TermPredictor
    provenance: dict[str, object] = field(default_factory=dict)

    @property
    def steps(self) -> int:
        return int(self.provenance["steps"])  # type: ignore[call-overload]

    def describe(self) -> str:
        """One line: the model, its steps and its cross-validated error (the lines' equations)."""
        p, robot = self.predictor, self.provenance["robot"]
        if isinstance(p, TermPredictor):
            cv = self.provenance.get("cv_blocks", {})
            error = (
                f"; cross-validated {cv['position_mean_cm']:.2f} cm, {cv['yaw_mean_deg']:.2f} deg"
                if cv
                else ""
            )
            return f"fitted {p.name} ({p.target} target) on {self.steps} steps of {robot}{error}"
        m = p.model
        lines = ", ".join(
            f"{a} = {m.coef_[i]:.4g} x + {m.intercept_[i]:.4g} (sigma {m.residual_std_[i]:.3g})"
            for i, a in enumerate(("sagittal", "lateral", "yaw"))
        )
        return f"fitted on {self.steps} steps of {robot}: {lines}"

    def save(self, path: Path) -> None:
        if isinstance(self.predictor, TermPredictor):
            save_term_model(path, self.predictor, self.provenance)
        else:
            save_model(path, self.predictor, self.provenance)


def fit_predictor(
    steps: pd.DataFrame,
    individual: Individual,
    source: str | None = None,
    model: str = "lines",
    target: str = "paper",
) -> FittedModel:
    """Fit a model (the paper's lines by default; ``models.MODELS``) for a footstep target
    (``models.TARGETS``) to ``individual``'s steps (all the steps for a robot the table does not
    name), with its error by cross-validation over contiguous blocks of time.

    Raises:
        FitError: no usable steps, or too few or too uniform to fit.
        RecordingError: the table lacks a column the fit needs.
    """
    from stepcast import __version__

    steps = usable_steps(steps)
    if individual.name in set(steps["robot"].astype(str)):
        steps = steps[steps["robot"] == individual.name]
    if not len(steps):
        raise FitError("the steps table has no usable steps (complete, with a valid gait log)")
    g, leg, q, _ = step_arrays(steps)
    reach = 2.0 * individual.dimensions.leg_length
    too_long = np.hypot(q[:, 0], q[:, 1]) > reach
    if too_long.any():
        raise FitError(
            f"{too_long.sum()} footsteps of the table are longer than {individual.name}'s legs can "
            f"reach ({100 * reach:.0f} cm, twice the leg length): the table is corrupt or from "
            "another robot"
        )
    if (model, target) != ("lines", "paper"):
        return _fit_term_model(steps, individual, source, model, target)
    learned = LearnedPredictor(individual.gait).fit(g, leg, q)
    provenance: dict[str, object] = {
        "robot": individual.name,
        "steps": len(steps),
        "sessions": sorted(steps["session"].astype(str).unique()),
        "stepcast": __version__,
    }
    if source is not None:
        provenance["source"] = source
    if len(steps) >= 2 * FOLDS:  # blocks are deterministic: no randomness is drawn
        errors = cross_validate(
            steps, individual.gait, FOLDS, "blocks", np.random.default_rng(0), names=("learned",)
        )
        provenance["cv_blocks"] = summary(errors["learned"])
    return FittedModel(learned, provenance)


def _fit_term_model(
    steps: pd.DataFrame, individual: Individual, source: str | None, model: str, target: str
) -> FittedModel:
    """A model of the family, with its error on its own target by time-block cross-validation."""
    from stepcast import __version__

    g, leg, _, _ = step_arrays(steps)
    y = target_values(steps, target)
    defined = np.isfinite(y).all(axis=1)
    predictor = TermPredictor(model, target, individual.gait, individual.dimensions)
    predictor.fit(g, leg, y)  # the kinematic model fits nothing but its residual spread
    provenance: dict[str, object] = {
        "robot": individual.name,
        "steps": int(defined.sum()),
        "sessions": sorted(steps["session"].astype(str).unique()),
        "stepcast": __version__,
    }
    if source is not None:
        provenance["source"] = source
    if defined.sum() >= 2 * FOLDS:
        measured = step_transform(y) if target == "paper" else y
        predicted = np.full_like(y, np.nan)
        for test in folds(steps, FOLDS, "blocks", np.random.default_rng(0)):
            train = np.setdiff1d(np.arange(len(steps)), test)
            fold = TermPredictor(model, target, individual.gait, individual.dimensions)
            fold.fit(g[train], leg[train], y[train])
            predicted[test] = fold.footsteps(g[test], leg[test])
        ok = defined & np.isfinite(predicted).all(axis=1)
        provenance["cv_blocks"] = summary(footstep_errors(predicted[ok], measured[ok]))
    return FittedModel(predictor, provenance)


def fit_steps_file(
    path: Path,
    robot: str | None,
    load_robot: Callable[[str], Individual],
    model: str = "lines",
    target: str = "paper",
) -> FittedModel:
    """``fit_predictor`` on the steps table at ``path`` for ``robot`` (``load_robot`` of it), or
    for the table's only robot when None.

    Raises:
        StepcastError: the table names several robots and ``robot`` is None, or none of them is
            ``robot``; the table or the fit is bad (``fit_predictor``).
    """
    from stepcast.mocap.steps import read_table

    steps = usable_steps(read_table(path, "steps table"))
    robots = sorted(steps["robot"].astype(str).unique())
    if robot is None and len(robots) != 1:
        raise FitError(
            f"the steps come from {len(robots)} robots ({', '.join(robots) or 'none named'}); "
            "name the one whose configuration c the model is for with --robot"
        )
    individual = load_robot(robot or robots[0])
    named = [r for r in robots if r]
    if named and individual.name not in named and robot not in named:
        raise FitError(
            f"the steps table holds steps of {', '.join(named)}, none of {individual.name}: a "
            f"model for {individual.name} needs its own steps; valid --robot: {', '.join(named)}"
        )
    return fit_predictor(steps, individual, source=str(path), model=model, target=target)
