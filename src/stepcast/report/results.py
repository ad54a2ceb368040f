"""What ``stepcast reproduce`` finds: its configuration and result types (rendered by
``report.document``, produced by ``report.reproduce``)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from stepcast.errors import InvalidConfigError
from stepcast.gait.control import GaitConfig
from stepcast.plan.footstep_model import FEEDBACK_COMMAND_LIMIT
from stepcast.predict.base import Predictor
from stepcast.predict.validation import Errors

#: The learned model the planners use, for the target they need (the closed loop steps from where
#: each foot landed): the best shipped model for dead reckoning (docs/predictors.md).
PLANNING_MODEL = ("hybrid", "footprint")
#: Fields of ``ReproduceConfig`` that ``metrics["config"]`` leaves out (``metrics["feedback"]``).
_FEEDBACK_CONFIG = ("feedback", "feedback_command_limit")
FEEDBACK_SUFFIX = "feedback"  # sessions and models with feedback: ``<robot>-feedback-...``


@dataclass(frozen=True)
class ReproduceConfig:
    minutes: float = 5.0  # simulated walking per robot [min]
    seed: int = 1
    robots: tuple[str, ...] = ("ariane", "conny")
    transfer_steps: int = 500
    learning_sizes: tuple[int, ...] = (20, 50, 100, 200, 500, 1000)
    planning_targets: int = 100  # random targets per robot for the footstep planner
    #: tennis balls per robot and method to step on (at the first targets' positions): ariane and
    #: conny (with feedback where the run has it) and the first imported robot
    ball_placements: int = 100
    #: kicks per robot and method (the same robots): a KidSize ball toward a goal, 0-3 obstacles
    kicks: int = 100
    #: also walk every robot with trunk-attitude feedback (the shipped gains) and report it beside
    #: the open loop; its settings are in ``metrics["feedback"]``, not in ``metrics["config"]``
    feedback: bool = True
    #: the planners' largest |g|_1 with feedback on (open loop: ``COMMAND_LIMIT``)
    feedback_command_limit: float = FEEDBACK_COMMAND_LIMIT
    #: robots nobody here designed, a second group with its own gait: the paper's experiments on
    #: them (transfer between them included) and the planners on the first; skipped, with one
    #: line, where their model file is not found (``sim.robots.find_op3``)
    imported: tuple[str, ...] = ("op3", "op3:worn")

    def __post_init__(self) -> None:
        if not 0 < self.feedback_command_limit <= 3:
            raise InvalidConfigError(
                f"feedback_command_limit={self.feedback_command_limit}; valid: more than 0, at most 3"
            )
        if not 0 < self.minutes <= 60:
            raise InvalidConfigError(f"minutes={self.minutes}; valid: more than 0, at most 60")
        if len(self.robots) < 1:
            raise InvalidConfigError("reproduce needs at least one robot")

    @classmethod
    def quick(cls, seed: int = 1) -> ReproduceConfig:
        return cls(
            minutes=0.6,
            seed=seed,
            transfer_steps=100,
            learning_sizes=(20, 50, 100),
            planning_targets=2,
            ball_placements=2,
            kicks=2,
        )


@dataclass(frozen=True)
class Experiments:
    """The paper's experiments on the usable steps of every robot."""

    table: list[dict[str, object]]  # rows of the paper's table (``experiments.paper_table``)
    correlations: dict[str, dict[str, float]]  # paper Table 1
    models: dict[str, dict[str, float]]  # the lines against richer models
    learning_curve: dict[int, dict[str, float]]
    step_size: dict[str, float]
    sizes: NDArray[np.float64]  # per step [m], for the figures
    errors: dict[str, Errors]  # per step, of predictors fitted on all the steps
    predictors: dict[str, Predictor]  # those predictors
    #: the paper table's rows with the calibrated kinematic baseline and the richer models
    baseline_table: list[dict[str, object]] = dataclasses.field(default_factory=list)
    #: paper Table 1 from residuals of models fitted on the other time blocks
    correlations_held_out: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict)
    #: per robot, model/target, horizon: cross-validated drift (``experiments.dead_reckoning``)
    dead_reckoning: dict[str, dict] = dataclasses.field(default_factory=dict)
    #: per robot: what limits the drift of the footprint models (``experiments.drift_limits``)
    drift_limits: dict[str, dict] = dataclasses.field(default_factory=dict)
    #: the paper's lines fitted on every step: slope, intercept, R^2 (``experiments.fitted_lines``)
    lines: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict)
    #: per predictor: rank correlation of its in-sample error with the step size
    error_vs_step_size: dict[str, dict] = dataclasses.field(default_factory=dict)

    def metrics(self) -> dict[str, object]:
        return {
            "table": self.table,
            "correlations": self.correlations,
            "models": self.models,
            "learning_curve": self.learning_curve,
            "step_size": self.step_size,
            "correlations_held_out": self.correlations_held_out,
            "baseline_table": self.baseline_table,
            "dead_reckoning": self.dead_reckoning,
            "drift_limits": self.drift_limits,
            "lines": self.lines,
            "error_vs_step_size": self.error_vs_step_size,
        }


@dataclass(frozen=True)
class Planning:
    summary: dict[str, dict[str, dict[str, object]]]  # ``planning.summarise_planning``
    rows: list[dict[str, object]]  # one per walk

    def metrics(self) -> dict[str, object]:
        """``metrics["planning"]``: the summary, and the methods compared on the same targets."""
        from stepcast.report.planning import compare_methods

        return {"summary": self.summary, "comparisons": compare_methods(self.rows)}


@dataclass(frozen=True)
class Feedback:
    """The robots walked with trunk-attitude feedback beside the open loop (``metrics["feedback"]``)."""

    metrics: dict[str, object]
    steps: pd.DataFrame  # the usable steps with feedback on
    planning: Planning  # the planners with feedback on


@dataclass(frozen=True)
class Results:
    """Everything one run of ``reproduce`` found; ``metrics`` is what ``metrics.json`` holds."""

    config: ReproduceConfig
    metrics: dict[str, object]
    steps: pd.DataFrame  # the usable steps
    gaits: dict[str, GaitConfig]
    experiments: Experiments
    planning: Planning
    times: dict[str, float]  # [s] per stage
    feedback: Feedback | None = None  # with ``config.feedback``
    imported: Imported | None = None  # with ``config.imported`` and their model found
    ball: Planning | None = None  # the walks onto a tennis ball, with ``config.ball_placements``
    #: every number of ``metrics``, a row each (``report.tables``): what the report renders
    table: pd.DataFrame = dataclasses.field(default_factory=pd.DataFrame)

    def planning_walks(self) -> dict[str, list[dict[str, object]]]:
        """Every planned walk, per robot and mode (``"ariane, open loop"``), for the figures."""
        runs = [(self.planning.rows, "open loop")]
        if self.imported is not None:
            runs.append((self.imported.planning.rows, "open loop"))
        if self.feedback is not None:
            runs.append((self.feedback.planning.rows, "feedback"))
        out: dict[str, list[dict[str, object]]] = {}
        for rows, mode in runs:
            for row in rows:
                out.setdefault(f"{row['robot']}, {mode}", []).append(row)
        return out

    def headline(self) -> str:
        """The paper's table in a few lines: kinematic against learned, random folds and
        transfer."""
        rows = [r for r in self.metrics["table"] if r["folds"] in ("random", "transfer")]
        return "\n".join(
            f"{r['data']:<50} kinematic {r['kinematic']['position_mean_cm']:5.2f} cm   "
            f"learned {r['learned']['position_mean_cm']:5.2f} cm"
            for r in rows
        )


@dataclass(frozen=True)
class Imported:
    """The robots nobody here designed, as their own group (``metrics["imported"]``)."""

    metrics: dict[str, object]
    steps: pd.DataFrame
    gaits: dict[str, GaitConfig]
    experiments: Experiments
    planning: Planning
