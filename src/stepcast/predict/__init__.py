"""Footstep predictors F(g, leg) -> p, the next footstep in the support foot's frame (DESIGN 6).

- ``KinematicPredictor``: the gait chain at the support exchange on the nominal CAD skeleton.
- ``LearnedPredictor``: three 1-D lines of the leg angles (paper eqs. 12-14), a scikit-learn
  estimator (``LinearFootstepModel``) composed with the chain and T; ``fit_predictor`` fits it.
- ``CommandedPredictor``, ``ScaledCommandPredictor``: what RoboCup teams hand-tune.
"""

from stepcast.predict.base import Predictor, footstep_errors, leg_angle_features
from stepcast.predict.baselines import CommandedPredictor, ScaledCommandPredictor
from stepcast.predict.fit import FittedModel, fit_predictor
from stepcast.predict.kinematic import KinematicPredictor
from stepcast.predict.linear import LearnedPredictor, LinearFootstepModel
from stepcast.predict.model_file import load_model, save_model

__all__ = [
    "CommandedPredictor",
    "FittedModel",
    "KinematicPredictor",
    "LearnedPredictor",
    "LinearFootstepModel",
    "Predictor",
    "ScaledCommandPredictor",
    "fit_predictor",
    "footstep_errors",
    "leg_angle_features",
    "load_model",
    "save_model",
]
