"""Row-wise vector helpers shared by the 3-D cell's modules."""

from __future__ import annotations

import numpy as np

__all__ = ["cross", "unit"]


def unit(x: np.ndarray) -> np.ndarray:
    """``x`` divided by its Euclidean norm along the last axis."""
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def cross(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (m, 3) arrays (faster than ``np.cross``)."""
    return np.column_stack(
        [
            x[:, 1] * y[:, 2] - x[:, 2] * y[:, 1],
            x[:, 2] * y[:, 0] - x[:, 0] * y[:, 2],
            x[:, 0] * y[:, 1] - x[:, 1] * y[:, 0],
        ]
    )
