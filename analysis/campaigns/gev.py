"""Generalized extreme value fits of normalized convergence times, as in Table 6.1, with 95%
confidence intervals.

The fit is scipy's maximum-likelihood ``genextreme.fit`` (shape c = -xi). The intervals are
the Wald intervals of the observed information: the inverse Hessian of the negative
log-likelihood at the estimate (central differences) is the covariance of (c, mu, sigma), and
the delta method carries it to the mean and the variance (Coles, *An Introduction to
Statistical Modeling of Extreme Values*, 2001, Secs. 2.6.4 and 3.3.3). They hold where the
maximum-likelihood estimate is regular, xi > -1/2 (Smith 1985); elsewhere they are None.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.stats import genextreme

TABLE_6_1_KEYS = ("location", "scale", "shape", "mean", "variance")
"""The columns of Table 6.1: GEV location mu, scale sigma, shape xi, its mean and variance."""

Z95 = 1.959963984540054
"""The 97.5% quantile of the standard normal distribution."""


def _moments(theta: np.ndarray) -> np.ndarray:
    c, loc, scale = theta
    mean, var = genextreme.stats(c, loc, scale, moments="mv")
    return np.array([float(mean), float(var)])


def _hessian(f: Any, theta: np.ndarray) -> np.ndarray:
    """Central-difference Hessian of f at theta (steps 1e-4 relative, 1e-6 absolute)."""
    h = 1e-4 * np.maximum(np.abs(theta), 1e-2)
    n = len(theta)
    H = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            ei, ej = np.eye(n)[i] * h[i], np.eye(n)[j] * h[j]
            H[i, j] = H[j, i] = (
                f(theta + ei + ej) - f(theta + ei - ej) - f(theta - ei + ej) + f(theta - ei - ej)
            ) / (4.0 * h[i] * h[j])
    return H


def _jacobian(f: Any, theta: np.ndarray) -> np.ndarray:
    h = 1e-6 * np.maximum(np.abs(theta), 1e-2)
    cols = [(f(theta + e) - f(theta - e)) / (2.0 * e.max()) for e in np.diag(h)]
    return np.stack(cols, axis=-1)


def gev_fit(sample: ArrayLike) -> dict[str, Any]:
    """The GEV fit of ``sample`` in the columns of Table 6.1 (``TABLE_6_1_KEYS``), with
    ``ci95`` {column: [low, high] or None}, ``mle_regular`` (xi > -1/2) and the sample size."""
    x = np.asarray(sample, dtype=float)
    c, loc, scale = genextreme.fit(x)
    theta = np.array([c, loc, scale])
    values = dict(zip(("location", "scale"), (float(loc), float(scale)), strict=True))
    values["shape"] = float(-c)
    values["mean"], values["variance"] = (float(m) for m in _moments(theta))
    regular = -c > -0.5
    ci: dict[str, list[float] | None] = dict.fromkeys(TABLE_6_1_KEYS)
    if regular:
        H = _hessian(lambda th: genextreme.nnlf(th, x), theta)
        if np.all(np.isfinite(H)) and np.all(np.linalg.eigvalsh(H) > 0):
            cov = np.linalg.inv(H)
            se = dict(location=cov[1, 1], scale=cov[2, 2], shape=cov[0, 0])
            J = _jacobian(_moments, theta)  # d(mean, variance) / d(c, mu, sigma)
            se["mean"], se["variance"] = np.einsum("ij,jk,ik->i", J, cov, J)
            for key, var in se.items():
                v = values[key]
                if math.isfinite(v) and var >= 0 and math.isfinite(var):
                    half = Z95 * math.sqrt(var)
                    ci[key] = [v - half, v + half]
    return {**values, "ci95": ci, "mle_regular": bool(regular), "count": int(x.size)}
