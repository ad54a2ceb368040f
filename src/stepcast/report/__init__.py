"""The paper's experiments, the planning evaluation, figures and the report of ``reproduce``."""

from stepcast.lazy import exports

_EXPORTS = dict.fromkeys(("ReproduceConfig", "Results", "reproduce"), "stepcast.report.reproduce")
__getattr__, __dir__ = exports(__name__, _EXPORTS)

__all__ = ["ReproduceConfig", "Results", "reproduce"]
