"""Uniform cubic B-splines: the optimal cueing's plan (docs/optimal.md, "The plan")."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def local_basis(per_segment: int, dt_s: float) -> list[np.ndarray]:
    """Uniform cubic B-spline inside one segment: the weights (per_segment, 4) of its four
    control points for the value and its first and second time derivatives at each sample."""
    s = np.arange(per_segment) / per_segment
    b = np.stack([(1 - s) ** 3, 3 * s ** 3 - 6 * s ** 2 + 4, -3 * s ** 3 + 3 * s ** 2 + 3 * s + 1, s ** 3], 1) / 6
    d1 = np.stack([-(1 - s) ** 2, 3 * s ** 2 - 4 * s, -3 * s ** 2 + 2 * s + 1, s ** 2], 1) / 2
    d2 = np.stack([1 - s, 3 * s - 2, 1 - 3 * s, s], 1)
    span = per_segment * dt_s
    return [m / span ** k for k, m in enumerate((b, d1, d2))]


def spline_basis(segments: int, per_segment: int, dt_s: float):
    """Uniform cubic B-spline: sample values, first and second time derivatives as sparse
    (segments·per_segment, segments + 3) matrices of the control points."""
    n = segments * per_segment
    rows = np.repeat(np.arange(n), 4)
    cols = (np.repeat(np.arange(segments), per_segment)[:, None] + np.arange(4)).reshape(-1)
    return [sp.csr_matrix((np.tile(m, (segments, 1)).reshape(-1), (rows, cols)), shape=(n, segments + 3))
            for m in local_basis(per_segment, dt_s)]

