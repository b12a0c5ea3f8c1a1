"""The model-predictive cueing's high-frequency channel (docs/mpc.md, "The high-frequency
channel"): at every output sample, the specific force the plan does not deliver — the vehicle's
at this sample minus the plan's, which a controller stepping at a fraction of the output rate
and knowing only the present cannot know — goes through a third-order high-pass washout and is
added to the plan's translation, as a classical washout's translational channel does.

Its excursion and velocity are clipped to a reserve that the plan's exact check keeps free, so
plan + channel stay inside the limits (the bounds, exact, not linearised):
- a leg's length is 1-Lipschitz in the translation: |l(x) − l| ≤ |x| ≤ d;
- its velocity l̇ = n·w (n the leg's unit vector, w its platform joint's velocity) changes by
  n'·ẋ + (n' − n)·w, with |n' − n| ≤ 2|x|/|l|: |δl̇| ≤ |ẋ| + 2d·|w|/l_min, and
  |w| ≤ |ṫ| + r_p·(|φ̇| + |θ̇| + |ψ̇|) (each partial of R moves a joint at most its radius r_p).
The channel's velocity is clipped per sample to keep that sum within the velocity reserve.
Pure numpy; the state is carried from step to step (streamed, memory flat)."""

from __future__ import annotations

import math

import numpy as np

from mca_cli.config.geometry import Geometry
from mca_cli.config.mpc import MpcConfig
from mca_cli.conventions import G, rotation_entries

_ZETA = 1.0   # the second-order washout's damping: no overshoot of the excursion


def channel_reserve(geo: Geometry, cfg: MpcConfig) -> tuple[float, float]:
    """(leg-length reserve [m], leg-velocity reserve [m/s]) the channel may use: 0, 0 when off."""
    if not cfg.hf_channel:
        return 0.0, 0.0
    return cfg.hf_stroke_share * geo.stroke_m, cfg.hf_velocity_share * geo.max_velocity_mps


class HighFrequencyChannel:
    """The channel's state (per axis: the first-order washout's low part, the excursion at the
    next sample and the velocity half a sample before it) and its step: apply(plan pose, rate,
    acc, vehicle accel at n samples) → the n output samples with the channel added. The channel
    moves by leapfrog (Störmer–Verlet), so its reported acceleration is exactly the second
    difference of its excursion and its velocity the central difference."""

    def __init__(self, geo: Geometry, cfg: MpcConfig, rate_hz: float):
        self.dt = 1.0 / float(rate_hz)
        self.omega = 2.0 * math.pi * cfg.hf_cutoff_hz
        self.length_m, self.velocity_mps = channel_reserve(geo, cfg)
        self.joint_radius_m = float(np.linalg.norm(geo.platform_joints_m, axis=1).max())
        self.min_length_m = geo.min_length_m
        self.low = np.zeros(3)     # the first-order washout's low-passed input [m/s²]
        self.x = np.zeros(3)       # excursion at the next sample [m], world frame
        self.v_half = np.zeros(3)  # its velocity half a sample before [m/s]
        self.clipped = 0           # samples at which the clip bound the channel's acceleration

    def velocity_clip(self, rate: np.ndarray) -> float:
        """The channel's speed allowed at a sample whose plan rate is `rate` (6,): the velocity
        reserve less the bound on what the excursion's turn of the legs adds."""
        joint_speed = math.sqrt(rate[0] ** 2 + rate[1] ** 2 + rate[2] ** 2) \
            + self.joint_radius_m * (abs(rate[3]) + abs(rate[4]) + abs(rate[5]))
        return max(0.0, self.velocity_mps - 2.0 * self.length_m * joint_speed / self.min_length_m)

    def apply(self, pose, rate, acc, veh_accel_mps2):
        """pose, rate, acc (≥ n, 6): the plan from the next output sample on; veh_accel_mps2
        (n, 3): the vehicle's acceleration (without gravity) at those n samples.
        → pose, rate, acc (n, 6) with the channel added (translation only)."""
        n = veh_accel_mps2.shape[0]
        pose, rate, acc = pose[:n].copy(), rate[:n].copy(), acc[:n].copy()
        dt, w = self.dt, self.omega
        for j in range(n):
            # the residual as a world-frame acceleration: R·f_vehicle − (the plan's a + g e_z)
            r = np.array(rotation_entries(*(f(a) for a in pose[j, 3:] for f in (math.cos, math.sin)))).reshape(3, 3)
            demand = r @ (veh_accel_mps2[j] + (0.0, 0.0, G)) - acc[j, :3] - (0.0, 0.0, G)
            self.low += w * dt * (demand - self.low)
            a = (demand - self.low) - 2.0 * _ZETA * w * self.v_half - w * w * self.x
            a = self._clip(a, self.velocity_clip(rate[j]))
            v_next = self.v_half + a * dt
            pose[j, :3] += self.x
            rate[j, :3] += 0.5 * (self.v_half + v_next)
            acc[j, :3] += a
            self.x, self.v_half = self.x + v_next * dt, v_next
        return pose, rate, acc

    def _clip(self, a: np.ndarray, speed_mps: float) -> np.ndarray:
        """a clipped per axis so that this sample's velocity keeps |ẋ| ≤ speed and the next
        sample's excursion |x| ≤ d (each axis within 1/√3 of them, so that the norms are).
        The two intervals of a always overlap: with |x| ≤ d at this sample and the last, the
        excursion's interval reaches 2(±speed − v)/dt whatever the speed allowed."""
        dt = self.dt
        d, v = self.length_m / math.sqrt(3.0), speed_mps / math.sqrt(3.0)
        lo = np.maximum((-d - self.x - self.v_half * dt) / dt ** 2, 2.0 * (-v - self.v_half) / dt)
        hi = np.minimum((d - self.x - self.v_half * dt) / dt ** 2, 2.0 * (v - self.v_half) / dt)
        out = np.clip(a, lo, np.maximum(lo, hi))
        self.clipped += bool(np.any(out != a))
        return out

    def reset(self) -> None:
        self.low[:], self.x[:], self.v_half[:] = 0.0, 0.0, 0.0
