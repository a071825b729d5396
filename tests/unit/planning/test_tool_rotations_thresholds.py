"""One TCP orientation and the batched ones agree at the bounds of the fallback for a
hint along the approach: a hint's part across the approach of exactly 1e-9 m (kept),
and an approach whose y component is exactly 0.9 (not yet "along y")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from service.planning.poses import tool_rotation, tool_rotations

C = math.sqrt(1.0 - 0.9 * 0.9)  # (0, ±0.9, C) has y exactly ±0.9 after normalising


@pytest.mark.parametrize("approach, hint", [
    ((0.0, 0.9, C), (0.0, -1.8, -2.0 * C)),  # a hint along the approach
    ((0.0, -0.9, C), (0.0, -0.9, C)),
    ((0.0, 0.0, -1.0), (0.0, 1e-9, 5.0)),  # 1e-9 across the approach: the hint still counts
    ((0.0, 0.0, -1.0), (0.0, -1e-9, -5.0)),
])
def test_one_rotation_is_the_batched_one_at_the_bounds_of_the_fallback(approach, hint):
    z, h = np.array(approach), np.array(hint)
    one = tool_rotation(z, h)
    batched = tool_rotations(z[None], h[None])[0]
    assert np.allclose(one, batched, atol=1e-12)
    assert np.allclose(one.T @ one, np.eye(3), atol=1e-12) and np.linalg.det(one) == pytest.approx(1.0)
    assert np.allclose(one[:, 2], z / np.linalg.norm(z))


def test_a_hint_one_nanometre_across_the_approach_sets_the_hands_x():
    R = tool_rotation(np.array([0.0, 0.0, -1.0]), np.array([0.0, 1e-9, 5.0]))
    assert np.allclose(R[:, 0], [0.0, 1.0, 0.0])
    R = tool_rotations(np.array([[0.0, 0.0, -1.0]]), np.array([[0.0, 1e-9, 5.0]]))[0]
    assert np.allclose(R[:, 0], [0.0, 1.0, 0.0])
