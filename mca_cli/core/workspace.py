"""The hexapod's workspace: how far and how fast the platform can move (the vendor datasheet),
and the largest actuator excursion over a box of poses (the basis of the map derivation).

Pure numerics on a Geometry; poses are (x, y, z, roll, pitch, yaw) [m, rad] from neutral
(docs/conventions.md). Excursion e_i = (|l_i| − l_mid)/(stroke/2), ±1 at the stroke limits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mca_cli.conventions import base_from_platform, body_rate_from_euler_rate
from mca_cli.core.kinematics import leg_lengths, leg_velocities

if TYPE_CHECKING:
    from mca_cli.config.geometry import Geometry


def excursion_along(geometry: Geometry, dof: int, q: np.ndarray) -> np.ndarray:
    """Largest |e_i| over the six legs for poses that move DOF `dof` alone to q (n,) → (n,)."""
    poses = np.zeros((np.size(q), 6))
    poses[:, dof] = q
    legs = leg_lengths(poses, geometry)
    return np.abs((legs - geometry.mid_length_m) / (0.5 * geometry.stroke_m)).max(axis=1)


def single_dof_limit(geometry: Geometry, dof: int, sign: float, *, excursion: float = 1.0) -> float:
    """How far DOF `dof` can move alone from neutral in direction `sign` before a leg reaches
    normalised excursion `excursion` (1: the stroke limit) [m or rad, ≥ 0].

    Marched outward in steps of 1 mm / 0.05° (so a leg that reaches the limit and turns back
    is not stepped over), then bisected to 1e-9.
    """
    step = 1e-3 if dof < 3 else np.radians(0.05)
    top = 4.0 * geometry.stroke_m if dof < 3 else np.radians(89.0)
    q = np.arange(1, int(top / step) + 2) * step
    e = excursion_along(geometry, dof, sign * q)
    out = np.flatnonzero(e >= excursion)
    if out.size == 0:
        return float(q[-1])
    hi = float(q[out[0]])
    lo = float(q[out[0] - 1]) if out[0] > 0 else 0.0
    while hi - lo > 1e-9:
        mid = 0.5 * (lo + hi)
        if excursion_along(geometry, dof, np.array([sign * mid]))[0] >= excursion:
            hi = mid
        else:
            lo = mid
    return lo


def jacobian(geometry: Geometry, poses: np.ndarray) -> np.ndarray:
    """d|l_i|/dq̇_d at each pose: (n, 6 legs, 6 DOF) for pose rates (ẋ, ẏ, ż [m/s], φ̇, θ̇, ψ̇ [rad/s]),
    angle rates as Euler rates of R = Rz·Ry·Rx."""
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    n = poses.shape[0]
    r = base_from_platform(poses[:, 3], poses[:, 4], poses[:, 5])
    jac = np.empty((n, 6, 6))
    for d in range(6):
        rate = np.zeros((n, 6))
        rate[:, d] = 1.0
        body = body_rate_from_euler_rate(poses[:, 3], poses[:, 4], rate[:, 3:])
        omega_base = np.einsum("nij,nj->ni", r, body)
        jac[:, :, d] = leg_velocities(poses, rate[:, :3], omega_base, geometry)
    return jac


def single_dof_velocity(geometry: Geometry) -> np.ndarray:
    """The largest velocity of each DOF alone at neutral with every leg within max_velocity:
    v_max / max_i |J_id| → (6,) [m/s or rad/s]."""
    jac = jacobian(geometry, np.zeros((1, 6)))[0]
    return geometry.max_velocity_mps / np.abs(jac).max(axis=0)


def _box_rotations(rot_half: np.ndarray, n: int) -> np.ndarray:
    """A grid of n³ attitudes over |roll|, |pitch|, |yaw| ≤ rot_half, corners and zero included."""
    axes = [np.unique(np.concatenate([np.linspace(-a, a, n), [0.0]])) for a in rot_half]
    g = np.meshgrid(*axes, indexing="ij")
    return np.stack([x.ravel() for x in g], axis=1)


def box_excursion(geometry: Geometry, trans_half_m, rot_half_rad, *, n_rot: int = 7) -> float:
    """The largest |e_i| over every pose with |x|, |y|, |z| ≤ trans_half_m and |roll|, |pitch|,
    |yaw| ≤ rot_half_rad.

    For a fixed attitude the leg l_i = r + a_i (a_i = R·s_o,i − s_u,i + h0·ẑ) is affine in the
    translation r, so its length is convex in r: the longest leg over the translation box is
    at the corner sign(a_i)·X, the shortest at the box point nearest −a_i (exact). Attitudes
    are sampled on a grid with the corners (n_rot points per axis).
    """
    x = np.abs(np.asarray(trans_half_m, dtype=float))
    rots = _box_rotations(np.abs(np.asarray(rot_half_rad, dtype=float)), n_rot)
    r = base_from_platform(rots[:, 0], rots[:, 1], rots[:, 2])
    a = np.einsum("nij,kj->nki", r, geometry.platform_joints_m) - geometry.base_joints_m[None]
    a[:, :, 2] += geometry.neutral_height_m
    longest = np.linalg.norm(np.abs(a) + x, axis=2)
    shortest = np.linalg.norm(np.maximum(np.abs(a) - x, 0.0), axis=2)
    half = 0.5 * geometry.stroke_m
    return float(max((longest.max() - geometry.mid_length_m) / half,
                     (geometry.mid_length_m - shortest.min()) / half))


def box_leg_speed(geometry: Geometry, trans_half_m, rot_half_rad, rate_half, *, n_rot: int = 5) -> float:
    """The largest |d|l_i|/dt| [m/s] over poses in the box (as box_excursion, translation corners
    and centre sampled) and pose rates |q̇_d| ≤ rate_half (6,): Σ_d |J_id|·rate_half_d, exact in
    the rates, sampled in the poses."""
    x = np.abs(np.asarray(trans_half_m, dtype=float))
    rots = _box_rotations(np.abs(np.asarray(rot_half_rad, dtype=float)), n_rot)
    corners = np.array(np.meshgrid(*[[-1.0, 0.0, 1.0]] * 3, indexing="ij")).reshape(3, -1).T * x
    poses = np.concatenate([np.repeat(corners, len(rots), axis=0), np.tile(rots, (len(corners), 1))], axis=1)
    jac = jacobian(geometry, poses)
    return float((np.abs(jac) @ np.abs(np.asarray(rate_half, dtype=float))).max())


def held_tilt_limit(geometry: Geometry, *, excursion: float, ceiling_rad: float = np.radians(30.0)) -> float:
    """The largest T [rad] with every combined tilt |roll|, |pitch| ≤ T (both at once, as tilt
    coordination commands them independently) keeping every leg within normalised excursion
    `excursion`: the tilt the platform can hold with a stroke reserve of 1 − excursion."""
    if box_excursion(geometry, (0, 0, 0), (ceiling_rad, ceiling_rad, 0.0)) <= excursion:
        return float(ceiling_rad)
    lo, hi = 0.0, float(ceiling_rad)
    while hi - lo > 1e-6:
        mid = 0.5 * (lo + hi)
        if box_excursion(geometry, (0, 0, 0), (mid, mid, 0.0)) <= excursion:
            lo = mid
        else:
            hi = mid
    return lo


@dataclass(frozen=True)
class Workspace:
    """The vendor-datasheet table of a hexapod.

    excursion_neg, excursion_pos : (6,) single-DOF limits from neutral, each DOF alone, both
        directions (positive numbers) [m for surge/sway/heave, rad for roll/pitch/yaw];
    velocity : (6,) single-DOF velocity at neutral with every leg within max_velocity
        [m/s, rad/s];
    held_tilt_rad : the combined tilt (roll and pitch both up to it) the platform holds while
        keeping `tilt_reserve` of the half-stroke free on every leg.
    """

    excursion_neg: np.ndarray
    excursion_pos: np.ndarray
    velocity: np.ndarray
    held_tilt_rad: float
    tilt_reserve: float


def workspace(geometry: Geometry, *, tilt_reserve: float = 0.25) -> Workspace:
    """The platform's datasheet (docs/algorithm.md): single-DOF excursions each way, velocities, and
    the tilt it holds with `tilt_reserve` of the stroke kept."""
    neg = np.array([single_dof_limit(geometry, d, -1.0) for d in range(6)])
    pos = np.array([single_dof_limit(geometry, d, +1.0) for d in range(6)])
    return Workspace(neg, pos, single_dof_velocity(geometry),
                     held_tilt_limit(geometry, excursion=1.0 - tilt_reserve), tilt_reserve)
