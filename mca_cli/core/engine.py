"""The one engine every command runs: a drive through the MCA, block by block.

Classical washout is this engine with the high-level unit switched off; adaptive switches it
on. State is carried from block to block (and, for run-in, from drive to drive).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from functools import cache

import numpy as np

import mca_cli.core.kernel as K
from mca_cli.core.exit_reach import exit_coefficients
from mca_cli.config.geometry import Geometry
from mca_cli.config.scalemap import ScaleMap
from mca_cli.config.washout import WashoutConfig
from mca_cli.conventions import BLOCK_SAMPLES, specific_force
from mca_cli.core import release
from mca_cli.core.high_level import safe_box
from mca_cli.core.map_lookup import limit_paths, tilt_limit_lag_share, tilt_room_on


_elsewhere = None   # the process compiling the kernel into numba's cache (start_compiling)
_steps_elsewhere = None   # the process compiling the loop's steps from its other end (STEPS_ELSEWHERE)
# what that process runs (module, function): core/kernel_steps.py
STEPS_ELSEWHERE = ("mca_cli.core.kernel_steps", "compile_backwards")
_looked = False     # whether start_compiling has looked into the cache


@cache
def _compiled_kernel():
    """The one compiled kernel of every command and algorithm (classical is the same loop with
    the high-level unit off), for the one signature kernel.ARGS: loaded from numba's cache in
    a process after the first (or after `start_compiling`'s process)."""
    from mca_cli.core.jit import compile_loop, import_numba

    import_numba()   # first, so that build_kernel's import of numba.extending imports no scipy
    if _elsewhere is not None:
        _elsewhere.wait()   # then loaded from the cache (compiled here if that process failed)
        if _steps_elsewhere is not None:
            _steps_elsewhere.stop()   # the loop is compiled: what is left of the steps is not needed
    return K.build_kernel(lambda run: compile_loop(run, K.ARGS, K.SOURCES, **K.KERNEL_OPTIONS))


def start_compiling() -> bool:
    """If numba's cache lacks the compiled kernel (a first command), start compiling it in a
    second process, so that this one reads the log and prepares its other loops meanwhile;
    the first `kernel()` then waits for it and loads the kernel. True while that process
    may still run (the kernel not loaded yet); the cache is looked at once per process, with
    no numba when it holds no index of the kernel at all (`jit.surely_uncached`)."""
    global _elsewhere, _steps_elsewhere, _looked
    if _elsewhere is not None and _elsewhere.stopped:   # ended with an earlier command of this process
        _elsewhere, _steps_elsewhere, _looked = None, None, False
    if not _looked and os.environ.get("MCA_KERNEL", "fast") == "fast" and not _compiled_kernel.cache_info().currsize:
        from mca_cli.core import jit

        _looked = True
        if jit.surely_uncached(K.run, K.SOURCES) or not jit.is_cached(K.run, K.ARGS, K.SOURCES, **K.KERNEL_OPTIONS):
            _elsewhere = jit.CompileElsewhere(__name__, "_compiled_kernel")
            _steps_elsewhere = _start_steps_elsewhere()
    return compiling()


def _start_steps_elsewhere():
    """The process that compiles the loop's steps from its other end (core/kernel_steps.py),
    where a second core can run it beside the kernel's compile; None where there is none, or
    where it could not be started (the kernel's compile then compiles every step itself)."""
    from mca_cli.core import jit

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if cores < 2:
        return None
    try:
        return jit.CompileElsewhere(*STEPS_ELSEWHERE)
    except OSError:   # no process to be had (a limit on processes, memory)
        return None


def wait_for_steps() -> None:
    """Wait until the process compiling the loop's steps from its other end (`start_compiling`)
    has ended. It ends where it meets the loop's compile, whose rest is the loop itself, on one
    core: a first command compiles its other loops then, on the other core, rather than in the
    first seconds, when the two compile processes need both. If the kernel's compile ends
    first, the steps' process is ended: what it compiles is not needed any more."""
    import time

    while _steps_elsewhere is not None and _steps_elsewhere.running():
        if _elsewhere is None or not _elsewhere.running():
            _steps_elsewhere.stop()
            return
        time.sleep(0.01)


def compiling() -> bool:
    """Whether `start_compiling`'s process may still be compiling the kernel (a first command)."""
    return _elsewhere is not None and not _elsewhere.stopped and not _compiled_kernel.cache_info().currsize


def kernel(name: str | None = None):
    """'fast' (numba, the default) or 'plain' (the same loop in Python; MCA_KERNEL=plain)."""
    name = name or os.environ.get("MCA_KERNEL", "fast")
    if name == "plain":
        return K.run_plain
    if name == "fast":
        return _compiled_kernel()
    raise ValueError(f"unknown kernel {name!r}")


def pack_params(geometry: Geometry, washout: WashoutConfig, smap: ScaleMap, adaptive: bool) -> np.ndarray:
    """The kernel's parameter vector (kernel.P_*) of a geometry, washout and map; adaptive: with the
    map's path limits and the high-level unit on."""
    own_tilt_rate = washout.tilt.rate_limit_radps
    budget, growth = tilt_room_on(smap, washout) if adaptive else (None, None)
    if adaptive:  # the high-level unit brings the map's path limits (the tilt the platform can hold)
        washout = limit_paths(smap, washout)
    top_angle = washout.tilt.angle_limit_rad if growth is None else growth[1]   # the largest the tilt holds
    t, k, r, a = washout.translation, washout.tilt, washout.rotation, washout.adaptive
    p = np.zeros(K.N_PARAMS)
    two_pi = 2.0 * np.pi
    p[K.P_DT] = 1.0 / washout.rate_hz
    p[K.P_T_SCALE:K.P_T_SCALE + 3] = t.scale
    p[K.P_T_LIMIT:K.P_T_LIMIT + 3] = t.limit_mps2
    p[K.P_T_W] = two_pi * t.cutoff_hz
    p[K.P_T_ZETA] = t.damping
    p[K.P_T_WB] = two_pi * t.first_order_cutoff_hz
    p[K.P_K_SCALE:K.P_K_SCALE + 2] = k.scale
    p[K.P_K_W] = two_pi * k.cutoff_hz
    p[K.P_K_ZETA] = k.damping
    p[K.P_K_RATE] = k.rate_limit_radps
    p[K.P_K_ANGLE] = k.angle_limit_rad
    p[K.P_R_SCALE:K.P_R_SCALE + 3] = r.scale
    p[K.P_R_LIMIT:K.P_R_LIMIT + 3] = r.limit_radps
    p[K.P_R_W] = two_pi * r.cutoff_hz
    p[K.P_R_ZETA] = r.damping
    p[K.P_ADAPT] = 1.0 if adaptive else 0.0
    p[K.P_LATCH] = 1.0 if a.mode in ("latch", "release") else 0.0
    p[K.P_RELEASE] = 1.0 if adaptive and a.mode == "release" else 0.0
    if p[K.P_RELEASE]:
        # the stored motion's bounds take the largest tilt the run may hold
        p[K.P_REL:K.P_REL + release.N_CONST] = release.release_constants(
            geometry, replace(washout, tilt=replace(k, angle_limit_rad=top_angle)), smap)
    # a map may leave the tilt to its path limits (docs/algorithm.md, the map derivation's step 6)
    p[K.P_SCALE_ON:K.P_SCALE_ON + 3] = (a.scale_translation, a.scale_tilt and smap.scale_tilt, a.scale_rotation)
    p[K.P_FILTER_ON:K.P_FILTER_ON + 3] = (a.filter_translation, a.filter_rotation, a.filter_tilt)
    p[K.P_RATE_DOWN] = a.factor_rate_down_per_s
    p[K.P_RATE_UP] = a.factor_rate_up_per_s
    p[K.P_H0] = geometry.neutral_height_m
    p[K.P_LMID] = geometry.mid_length_m
    p[K.P_HALF] = 0.5 * geometry.stroke_m
    p[K.P_VMAX] = geometry.max_velocity_mps
    if budget is not None:
        p[K.P_K_RATE_MAX] = own_tilt_rate
        p[K.P_K_BUDGET] = budget * geometry.max_velocity_mps
    if growth is not None:
        p[K.P_K_ANGLE_MAX], p[K.P_K_FLOOR] = growth[1], growth[2]
        p[K.P_K_LAG] = tilt_limit_lag_share(washout.rate_hz)
    if adaptive and smap.exit_reach:
        p[K.P_EXIT] = 1.0
        p[K.P_EXIT_C:K.P_EXIT_C + 3 * K.N_EXIT] = exit_coefficients(
            two_pi * t.cutoff_hz, t.damping, two_pi * t.first_order_cutoff_hz)
    p[K.P_SAFE_E:K.P_SAFE_E + 3] = safe_box(smap.excursion, smap.velocity, smap.scale, smap.filter)
    return p


def initial_state(scale: float = 1.0, filter_factor: float = 1.0) -> np.ndarray:
    """The platform at neutral and at rest, factors at their starting values."""
    st = np.zeros(K.N_STATE)
    st[[K.S_SCALE, K.S_SCALE_TGT, K.S_SCALE_BASE, K.S_K_FACTOR]] = scale
    st[[K.S_FILTER, K.S_FILTER_TGT, K.S_FILTER_BASE]] = filter_factor
    return st


@dataclass(frozen=True)
class Block:
    """The engine's output for n samples (arrays in SI units, platform frame for sim_*)."""

    pose: np.ndarray          # (n, 6) x, y, z [m], roll, pitch, yaw [rad]
    lengths_m: np.ndarray     # (n, 6)
    velocities_mps: np.ndarray  # (n, 6)
    scale: np.ndarray         # (n,) applied adaptive scale factor
    filter_factor: np.ndarray  # (n,)
    critical: np.ndarray      # (n,) 0-based index of the critical actuator
    sim_f_mps2: np.ndarray    # (n, 3) simulator specific force at the MRP
    sim_w_radps: np.ndarray   # (n, 3) simulator angular rate

    @property
    def n(self) -> int:
        """The number of samples."""
        return int(self.scale.shape[0])

    def rows(self, start: int, stop: int) -> Block:
        """Rows start…stop−1 (views)."""
        return Block(*(getattr(self, f)[start:stop] for f in Block.__dataclass_fields__))


class Engine:
    """Runs blocks of a drive through the MCA with its state carried between calls."""

    def __init__(self, geometry: Geometry, washout: WashoutConfig, smap: ScaleMap, *,
                 adaptive: bool, scale: float = 1.0, filter_factor: float = 1.0,
                 kernel_name: str | None = None):
        self.geometry, self.washout, self.map, self.adaptive = geometry, washout, smap, adaptive
        self.params = pack_params(geometry, washout, smap, adaptive)
        self.state = initial_state(scale, filter_factor)
        self._exit_offsets = np.zeros((K.N_EXIT, 3))   # the kernel's room for the exit's free response
        self._run = kernel(kernel_name)
        self._arrays = tuple(np.ascontiguousarray(a, dtype=float) for a in (
            geometry.base_joints_m, geometry.platform_joints_m,
            smap.excursion, smap.velocity, smap.scale, smap.filter))

    @property
    def scale(self) -> float:
        """The applied scale factor for the next sample."""
        return float(self.state[K.S_SCALE])

    @property
    def filter_factor(self) -> float:
        """The filter factor now (the latched one in latch mode)."""
        return float(self.state[K.S_FILTER])

    @property
    def latched(self) -> tuple[float, float]:
        """The factors the high-level unit holds (latch target) — what run-in writes."""
        return float(self.state[K.S_SCALE_TGT]), float(self.state[K.S_FILTER_TGT])

    def step_block(self, accel_mps2: np.ndarray, omega_radps: np.ndarray, out: Block | None = None) -> Block:
        """accel (n, 3) [m/s², gravity excluded], omega (n, 3) [rad/s], vehicle frame.

        out: arrays of at least n rows to write into (reused buffers when streaming, or a
        slice of whole-drive arrays); the Block returned views their first n rows.
        """
        acc = np.ascontiguousarray(accel_mps2, dtype=float)
        om = np.ascontiguousarray(omega_radps, dtype=float)
        n = acc.shape[0]
        out = empty_block(n) if out is None else out.rows(0, n)
        base, plat, me, mv, ms, mf = self._arrays
        self._run(acc, om, self.params, base, plat, me, mv, ms, mf, self.state,
                  out.pose, out.lengths_m, out.velocities_mps, out.scale, out.filter_factor,
                  out.critical, out.sim_f_mps2, out.sim_w_radps, self._exit_offsets)
        return out


def empty_block(n: int) -> Block:
    """A Block of n samples to be filled (uninitialised arrays)."""
    return Block(np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6)), np.empty(n), np.empty(n),
                 np.empty(n, dtype=np.int64), np.empty((n, 3)), np.empty((n, 3)))


@dataclass(frozen=True)
class ReplayResult:
    """A whole drive through the engine. Arrays (n, ...) as in Block, plus the vehicle's cues."""

    rate_hz: float
    time_s: np.ndarray
    block: Block
    veh_f_mps2: np.ndarray    # (n, 3) vehicle specific force f = a − g_vec (rest: 0, 0, +g)
    veh_w_radps: np.ndarray   # (n, 3)
    scale_final: float
    filter_factor_final: float
    latched: tuple[float, float]
    solver: dict | None = None   # what the optimiser did (--algorithm optimal), else None

    @property
    def n(self) -> int:
        """The number of samples."""
        return int(self.time_s.shape[0])

    def columns(self) -> dict[str, np.ndarray]:
        """The trace columns of the whole replay (TRACE_COLUMNS, docs/traces.md)."""
        return block_columns(self.time_s, self.block, self.veh_f_mps2, self.veh_w_radps)

    def to_pandas(self):
        """The replay as a pandas DataFrame, one row per sample, the columns of traces.csv."""
        import pandas as pd

        return pd.DataFrame(self.columns(), columns=TRACE_COLUMNS)


# the trace columns (docs/traces.md: each with its unit, frame and sign)
TRACE_COLUMNS = (
    ["time", "x", "y", "z", "roll", "pitch", "yaw"]
    + [f"l{i}" for i in range(1, 7)] + [f"ldot{i}" for i in range(1, 7)]
    + ["scale", "filter_factor", "critical"]
    + ["sim_fx", "sim_fy", "sim_fz", "sim_wx", "sim_wy", "sim_wz"]
    + ["veh_fx", "veh_fy", "veh_fz", "veh_wx", "veh_wy", "veh_wz"]
)


def block_columns(time_s: np.ndarray, b: Block, veh_f: np.ndarray, veh_w: np.ndarray) -> dict[str, np.ndarray]:
    """The trace columns of a block (views); `critical` is 1-based like l1…l6."""
    cols = {"time": time_s}
    for i, name in enumerate(("x", "y", "z", "roll", "pitch", "yaw")):
        cols[name] = b.pose[:, i]
    for i in range(6):
        cols[f"l{i + 1}"] = b.lengths_m[:, i]
    for i in range(6):
        cols[f"ldot{i + 1}"] = b.velocities_mps[:, i]
    cols["scale"] = b.scale
    cols["filter_factor"] = b.filter_factor
    cols["critical"] = b.critical + 1
    for prefix, arr in (("sim_f", b.sim_f_mps2), ("sim_w", b.sim_w_radps), ("veh_f", veh_f), ("veh_w", veh_w)):
        for i, a in enumerate("xyz"):
            cols[f"{prefix}{a}"] = arr[:, i]
    return cols


def run_drive(engine: Engine, time_s: np.ndarray, accel_mps2: np.ndarray, omega_radps: np.ndarray,
              block_samples: int = BLOCK_SAMPLES, progress=None) -> ReplayResult:
    """A uniformly sampled drive through `engine`, in blocks; progress(done, total) if given.

    The blocks are written straight into whole-drive arrays (no concatenation); for drives
    too long to hold, stream them instead (mca_cli.io.stream).
    """
    n = accel_mps2.shape[0]
    whole = empty_block(n)
    for start in range(0, n, block_samples):
        stop = min(n, start + block_samples)
        engine.step_block(accel_mps2[start:stop], omega_radps[start:stop], out=whole.rows(start, stop))
        if progress is not None:
            progress(stop, n)
    return ReplayResult(engine.washout.rate_hz, np.asarray(time_s, dtype=float), whole,
                        specific_force(accel_mps2), np.asarray(omega_radps, dtype=float), engine.scale,
                        engine.filter_factor, engine.latched)
