"""Test doubles for isolating geometry from the arm: a capability map that reaches
everywhere (or nowhere beyond a plane) with a constant capability index."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def fibonacci_directions(n: int = 200) -> np.ndarray:
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = math.pi * (1 + 5**0.5) * i
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], axis=1)


@dataclass
class _Result:
    reachable: np.ndarray
    reachability_index: np.ndarray
    capability_index: np.ndarray


class UniformMap:
    """Every direction reachable at robot-frame x below ``max_x``; capability constant."""

    def __init__(self, capability: float = 0.8, max_x: float = np.inf) -> None:
        self.directions = fibonacci_directions()
        self.capability = capability
        self.max_x = max_x
        self.hash = f"uniform-{capability}-{max_x}"

    def contains(self, positions: np.ndarray) -> np.ndarray:
        return np.ones(len(np.atleast_2d(positions)), bool)

    def reachable_directions(self, positions: np.ndarray) -> np.ndarray:
        ok = np.atleast_2d(positions)[:, 0] < self.max_x
        return np.repeat(ok[:, None], len(self.directions), axis=1)

    def query(self, positions: np.ndarray, approaches: np.ndarray) -> _Result:
        ok = np.atleast_2d(positions)[:, 0] < self.max_x
        return _Result(ok, ok.astype(float), np.where(ok, self.capability, 0.0))
