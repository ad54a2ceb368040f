"""Fitting the learned predictor to a robot's steps, with its provenance and cross-validated error."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from stepcast.errors import FitError
from stepcast.predict.linear import LearnedPredictor
from stepcast.predict.model_file import save_model
from stepcast.predict.validation import FOLDS, cross_validate, step_arrays, summary, usable_steps
from stepcast.robot.individuals import Individual


@dataclass(frozen=True)
class FittedModel:
    """A fitted learned predictor and where it came from (what the model file records)."""

    predictor: LearnedPredictor
    provenance: dict[str, object] = field(default_factory=dict)

    @property
    def steps(self) -> int:
        return int(self.provenance["steps"])  # type: ignore[call-overload]

    def save(self, path: Path) -> None:
        save_model(path, self.predictor, self.provenance)


def fit_predictor(
    steps: pd.DataFrame, individual: Individual, source: str | None = None
) -> FittedModel:
    """Fit the paper's lines to ``individual``'s steps (all the steps for a robot the table does
    not name), with its error by cross-validation over contiguous blocks of time.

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
