"""Model-predictive cueing (docs/mpc.md): at every controller step a plan of the pose over a
horizon, chosen by one QP — the optimal bound's cue cost (docs/optimal.md) cut to the horizon
and linearised about the last plan, shifted — on the hexapod kinematics the report uses.

Safety, by induction: a plan is accepted only if the exact inverse kinematics keep every leg
inside its length and velocity limits at every output sample of the horizon and the plan ends
at rest (from there, holding the pose keeps every limit for ever). A step whose QP fails, or
whose plan fails that check, goes on with the last accepted plan, shifted (it was checked the
same way), so no sample ever leaves a limit. numpy, daqp and one compiled loop (mpc_legs.py);
streamed: memory flat in the drive's length.
"""

from __future__ import annotations

import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import numpy as np

from mca_cli.config.cost import DEFAULT_COST, CostConfig
from mca_cli.config.geometry import Geometry
from mca_cli.config.mpc import DEFAULT_MPC, MpcConfig
from mca_cli.conventions import specific_force
from mca_cli.core.engine import Block
from mca_cli.core.mpc_grid import block_sizes, grid_maps, interval_means, make_grid
from mca_cli.core.mpc_hf import HighFrequencyChannel, channel_reserve
from mca_cli.core.mpc_predict import Predictor
from mca_cli.core.mpc_qp import SOLVER, build_qp, regularisation, solve_qp
from mca_cli.core.mpc_legs import compiled as compiled_legs
from mca_cli.core.mpc_legs import legs
from mca_cli.core.pose_partials import cues

# the share of the QP's step tried, in order, until one keeps every limit: the linearisation
# holds near the last plan, so a shorter step keeps it where the whole one did not (and the
# plan still moves toward the optimum, step after step)
STEP_FRACTIONS = (1.0, 0.5, 0.25, 0.1)

_BLAS = {"controller": None, "limiter": None, "users": 0}   # threadpoolctl's, shared by the process
_BLAS_LOCK = threading.Lock()


@contextmanager
def _one_blas_thread():
    """A context in which numpy's and scipy's BLAS use one thread. The controller's matrices are
    small (~150 × 150): threads do not speed them up, and on a loaded machine a BLAS thread spins
    waiting for a core (measured on a lap: 29 ms of CPU per step with the default threads, 13 ms
    with one, docs/mpc.md). The limit is the process's, so it is counted: controllers running in
    several threads (a dask worker's) set it once and the last one out restores it."""
    with _BLAS_LOCK:
        if _BLAS["users"] == 0:
            if _BLAS["controller"] is None:
                import scipy.linalg  # noqa: F401  (its BLAS loaded, so that the limit covers it too)
                from threadpoolctl import ThreadpoolController

                _BLAS["controller"] = ThreadpoolController()
            _BLAS["limiter"] = _BLAS["controller"].limit(limits=1, user_api="blas")
        _BLAS["users"] += 1
    try:
        yield
    finally:
        with _BLAS_LOCK:
            _BLAS["users"] -= 1
            if _BLAS["users"] == 0:
                _BLAS["limiter"].restore_original_limits()
                _BLAS["limiter"] = None


@dataclass
class MpcInfo:
    """What the controller did over a drive (the report's `mpc` block)."""
    controller_rate_hz: float
    horizon_s: float
    intervals: int
    preview_s: float
    preview_error_mps2_per_s: float
    seed: int
    steps: int = 0
    fallbacks: int = 0           # steps that went on with the last plan, shifted
    hf_channel: bool = False     # the high-frequency channel on top of the plan
    hf_clipped: int = 0          # output samples at which the high-frequency channel was clipped
    hf_dropped: int = 0          # steps whose channel output the exact check refused (the plan alone)
    statuses: dict = field(default_factory=dict)
    step_times_s: list = field(default_factory=list)
    wall_s: float = 0.0          # the controller's time over the drive
    samples: int = 0
    rate_hz: float = 100.0

    def as_dict(self) -> dict:
        times = np.array(self.step_times_s) if self.step_times_s else np.zeros(1)
        duration = self.samples / self.rate_hz
        return {"solver": SOLVER, "controller_rate_hz": self.controller_rate_hz, "horizon_s": self.horizon_s,
                "intervals": self.intervals, "preview_s": self.preview_s,
                "preview_error_mps2_per_s": self.preview_error_mps2_per_s, "seed": self.seed,
                "steps": self.steps, "fallbacks": self.fallbacks, "qp_statuses": dict(self.statuses),
                "hf_channel": self.hf_channel, "hf_clipped_samples": self.hf_clipped, "hf_dropped_steps": self.hf_dropped,
                "step_time_ms": {"median": float(np.median(times) * 1e3),
                                 "p99": float(np.percentile(times, 99) * 1e3), "max": float(times.max() * 1e3)},
                "real_time_factor": duration / self.wall_s if self.wall_s > 0 else None}


class MpcCueing:
    """The drive in, cued blocks out, controller step by controller step.

    feed(time, accel, omega) takes the next samples (vehicle frame, accel without gravity) and
    returns the finished ones as (time, accel, omega, Block) tuples; finish() returns the rest.
    A step needs the preview's samples ahead of it: they are held until they arrive (or the
    drive ends), so memory is that of the preview and one step."""

    def __init__(self, geometry: Geometry, rate_hz: float, cfg: MpcConfig = DEFAULT_MPC,
                 cost: CostConfig = DEFAULT_COST, progress=None, expected_samples: int | None = None):
        self.geo, self.cfg, self.cost = geometry, cfg, cost
        compiled_legs()
        # the high-frequency channel's reserve (docs/mpc.md): the plan's exact check keeps it
        # free and the QP's margins grow by it
        self.reserve_m, self.reserve_mps = channel_reserve(geometry, cfg)
        self.qp_cfg = replace(cfg, length_margin_m=cfg.length_margin_m + self.reserve_m,
                              velocity_margin=cfg.velocity_margin + self.reserve_mps / geometry.max_velocity_mps)
        self.channel = HighFrequencyChannel(geometry, cfg, rate_hz) if cfg.hf_channel else None
        # the grids of the steps, by their phase within the largest interval (docs/mpc.md)
        self.rate_hz, self.top = float(rate_hz), block_sizes(cfg, rate_hz)[-1]
        self._grids: dict = {}
        self.per_step = block_sizes(cfg, rate_hz)[0]
        longest = max(self._grid(p)[0].total for p in range(0, self.top, self.per_step))
        self.predictor = Predictor(cfg, cost, 1.0 / rate_hz, self.per_step, longest)
        self.info = MpcInfo(rate_hz / self.per_step, cfg.horizon_s, self._grid(0)[0].n, cfg.preview_s,
                            cfg.preview_error_mps2_per_s, cfg.seed, rate_hz=float(rate_hz), hf_channel=cfg.hf_channel)
        # the accepted plan as its trajectory at every output sample of its horizon (pose,
        # rate, acceleration; (total + 1, 6) each, at rest beyond): neutral, at rest at first
        self.plan = [np.zeros((1, 6)) for _ in range(3)]
        self._sample = 0   # the absolute sample the next step starts at
        self._t, self._in = np.empty(0), np.empty((0, 6))
        self.progress, self.expected, self._done = progress, expected_samples, 0

    def feed(self, time_s, accel_mps2, omega_radps) -> list:
        start = time.perf_counter()
        self._t = np.concatenate([self._t, np.asarray(time_s, dtype=float)])
        new = np.hstack([np.asarray(accel_mps2, float), np.asarray(omega_radps, float)])
        self._in = np.concatenate([self._in, new])
        with _one_blas_thread():
            out = self._run(self.predictor.known + self.per_step)
        self.info.wall_s += time.perf_counter() - start
        return out

    def finish(self) -> list:
        """The rest of the drive (beyond its end the prediction decays as beyond the preview)."""
        start = time.perf_counter()
        with _one_blas_thread():
            out = self._run(1)
        self.info.wall_s += time.perf_counter() - start
        return out

    def _run(self, need: int) -> list:
        k = self.per_step
        poses, rates, accs = [], [], []
        n_out = 0
        while self._in.shape[0] - n_out >= need and self._in.shape[0] > n_out:
            step = min(k, self._in.shape[0] - n_out)
            self._step(self._in[n_out:])
            out = self._with_channel(step, self._in[n_out:n_out + step, :3])
            for acc_list, x in zip((poses, rates, accs), out):
                acc_list.append(x)
            self._advance(step)
            n_out += step
        if not n_out:
            return []
        t, vin = self._t[:n_out], self._in[:n_out]
        self._t, self._in = self._t[n_out:], self._in[n_out:]
        self._done += n_out
        self.info.samples += n_out
        if self.progress is not None:
            self.progress(self._done, max(self.expected or 0, self._done))
        return [(t, vin[:, :3], vin[:, 3:], self._block(np.vstack(poses), np.vstack(rates), np.vstack(accs)))]

    def _step(self, ahead: np.ndarray) -> None:
        """One controller step: predict, one QP about the last plan shifted, the exact check."""
        t0 = time.perf_counter()
        info = self.info
        g, mid, limits, samples, const = self._grid(self._sample % self.top)
        self._extend(g.total + 1)
        veh = interval_means(g, self.predictor.predict(ahead)[:g.total])
        veh[:, :3] = specific_force(veh[:, :3])
        q0, v0 = self.plan[0][0], self.plan[1][0]
        a_prev = self.plan[2][0]
        u_ref = self._reference(g)
        qp = build_qp(g, mid, limits, (q0, v0, a_prev), u_ref, veh, self.geo, self.cost, self.qp_cfg, const)
        du, flag, _ = solve_qp(qp)
        info.statuses[str(flag)] = info.statuses.get(str(flag), 0) + 1
        accepted = False
        if du is not None:
            for alpha in STEP_FRACTIONS:
                trial = self._trajectory(g, samples, q0, v0, u_ref + alpha * du)
                if self._within_limits(trial):
                    self.plan, accepted = trial, True
                    break
        info.fallbacks += not accepted   # the last plan, shifted: checked when it was accepted
        info.steps += 1
        info.step_times_s.append(time.perf_counter() - t0)

    def _with_channel(self, step: int, veh_accel: np.ndarray):
        """The plan's next `step` output samples with the high-frequency channel added; the
        plan's alone (and the channel at rest again) if the exact check refused them, which
        the channel's bounds rule out (docs/mpc.md): a safety net, counted."""
        plan = [x[:step] for x in self.plan]
        if self.channel is None:
            return plan
        out = self.channel.apply(self.plan[0], self.plan[1], self.plan[2], veh_accel)
        self.info.hf_clipped = self.channel.clipped
        length, _, ldot = legs(out[0], out[1], self.geo)
        g = self.geo
        if length.max() <= g.max_length_m and length.min() >= g.min_length_m and np.abs(ldot).max() <= g.max_velocity_mps:
            return out
        self.channel.reset()
        self.info.hf_dropped += 1
        return plan

    def _grid(self, phase: int):
        """The grid of a step at `phase` and its maps (made once per phase)."""
        if phase not in self._grids:
            g = make_grid(self.cfg, self.rate_hz, phase)
            maps = grid_maps(g)
            self._grids[phase] = (g, *maps, regularisation(g, maps[0], self.cost, self.qp_cfg))
        return self._grids[phase]

    def _extend(self, n: int) -> None:
        """The plan held at rest at its end out to n samples."""
        q, v, a = self.plan
        if q.shape[0] < n:
            m = n - q.shape[0]
            self.plan = [np.vstack([q, np.repeat(q[-1:], m, axis=0)]), np.vstack([v, np.zeros((m, 6))]),
                         np.vstack([a, np.zeros((m, 6))])]

    def _reference(self, g) -> np.ndarray:
        """The last plan on this step's grid: exactly that plan, since this grid refines the
        last one wherever they overlap and the last plan is at rest beyond its end."""
        v = self.plan[1]
        ends = np.concatenate([g.starts, [g.total]])
        return np.diff(v[ends], axis=0) / g.durations_s[:, None]

    def _trajectory(self, g, samples, q0, v0, u):
        """The plan u (N, 6) at every output sample of the horizon, ended exactly at rest (the
        last interval takes up what the solver's tolerance left of Σ T u = −v0)."""
        T = g.durations_s
        u = u.copy()
        u[-1] = (-v0 - T[:-1] @ u[:-1]) / T[-1]
        q, v, a = samples.evaluate(q0, v0, u)
        v[-1], a[-1] = 0.0, 0.0
        return [q, v, a]

    def _within_limits(self, plan) -> bool:
        """Every output sample of the horizon inside the legs' length and velocity limits less
        the high-frequency channel's reserve (exact IK)."""
        length, _, ldot = legs(plan[0], plan[1], self.geo)
        g, d = self.geo, self.reserve_m
        return bool(length.max() <= g.max_length_m - d and length.min() >= g.min_length_m + d
                    and np.abs(ldot).max() <= g.max_velocity_mps - self.reserve_mps)

    def _advance(self, step: int) -> None:
        """The plan `step` samples on, held at rest at its end beyond the horizon."""
        q, v, a = self.plan
        rest = [np.repeat(q[-1:], step, axis=0), np.zeros((step, 6)), np.zeros((step, 6))]
        self.plan = [np.vstack([x[step:], r]) for x, r in zip((q, v, a), rest)]
        self._sample += step
        self.predictor.advance()

    def _block(self, pose, rate, acc) -> Block:
        length, _, ldot = legs(pose, rate, self.geo)
        f, w = cues(pose, rate, acc)
        crit = np.argmax(np.abs(length - self.geo.mid_length_m), axis=1).astype(np.int64)
        n = pose.shape[0]
        return Block(pose, length, ldot, np.ones(n), np.ones(n), crit, f, w)


def mpc_trajectory(geometry: Geometry, rate_hz: float, accel_mps2: np.ndarray, omega_radps: np.ndarray,
                   cfg: MpcConfig = DEFAULT_MPC, cost: CostConfig = DEFAULT_COST, progress=None):
    """A whole drive (arrays (n, 3), vehicle frame) → (Block of n samples, MpcInfo)."""
    n = accel_mps2.shape[0]
    mc = MpcCueing(geometry, rate_hz, cfg, cost, progress=progress, expected_samples=n)
    parts = mc.feed(np.arange(n) / rate_hz, accel_mps2, omega_radps) + mc.finish()
    blocks = [p[3] for p in parts]
    whole = Block(*(np.concatenate([getattr(b, f) for b in blocks]) for f in Block.__dataclass_fields__))
    return whole, mc.info
