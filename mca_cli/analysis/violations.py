"""Limit violations (docs/conventions.md): samples outside the actuator limits, their duration,
first time and largest overshoot, per actuator and in total.

Counted block by block (`ViolationCounter`), so that a drive streamed in pieces gives the
numbers of the whole; `violations()` is the counter over one block.
"""

from __future__ import annotations

import numpy as np

from mca_cli.config.geometry import Geometry


class _Kind:
    """Running counts of one kind of violation; overshoot (n, 6) > 0 where violated."""

    def __init__(self, unit_key: str):
        self.unit_key = unit_key
        self.samples = np.zeros(6, dtype=np.int64)
        self.first = [None] * 6
        self.max_over = np.zeros(6)
        self.any_samples = 0
        self.any_first = None

    def add(self, time_s: np.ndarray, overshoot: np.ndarray) -> None:
        if not np.all(np.isfinite(overshoot)):  # a non-finite length is never a safe sample
            overshoot = np.where(np.isfinite(overshoot), overshoot, np.inf)
        bad = overshoot > 0
        counts = np.count_nonzero(bad, axis=0)
        if not counts.any():
            return
        self.samples += counts
        for i in np.flatnonzero(counts):
            col = bad[:, i]
            if self.first[i] is None:
                self.first[i] = float(time_s[np.argmax(col)])
            self.max_over[i] = max(self.max_over[i], float(overshoot[col, i].max()))
        rows = bad.any(axis=1)
        # a sample counts once however many actuators are out at that instant
        self.any_samples += int(np.count_nonzero(rows))
        if self.any_first is None:
            self.any_first = float(time_s[np.argmax(rows)])

    def result(self, dt_s: float) -> dict:
        per = [{"actuator": i + 1, "samples": int(self.samples[i]), "duration_s": float(self.samples[i] * dt_s),
                "first_time_s": self.first[i], self.unit_key: float(self.max_over[i])} for i in range(6)]
        return {"samples": self.any_samples, "duration_s": float(self.any_samples * dt_s),
                "first_time_s": self.any_first, self.unit_key: float(self.max_over.max()), "per_actuator": per}


class ViolationCounter:
    """Length and velocity violations accumulated over blocks of a drive."""

    def __init__(self, geometry: Geometry, dt_s: float):
        self.geometry, self.dt_s = geometry, dt_s
        self.length = _Kind("max_overshoot_m")
        self.velocity = _Kind("max_overshoot_mps")

    def add(self, time_s: np.ndarray, lengths_m: np.ndarray, velocities_mps: np.ndarray) -> None:
        """time_s (n,), lengths_m and velocities_mps (n, 6) of the next block."""
        g = self.geometry
        self.length.add(time_s, np.maximum(lengths_m - g.max_length_m, g.min_length_m - lengths_m))
        self.velocity.add(time_s, np.abs(velocities_mps) - g.max_velocity_mps)

    @property
    def violated(self) -> bool:
        """Some sample so far left a limit."""
        return bool(self.length.any_samples or self.velocity.any_samples)

    def result(self) -> dict:
        """The report's `violations` object (JSON-ready; typed: replay_report.Violations)."""
        return {"length": self.length.result(self.dt_s), "velocity": self.velocity.result(self.dt_s)}


def violations(time_s: np.ndarray, lengths_m: np.ndarray, velocities_mps: np.ndarray,
               geometry: Geometry, dt_s: float) -> dict:
    """time_s (n,), lengths_m and velocities_mps (n, 6) → the report's `violations` object."""
    counter = ViolationCounter(geometry, dt_s)
    counter.add(time_s, lengths_m, velocities_mps)
    return counter.result()
