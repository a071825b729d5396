"""TCP orientations from an approach and a hint, one at a time and batched."""

from __future__ import annotations

import numpy as np
import pytest

from service.planning.poses import tool_rotation, tool_rotations


def _approaches_and_hints(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    z = rng.normal(size=(200, 3))
    h = rng.normal(size=(200, 3))
    h[:20] = z[:20] * rng.uniform(-2.0, 2.0, size=(20, 1))  # hints along the approach
    z[20:25] = [0.0, 1.0, 0.0]  # along the bin's y, with hints along it too
    h[20:25] = [0.0, -3.0, 0.0]
    return z, h


@pytest.mark.parametrize("seed", range(3))
def test_one_rotation_is_the_batched_one(seed):
    z, h = _approaches_and_hints(seed)
    batched = tool_rotations(z, h)
    for i in range(len(z)):
        assert np.allclose(tool_rotation(z[i], h[i]), batched[i], atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_rotations_are_proper_with_z_along_the_approach_and_x_toward_the_hint(seed):
    z, h = _approaches_and_hints(seed)
    for i in range(len(z)):
        R = tool_rotation(z[i], h[i])
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        assert np.allclose(R[:, 2], z[i] / np.linalg.norm(z[i]))
        across = h[i] - (h[i] @ R[:, 2]) * R[:, 2]
        if np.linalg.norm(across) > 1e-6:
            assert R[:, 0] @ across == pytest.approx(np.linalg.norm(across))
        elif abs(R[1, 2]) < 0.9:  # a hint along the approach: x across the approach and the bin's y
            assert abs(R[1, 0]) < 1e-12
        else:
            assert abs(R[0, 0]) < 1e-12


def test_a_down_approach_with_the_hint_along_x_is_the_hand_over_the_bin():
    R = tool_rotation(np.array([0.0, 0.0, -2.0]), np.array([1.0, 0.0, 0.0]))
    assert np.allclose(R, [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
