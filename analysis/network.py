"""Communication networks: graphs, Laplacians, schedules and persistency of excitation (Sec. 2.2.3).

Laplacians are (n, n) arrays; schedules are stacks ``L`` of shape (m, n, n) held for durations
``dt`` of shape (m,).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

Edge = tuple[int, int]


def laplacian(n: int, edges: Iterable[Edge]) -> NDArray[np.float64]:
    """Laplacian L = D - A of the undirected graph on vertices 0..n-1 with these edges."""
    L = np.zeros((n, n))
    for i, j in edges:
        if not (0 <= i < n and 0 <= j < n) or i == j:
            raise ValueError(f"edge ({i}, {j}) is not an edge between two of vertices 0..{n - 1}")
        if L[i, j] != 0.0:
            continue
        L[i, j] = L[j, i] = -1.0
        L[i, i] += 1.0
        L[j, j] += 1.0
    return L


def coordination_projection(
    n: int, rotation: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """A matrix Q in R^{(n-1) x n} with Q 1_n = 0 and Q Q^T = I (Eq. (2.14), Appendix B.2).

    The rows are the normalized Helmert contrasts; ``rotation`` (an orthogonal (n-1) x (n-1)
    matrix) gives another valid Q, so that results can be checked not to depend on the choice.
    """
    if n < 2:
        raise ValueError(f"a fleet needs n >= 2 vehicles for coordination, got n = {n}")
    Q = np.zeros((n - 1, n))
    for k in range(1, n):
        Q[k - 1, :k] = 1.0
        Q[k - 1, k] = -float(k)
        Q[k - 1] /= np.sqrt(k * (k + 1.0))
    if rotation is not None:
        Q = rotation @ Q
    return Q
