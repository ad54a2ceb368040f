"""The physical system, simulated: MuJoCo robots, walking sessions, ground truth, virtual capture.

The only stage that imports MuJoCo. Everything it hands on is plain data (arrays, tables, files).
"""

from stepcast.sim.capture import CaptureConfig
from stepcast.sim.session import SessionSummary, session_steps, walk_session
from stepcast.sim.simulator import SessionRecord, SimulationConfig, simulate_session
from stepcast.sim.walker import Landing, Walker

__all__ = [
    "CaptureConfig",
    "Landing",
    "SessionRecord",
    "SessionSummary",
    "SimulationConfig",
    "Walker",
    "session_steps",
    "simulate_session",
    "walk_session",
]
