"""Footstep predictors F(g, leg) -> p, the next footstep in the support foot's frame (DESIGN 6).

- ``KinematicPredictor``: the gait chain at the support exchange on the nominal CAD skeleton.
- ``LearnedPredictor``: three 1-D lines of the leg angles (paper eqs. 12-14), a scikit-learn
  estimator (``LinearFootstepModel``) composed with the chain and T; ``fit_predictor`` fits it.
- ``CommandedPredictor``, ``ScaledCommandPredictor``: what RoboCup teams hand-tune.
"""

from stepcast.lazy import exports

_EXPORTS = {
    "Predictor": "stepcast.predict.base",
    "footstep_errors": "stepcast.predict.base",
    "leg_angle_features": "stepcast.predict.base",
    "CommandedPredictor": "stepcast.predict.baselines",
    "ScaledCommandPredictor": "stepcast.predict.baselines",
    "FittedModel": "stepcast.predict.fit",
    "fit_predictor": "stepcast.predict.fit",
    "KinematicPredictor": "stepcast.predict.kinematic",
    "LearnedPredictor": "stepcast.predict.linear",
    "LinearFootstepModel": "stepcast.predict.linear",
    "load_model": "stepcast.predict.model_file",
    "save_model": "stepcast.predict.model_file",
}
__getattr__, __dir__ = exports(__name__, _EXPORTS)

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
