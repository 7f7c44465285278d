"""A dispersed flight against the certified bounds (analysis.report.flight_evidence): which
bounds a configuration left, and which configuration came closest to one, on hand-made
summaries whose margins are known."""

from __future__ import annotations

import math

import pytest

from analysis.report.flight_evidence import (
    DispersedFlights,
    Envelopes,
    bound_checks,
    closest,
    outside,
)

ENV = Envelopes("sharp", gamma_omega=0.5, gamma_v=2.0, domain_p_F=40.0,
                v_limits={"uav1": (15.0, 30.0), "uav2": (18.0, 25.0)})  # fmt: skip


def run(g_q=0.3, g_r=0.3, g_v=1.0, speed=(20.0, 24.0), p_F=10.0) -> dict:
    return {"gamma_q": {"all_t": g_q}, "gamma_r": {"all_t": g_r}, "gamma_v": {"all_t": g_v},
            "speed_range": speed, "max_p_F_after_transient": p_F}  # fmt: skip


def test_a_flight_inside_every_bound_has_its_margins():
    checks = bound_checks(run(), ENV)
    assert all(c.inside for c in checks) and outside(run(), ENV) == []
    assert [c.margin for c in checks] == pytest.approx([0.5 / math.hypot(0.3, 0.3), 2.0,
                                                         30.0 / 24.0, 4.0])  # fmt: skip
    # gamma_omega = hypot(0.3, 0.4) = 0.5 is not below 0.5: (3.8) is strict
    assert outside(run(g_r=0.4), ENV) == ["gamma_omega 0.5 >= 0.5 rad/s"]


@pytest.mark.parametrize(
    ("changed", "text"),
    [
        ({"g_q": 0.6}, "gamma_omega 0.671 >= 0.5 rad/s"),
        ({"g_v": 2.5}, "gamma_v 2.5 >= 2 m/s"),
        ({"speed": (14.0, 24.0)}, "speed 14-24 m/s outside [15, 30]"),
        ({"speed": (20.0, 31.0)}, "speed 20-31 m/s outside [15, 30]"),
        ({"p_F": 41.0}, "|p_F| 41 m > c c1 = 40 m"),
    ],
)
def test_each_bound_left_is_named(changed, text):
    assert outside(run(**changed), ENV) == [text]


def test_unmeasured_values_count_as_inside_and_an_unknown_bound_as_left():
    assert outside(run(g_v=None, p_F=None), ENV) == []
    unknown = Envelopes("thesis", 0.5, math.nan, 40.0, ENV.v_limits)
    assert outside(run(), unknown) == ["gamma_v 1 >= nan m/s"]


def test_the_closest_configuration_has_the_smallest_known_margin():
    per = [run(), run(speed=(15.5, 24.0)), run(p_F=30.0)]
    flights = DispersedFlights(3, 0, per, {}, ["uav1", "uav2"], [])
    assert closest(flights, ENV) == 1  # 15.5 / 15 = 1.03; the others: gamma_omega 1.18
    unknown = Envelopes("thesis", 0.5, math.nan, 40.0, ENV.v_limits)
    assert closest(flights, unknown) == 1  # the NaN margin of gamma_v is set aside
