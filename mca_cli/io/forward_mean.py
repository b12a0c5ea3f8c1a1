"""The drive's mean forward acceleration against its kinematics (a plausibility warning).

In the vehicle frame, with gravity excluded, ax is the rate of change of the speed, so its mean
over a drive of T seconds is the change of speed over T: at most MAX_SPEED_CHANGE_MPS / T.
A mean well beyond that is gravity left on ax (an axis mapped wrongly, or gravity_included not
set) or a tilted mount. Only far beyond it does this warn (FLOOR_MPS2: a mount tilted 11.5°),
since loggers and simulator exports carry offsets of their own (the kart sample's ax: 0.53
m/s² over 297 s, which would be 157 m/s of speed). Not for ay: a steady circle holds its
lateral acceleration for minutes.
"""

from __future__ import annotations

import numpy as np

from mca_cli.conventions import G

MAX_SPEED_CHANGE_MPS = 150.0   # 540 km/h: beyond what any ground vehicle gains or loses in a drive
FLOOR_MPS2 = 0.2 * G           # ... and never below this (loggers' own offsets)
MIN_DURATION_S = 30.0          # shorter: a braking or launch test may mean 1 g


class ForwardMean:
    """The mean of ax over the drive, chunk by chunk; `warnings` names it when it is beyond
    what the drive's length allows (the module docstring)."""

    def __init__(self):
        self.sum, self.count = 0.0, 0
        self.t_first = self.t_last = None

    def add(self, t: np.ndarray, x: np.ndarray) -> None:
        """t (n,) [s], x (n, 6) ax, ay, az [m/s², gravity excluded], wx, wy, wz [rad/s]."""
        if not t.size:
            return
        self.t_first = float(t[0]) if self.t_first is None else self.t_first
        self.t_last = float(t[-1])
        self.sum += float(x[:, 0].sum())
        self.count += t.size

    def bound_mps2(self) -> float | None:
        """The largest |mean ax| the drive's length allows (None: too short to tell)."""
        if self.t_first is None or self.t_last - self.t_first < MIN_DURATION_S:
            return None
        return max(MAX_SPEED_CHANGE_MPS / (self.t_last - self.t_first), FLOOR_MPS2)

    def warnings(self) -> list[str]:
        bound = self.bound_mps2()
        mean = self.sum / self.count if self.count else 0.0
        if bound is None or abs(mean) <= bound:
            return []
        duration = self.t_last - self.t_first
        return [f"warning: channel ax: its mean over the {duration:.4g} s drive is {mean:.3g} m/s², but a vehicle's "
                f"mean forward acceleration is its change of speed over the drive (expected at most "
                f"{bound:.3g} m/s²); gravity on ax, or a tilted mount? check the axis mapping, "
                "accel.gravity_included and accel.level"]
