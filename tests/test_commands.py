"""Random command schedules for walking sessions."""

import itertools

import numpy as np
import pytest

from stepcast.errors import InvalidConfigError
from stepcast.sim.commands import SEGMENT_KINDS, CommandSchedule, random_commands

DT = 0.01


def test_commands_explore_every_kind_within_limits():
    schedule = CommandSchedule()
    commands, segments = random_commands(300.0, DT, np.random.default_rng(5), schedule)
    assert commands.shape == (30000, 3) and np.abs(commands).max() <= 1.0
    assert {kind for _, kind in segments} == set(SEGMENT_KINDS)
    starts = np.array([t for t, _ in segments] + [300.0])
    lengths = np.diff(starts)
    assert lengths[:-1].min() >= schedule.hold_min - DT and lengths.max() <= schedule.hold_max + DT
    for (t, kind), (t_next, _) in itertools.pairwise(segments):
        g = commands[round(t / DT)]
        assert np.all(commands[round(t / DT) : round(t_next / DT)] == g)  # held
        nonzero = np.count_nonzero(g)
        if kind == "stand":
            assert nonzero == 0
        elif kind in ("sagittal", "lateral", "turn"):
            assert nonzero == 1 and g[("sagittal", "lateral", "turn").index(kind)] != 0
        elif kind == "diagonal":
            assert nonzero == 2


def test_reversal_negates_the_previous_command():
    commands, segments = random_commands(600.0, DT, np.random.default_rng(6))
    for (t0, _), (t1, kind) in itertools.pairwise(segments):
        before = commands[round(t0 / DT)]
        if kind == "reversal" and before.any():
            np.testing.assert_array_equal(commands[round(t1 / DT)], -before)


def test_same_seed_same_commands_and_bad_schedules():
    a, _ = random_commands(60.0, DT, np.random.default_rng(1))
    b, _ = random_commands(60.0, DT, np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)
    with pytest.raises(InvalidConfigError, match="hold_min <= hold_max"):
        CommandSchedule(hold_min=3.0, hold_max=2.0)
    with pytest.raises(InvalidConfigError, match="non-negative values"):
        CommandSchedule(weights=(1.0,) * 6)
