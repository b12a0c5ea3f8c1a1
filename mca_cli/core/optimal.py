"""Offline optimal cueing: the pose trajectory that best reproduces the vehicle's cues within
the actuators' limits, the fidelity bound every MCA is measured against (docs/optimal.md).

Non-causal: each pose is chosen knowing the drive ahead. The drive is solved in overlapping
windows (receding horizon): a window of `window_s` is optimised, its first `keep_s` are kept,
and the next window starts from the kept trajectory's last spline control points, so pose,
velocity and acceleration are continuous and memory depends on the window, not the drive.

The trajectory has two parts:
- a **plan**: a uniform cubic B-spline of the pose (knots every `knot_s`), optimised by
  sequential quadratic programming. Cues and leg lengths are linearised around the current
  spline (exact Jacobians of the kinematics the report uses), the QP is solved (Clarabel),
  and the linearisation is repeated at the new spline until it stops moving; then the exact
  leg lengths and velocities are checked at every sample, and where one left its limit the
  constraint there is tightened by the overshoot and the window solved again;
- a **fine part**: the plan's remaining specific-force error above the spline's band,
  double-integrated without phase (a zero-phase high-pass at `fine_cutoff_hz`: the drive ahead is known),
  inside a small share of the stroke and velocity (`fine_margin_m`, `fine_velocity_share`)
  that the plan leaves free. Where the sum would still leave a limit the fine part's gain is
  lowered for that block.

Pure numpy/scipy/Clarabel: arrays in, arrays out; nothing here reads files or prints.
The parts: optimal_settings.py (settings, solve info), optimal_window.py (one window's QP),
optimal_solve.py (its SQP), optimal_fine.py (the fine part), pose_partials.py, spline.py.
"""

from __future__ import annotations

import numpy as np

from mca_cli.config.geometry import Geometry
from mca_cli.conventions import base_from_platform, specific_force
from mca_cli.core.engine import Block
from mca_cli.core.optimal_fine import FineChannel
from mca_cli.core.optimal_settings import (
    DEFAULT_SETTINGS,
    OptimalSettings,
    OptimalSolveError,
    SolveInfo,
)
from mca_cli.core.optimal_solve import solve_window
from mca_cli.core.optimal_window import Window, fit_spline
from mca_cli.core.pose_partials import cues, legs_and_jacobian

__all__ = ["OptimalCueing", "OptimalSettings", "OptimalSolveError", "SolveInfo", "optimal_trajectory"]


class OptimalCueing:
    """The drive in, optimal blocks out, window by window (memory of one window).

    feed(time, accel, omega) takes the next samples (vehicle frame, accel without gravity) and
    returns the finished ones as (time, accel, omega, Block) tuples; finish() returns the rest.
    """

    def __init__(self, geometry: Geometry, rate_hz: float, settings: OptimalSettings = DEFAULT_SETTINGS,
                 progress=None, expected_samples: int | None = None, start_poses=None):
        """start_poses(accel, omega) → poses (n, 6): a causal MCA's poses for the next samples, in
        order (a feasible trajectory the optimisation starts from); None: start at neutral."""
        self.start_poses = start_poses
        self._start = np.empty((0, 6))
        self.geometry, self.h, self.s = geometry, 1.0 / float(rate_hz), settings
        self.per = max(1, round(settings.knot_s * rate_hz))
        self.win_seg = max(4, round(settings.window_s / (self.per * self.h)))
        self.keep_seg = max(1, min(self.win_seg - 2, round(settings.keep_s / (self.per * self.h))))
        self.info = SolveInfo()
        self.fine = FineChannel(settings, self.h)
        self._t = np.empty(0)
        self._acc = np.empty((0, 3))
        self._om = np.empty((0, 3))
        self._fixed = np.zeros((3, 6))   # the platform starts at neutral, at rest
        self._guess = np.zeros((0, 6))
        self._done = 0
        self.progress, self.expected = progress, expected_samples

    def feed(self, time_s, accel_mps2, omega_radps) -> list:
        self._t = np.concatenate([self._t, np.asarray(time_s, dtype=float)])
        self._acc = np.concatenate([self._acc, np.asarray(accel_mps2, dtype=float)])
        self._om = np.concatenate([self._om, np.asarray(omega_radps, dtype=float)])
        if self.start_poses is not None:
            self._start = np.concatenate([self._start, np.asarray(self.start_poses(accel_mps2, omega_radps))])
        out = []
        while self._t.shape[0] >= self.win_seg * self.per:
            out.append(self._step(self.win_seg, self.keep_seg))
        return out

    def finish(self) -> list:
        """Solve what is left: a last window, padded to whole segments by holding the vehicle's
        last sample (the padding is not output)."""
        out = []
        while self._t.shape[0] > 0:
            n = self._t.shape[0]
            seg = -(-n // self.per)
            if seg > self.win_seg:
                out.append(self._step(self.win_seg, self.keep_seg))
                continue
            pad = seg * self.per - n
            out.append(self._step(seg, seg, pad=pad))
        return out

    def _step(self, seg: int, keep: int, pad: int = 0):
        n = seg * self.per
        acc, om = self._acc[:n], self._om[:n]
        if pad:
            acc = np.vstack([acc, np.repeat(acc[-1:], pad, axis=0)])
            om = np.vstack([om, np.repeat(om[-1:], pad, axis=0)])
        win = Window(seg, self.per, self.h, self.geometry, self.s, specific_force(acc), om, self._fixed)
        C0 = np.empty((seg + 3, 6))
        C0[:3] = self._fixed
        g = min(self._guess.shape[0], seg)
        C0[3:3 + g] = self._guess[:g]
        C0[3 + g:] = C0[2 + g]
        if self.start_poses is not None:
            # the new part: the causal MCA's poses as a spline, shifted to meet the last window's
            # tail where the new control points begin and drawn back to them over a second
            start = self._start[:n]
            if pad:
                start = np.vstack([start, np.repeat(start[-1:], pad, axis=0)])
            held = win.B[0] @ C0
            j0 = min(g * self.per, n - 1)
            fade = np.clip(1.0 - (np.arange(n) - j0) * self.h / 1.0, 0.0, 1.0)[:, None]
            target = np.where(np.arange(n)[:, None] < j0, held, start + (held[j0] - start[j0]) * fade)
            C0[3 + g:] = fit_spline(win, target, C0[:3 + g])
        self.info.windows += 1
        C = solve_window(win, C0, self.info, self.info.windows, float(self._t[0]))
        nk = keep * self.per - pad
        q, dq, ddq = (m[:n - pad] for m in win.trajectory(C))   # kept, then the look-ahead
        block = self._with_fine(q, dq, ddq, specific_force(acc[:n - pad]), nk, float(self._t[0]))
        t, a, w = self._t[:nk], self._acc[:nk], self._om[:nk]
        self._fixed = C[keep:keep + 3].copy()
        self._guess = C[keep + 3:].copy()
        self._t, self._acc, self._om = self._t[nk:], self._acc[nk:], self._om[nk:]
        self._start = self._start[nk:]
        self._done += nk
        if self.progress is not None:
            self.progress(self._done, max(self.expected or 0, self._done))
        return t, a, w, block

    def _with_fine(self, q, dq, ddq, veh_f, nk, t0):
        """Add the fine part to the plan's first nk samples (the rest: the window's look-ahead,
        which the fine part sees but does not output) and make the engine's Block."""
        geo = self.geometry
        f_plan, _ = cues(q, dq, ddq)
        r = base_from_platform(q[:, 3], q[:, 4], q[:, 5])
        u = np.einsum("nij,nj->ni", r, veh_f - f_plan)   # the plan's error, base frame
        xva, ext = self.fine.solve(u, nk)
        q, dq, ddq = q[:nk], dq[:nk], ddq[:nk]
        for gain in (1.0, 0.7, 0.5, 0.35, 0.25, 0.12, 0.0, None):
            # None: the previous block's extension faded out alone (smoothly, so position and
            # velocity stay continuous) and nothing carried into the next block
            x, v, a = self.fine.joined(xva, gain)
            pose, rate, accel = q.copy(), dq.copy(), ddq.copy()
            pose[:, :3] += x
            rate[:, :3] += v
            accel[:, :3] += a
            length, jac = legs_and_jacobian(pose, geo)
            ldot = np.einsum("nkj,nj->nk", jac, rate)
            ok = (length.max() <= geo.max_length_m and length.min() >= geo.min_length_m
                  and np.abs(ldot).max() <= geo.max_velocity_mps)
            if ok:
                break
        else:
            raise OptimalSolveError(self.info.windows, t0, t0 + q.shape[0] * self.h,
                                    "the plan and its fine part left a limit")
        self.fine.commit(u[:nk], ext, gain)
        self.info.fine_gain_min = min(self.info.fine_gain_min, 0.0 if gain is None else gain)
        f, w = cues(pose, rate, accel)
        crit = np.argmax(np.abs(length - geo.mid_length_m), axis=1).astype(np.int64)
        n = pose.shape[0]
        return Block(pose, length, ldot, np.ones(n), np.ones(n), crit, f, w)


def optimal_trajectory(geometry: Geometry, rate_hz: float, accel_mps2: np.ndarray, omega_radps: np.ndarray,
                       settings: OptimalSettings = DEFAULT_SETTINGS, progress=None, start_poses=None):
    """A whole drive (arrays (n, 3), vehicle frame) → (Block of n samples, SolveInfo)."""
    n = accel_mps2.shape[0]
    oc = OptimalCueing(geometry, rate_hz, settings, progress=progress, expected_samples=n,
                       start_poses=start_poses)
    parts = oc.feed(np.arange(n) / rate_hz, accel_mps2, omega_radps) + oc.finish()
    blocks = [p[3] for p in parts]
    whole = Block(*(np.concatenate([getattr(b, f) for b in blocks]) for f in Block.__dataclass_fields__))
    return whole, oc.info

