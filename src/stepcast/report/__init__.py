"""The paper's experiments, the planning evaluation, figures and the report of ``reproduce``."""

from stepcast.report.reproduce import ReproduceConfig, Results, reproduce

__all__ = ["ReproduceConfig", "Results", "reproduce"]
