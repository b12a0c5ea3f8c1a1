"""Limit violations (docs/conventions.md) against a hand-built array."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mca_cli.analysis.violations import violations
from testdata import GEOMETRY


DT = 0.1
TIME = 10.0 + DT * np.arange(8)


def _hand_built():
    lengths = np.full((8, 6), 1.25)
    lengths[1, 0], lengths[2, 0] = 1.46, 1.47     # actuator 1: 2 samples above max, peak 0.02
    lengths[3, 2], lengths[5, 2] = 1.04, 1.00     # actuator 3: 2 samples below min, peak 0.05
    lengths[4, 5], lengths[6, 5] = 1.45, 1.05     # actuator 6: exactly at the limits: no violation
    lengths[2, 3] = 1.48                          # actuator 4: 1 sample (together with actuator 1)
    vel = np.zeros((8, 6))
    vel[1, 1], vel[2, 1] = 0.6, -0.7              # actuator 2: 2 samples, peak |v| − 0.5 = 0.2
    vel[7, 4] = -0.55                             # actuator 5: 1 sample, 0.05
    vel[3, 3] = 0.5                               # actuator 4: exactly at the limit
    vel[2, 2] = 0.45                              # within
    vel[1, 5] = 0.51                              # actuator 6: 1 sample (together with actuator 2)
    return lengths, vel


def test_length_violations_by_hand():
    lengths, vel = _hand_built()
    v = violations(TIME, lengths, vel, GEOMETRY, DT)["length"]
    per = v["per_actuator"]
    assert len(per) == 6
    assert [p["samples"] for p in per] == [2, 0, 2, 1, 0, 0]
    assert [p["duration_s"] for p in per] == pytest.approx([0.2, 0, 0.2, 0.1, 0, 0])
    assert per[0]["first_time_s"] == pytest.approx(10.1)
    assert per[2]["first_time_s"] == pytest.approx(10.3)
    assert per[3]["first_time_s"] == pytest.approx(10.2)
    assert per[3]["max_overshoot_m"] == pytest.approx(0.03, abs=1e-12)
    assert [p["first_time_s"] for p in (per[1], per[4], per[5])] == [None] * 3
    assert per[0]["max_overshoot_m"] == pytest.approx(0.02, abs=1e-12)
    assert per[2]["max_overshoot_m"] == pytest.approx(0.05, abs=1e-12)
    assert per[5]["max_overshoot_m"] == 0.0
    # in total: samples 1, 2, 3, 5 have some actuator out (a sample counts once: at sample 2
    # actuators 1 and 4 are both out)
    assert v["samples"] == 4
    assert v["duration_s"] == pytest.approx(0.4)
    assert v["first_time_s"] == pytest.approx(10.1)
    assert v["max_overshoot_m"] == pytest.approx(0.05, abs=1e-12)


def test_velocity_violations_by_hand():
    lengths, vel = _hand_built()
    v = violations(TIME, lengths, vel, GEOMETRY, DT)["velocity"]
    per = v["per_actuator"]
    assert [p["actuator"] for p in per] == [1, 2, 3, 4, 5, 6]
    assert [p["samples"] for p in per] == [0, 2, 0, 0, 1, 1]
    assert per[5]["max_overshoot_mps"] == pytest.approx(0.01, abs=1e-12)
    assert per[1]["first_time_s"] == pytest.approx(10.1)
    assert per[4]["first_time_s"] == pytest.approx(10.7)
    assert per[1]["max_overshoot_mps"] == pytest.approx(0.2, abs=1e-12)
    assert per[4]["max_overshoot_mps"] == pytest.approx(0.05, abs=1e-12)
    assert per[4]["duration_s"] == pytest.approx(0.1)
    # samples 1 (actuators 2 and 6), 2 and 7
    assert v["samples"] == 3
    assert v["duration_s"] == pytest.approx(0.3)
    assert v["first_time_s"] == pytest.approx(10.1)
    assert v["max_overshoot_mps"] == pytest.approx(0.2, abs=1e-12)


def test_no_violations_and_json_shape():
    lengths = np.full((5, 6), 1.3)
    vel = np.full((5, 6), -0.49)
    rep = violations(np.arange(5) * 0.01, lengths, vel, GEOMETRY, 0.01)
    json.dumps(rep)   # plain JSON types
    for kind, key in (("length", "max_overshoot_m"), ("velocity", "max_overshoot_mps")):
        v = rep[kind]
        assert v["samples"] == 0 and v["duration_s"] == 0.0 and v["first_time_s"] is None
        assert v[key] == 0.0
        assert len(v["per_actuator"]) == 6
        assert all(p["samples"] == 0 and p["first_time_s"] is None for p in v["per_actuator"])


def test_counter_over_blocks_gives_the_numbers_of_the_whole():
    from mca_cli.analysis.violations import ViolationCounter

    lengths, vel = _hand_built()
    counter = ViolationCounter(GEOMETRY, DT)
    for a, b in ((0, 2), (2, 3), (3, 3), (3, 8)):     # includes an empty block
        counter.add(TIME[a:b], lengths[a:b], vel[a:b])
    rep = counter.result()
    assert rep["length"]["samples"] == 4 and rep["velocity"]["samples"] == 3
    assert rep["length"]["first_time_s"] == pytest.approx(10.1)
    assert [p["samples"] for p in rep["length"]["per_actuator"]] == [2, 0, 2, 1, 0, 0]
    assert rep["length"]["per_actuator"][2]["first_time_s"] == pytest.approx(10.3)
    assert rep["length"]["max_overshoot_m"] == pytest.approx(0.05, abs=1e-12)
    assert rep["velocity"]["per_actuator"][4]["first_time_s"] == pytest.approx(10.7)
    assert rep["velocity"]["max_overshoot_mps"] == pytest.approx(0.2, abs=1e-12)
