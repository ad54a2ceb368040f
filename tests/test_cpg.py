import numpy as np
import pytest

from stepcast.gait.cpg import (
    LEFT,
    RIGHT,
    advance_phase,
    leg_phases,
    shortening_wave,
    support_leg,
    swing_wave,
)
from stepcast.geometry import wrap_angle

EPS = 1e-9


@pytest.mark.parametrize("at", [0.0, np.pi, -np.pi])
def test_swing_wave_is_continuous(at):
    left, right = swing_wave(at - EPS), swing_wave(at + EPS)
    assert abs(left - right) < 1e-8


@pytest.mark.parametrize("at", [0.0, np.pi, -np.pi])
def test_shortening_wave_is_continuous(at):
    assert abs(shortening_wave(at - EPS) - shortening_wave(at + EPS)) < 1e-8


def test_swing_wave_shape():
    assert swing_wave(0.0) == pytest.approx(-1.0)  # swing starts behind
    assert swing_wave(np.pi / 2) == pytest.approx(0.0)
    assert swing_wave(-np.pi) == pytest.approx(1.0)  # support starts in front
    support = np.linspace(-np.pi, -1e-6, 50)
    assert np.all(np.diff(swing_wave(support)) < 0)  # linear back during support
    np.testing.assert_allclose(np.diff(swing_wave(support), 2), 0.0, atol=1e-12)
    swing = np.linspace(0.0, np.pi - 1e-6, 50)
    assert np.all(np.diff(swing_wave(swing)) > 0)  # forward during swing
    assert np.all(np.abs(swing_wave(np.linspace(-np.pi, np.pi, 1001))) <= 1.0)


def test_phase_wraps_and_advances():
    assert wrap_angle(np.pi) == pytest.approx(-np.pi)
    assert wrap_angle(-np.pi) == pytest.approx(-np.pi)
    # one step per 1/f seconds is pi of phase
    assert advance_phase(0.0, step_frequency=2.0, dt=0.5) == pytest.approx(-np.pi)
    np.testing.assert_allclose(leg_phases(0.3), [wrap_angle(0.3 + np.pi), 0.3])


def test_support_passes_right_to_left_at_zero():
    assert support_leg(-EPS) == RIGHT and support_leg(EPS) == LEFT
    assert support_leg(np.pi - EPS) == LEFT and support_leg(-np.pi + EPS) == RIGHT
    # the swing leg's own phase is in [0, pi)
    phi = np.linspace(-np.pi, np.pi - 1e-6, 999)
    swing = 1 - support_leg(phi)
    own = leg_phases(phi)[np.arange(999), swing]
    assert np.all((own >= 0) & (own < np.pi))
