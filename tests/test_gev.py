"""GEV fits of Table 6.1 (analysis.campaigns.gev) against known distributions and a parametric
bootstrap."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import genextreme

from analysis.campaigns.gev import TABLE_6_1_KEYS, gev_fit

TRUE = {"location": 0.3925, "scale": 0.0583, "shape": 0.0152}  # the thesis's hybrid row


def _sample(n: int, seed: int) -> np.ndarray:
    return genextreme.rvs(-TRUE["shape"], loc=TRUE["location"], scale=TRUE["scale"], size=n,
                          random_state=np.random.default_rng(seed))  # fmt: skip


def test_the_intervals_cover_the_true_parameters_and_shrink_as_one_over_root_n():
    small, large = gev_fit(_sample(1000, 1)), gev_fit(_sample(16000, 2))
    mean, var = genextreme.stats(-TRUE["shape"], TRUE["location"], TRUE["scale"], moments="mv")
    truth = TRUE | {"mean": float(mean), "variance": float(var)}
    for fit in (small, large):
        assert fit["mle_regular"] and set(TABLE_6_1_KEYS) <= fit.keys()
        for key in TABLE_6_1_KEYS:
            lo, hi = fit["ci95"][key]
            assert lo < fit[key] < hi
            assert lo - 0.5 * (hi - lo) < truth[key] < hi + 0.5 * (hi - lo), key  # ~3 sigma
    for key in TABLE_6_1_KEYS:  # 16x the sample: a quarter of the width (+-20%)
        w_small = np.diff(small["ci95"][key])[0]
        w_large = np.diff(large["ci95"][key])[0]
        assert w_large / w_small == pytest.approx(0.25, rel=0.2), key


def test_the_wald_intervals_agree_with_a_parametric_bootstrap():
    x = _sample(500, 3)
    fit = gev_fit(x)
    rng = np.random.default_rng(4)
    c, loc, scale = -fit["shape"], fit["location"], fit["scale"]
    boot = []
    for _ in range(120):
        xb = genextreme.rvs(c, loc=loc, scale=scale, size=x.size, random_state=rng)
        cb, lb, sb = genextreme.fit(xb, c, loc=loc, scale=scale)
        mb, vb = genextreme.stats(cb, lb, sb, moments="mv")
        boot.append([lb, sb, -cb, mb, vb])
    q25, q75 = np.percentile(np.array(boot), [25, 75], axis=0)
    robust_sd = (q75 - q25) / 1.349
    for j, key in enumerate(TABLE_6_1_KEYS):  # measured: within 15%
        wald_sd = np.diff(fit["ci95"][key])[0] / (2 * 1.959963984540054)
        assert wald_sd == pytest.approx(robust_sd[j], rel=0.35), key


def test_an_irregular_fit_has_no_intervals():
    x = genextreme.rvs(
        0.8, loc=0.5, scale=0.1, size=600, random_state=np.random.default_rng(5)
    )  # xi = -0.8: short upper tail
    fit = gev_fit(x)
    assert not fit["mle_regular"] and fit["shape"] < -0.5
    assert all(v is None for v in fit["ci95"].values())
