"""Fitting the learned predictor to a robot's steps, with its provenance and cross-validated error."""

from __future__ import annotations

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
