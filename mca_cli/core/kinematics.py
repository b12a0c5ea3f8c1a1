"""Kinematics reference model of the hexapod (paper eq. 1–2, docs/algorithm.md).

Vectorised over any number of poses, and (`rotation_of`, `leg_step`) one pose at a time
for the kernel's loop, which numba compiles where it calls them (kernel.build_kernel). A pose
is (x, y, z, roll, pitch, yaw): the MRP's displacement from neutral [m] and the platform
attitude [rad]; r_IS = (x, y, h0 + z).
"""

from __future__ import annotations

import math

import numpy as np

from mca_cli.conventions import base_from_platform, rotation_entries
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # a type only: the geometry's own checks need none of this module
    from mca_cli.config.geometry import Geometry


def _rotated_and_legs(poses: np.ndarray, geometry: Geometry) -> tuple[np.ndarray, np.ndarray]:
    """R·s_o,i and l_i (eq. 1) for poses (n, 6) → two (n, 6, 3) arrays [m], base frame."""
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    r = base_from_platform(poses[:, 3], poses[:, 4], poses[:, 5])
    r_is = poses[:, :3].copy()
    r_is[:, 2] += geometry.neutral_height_m
    rotated = np.einsum("nij,kj->nki", r, geometry.platform_joints_m)
    return rotated, rotated + r_is[:, None, :] - geometry.base_joints_m[None, :, :]


def leg_vectors(poses: np.ndarray, geometry: Geometry) -> np.ndarray:
    """l_i = −s_u,i + r_IS + R·s_o,i (eq. 1). poses (n, 6) → (n, 6, 3) [m], base frame."""
    return _rotated_and_legs(poses, geometry)[1]


def leg_lengths(poses: np.ndarray, geometry: Geometry) -> np.ndarray:
    """|l_i| (eq. 2). poses (n, 6) → (n, 6) [m]."""
    return np.linalg.norm(leg_vectors(poses, geometry), axis=2)


def leg_velocities(poses: np.ndarray, velocity_mps: np.ndarray, omega_base_radps: np.ndarray,
                   geometry: Geometry) -> np.ndarray:
    """d|l_i|/dt = l̂_i · (ṙ_IS + ω × R·s_o,i).

    velocity_mps : (n, 3) MRP velocity, base frame; omega_base_radps : (n, 3) platform angular
    velocity in the base frame → (n, 6) [m/s].
    """
    rotated, legs = _rotated_and_legs(poses, geometry)
    joint_velocity = velocity_mps[:, None, :] + np.cross(omega_base_radps[:, None, :], rotated)
    return np.einsum("nki,nki->nk", legs, joint_velocity) / np.linalg.norm(legs, axis=2)


def normalised_excursion(lengths_m: np.ndarray, geometry: Geometry) -> np.ndarray:
    """e_i = (|l_i| − l_mid)/(stroke/2): ±1 at the stroke limits (docs/algorithm.md)."""
    return (lengths_m - geometry.mid_length_m) / (0.5 * geometry.stroke_m)


# --- one pose, for the kernel's loop (scalars and tuples; the same equations as above) ----

def rotation_of(roll, pitch, yaw):
    """R = Rz·Ry·Rx of one pose (conventions.rotation_entries) as its nine entries, row
    by row."""
    return rotation_entries(math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                            math.cos(yaw), math.sin(yaw))


def joint_and_leg(rot, pos, plat, base, h0, i):
    """R·s_o,i and l_i = −s_u,i + r_IS + R·s_o,i (eq. 1) of leg i of one pose [m], base frame."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot
    px, py, pz = plat[i, 0], plat[i, 1], plat[i, 2]
    q0 = r00 * px + r01 * py + r02 * pz
    q1 = r10 * px + r11 * py + r12 * pz
    q2 = r20 * px + r21 * py + r22 * pz
    return q0, q1, q2, q0 + pos[0] - base[i, 0], q1 + pos[1] - base[i, 1], q2 + pos[2] + h0 - base[i, 2]


def leg_step(rot, pos, vel, omega, plat, base, h0, i):
    """(|l_i|, d|l_i|/dt) of leg i of one pose (eq. 1–2).

    rot: `rotation_of`; pos, vel: the MRP's displacement [m] and velocity [m/s]; omega: the
    platform's angular velocity in the base frame [rad/s]; plat, base (6, 3) the joints [m];
    h0 the neutral height [m]."""
    wx, wy, wz = omega
    rs0, rs1, rs2, leg0, leg1, leg2 = joint_and_leg(rot, pos, plat, base, h0, i)
    li = math.sqrt(leg0 * leg0 + leg1 * leg1 + leg2 * leg2)
    jv0 = vel[0] + wy * rs2 - wz * rs1
    jv1 = vel[1] + wz * rs0 - wx * rs2
    jv2 = vel[2] + wx * rs1 - wy * rs0
    return li, (leg0 * jv0 + leg1 * jv1 + leg2 * jv2) / li


def leg_speed_tilt_gains(rot, pos, vel, omega, cr, sr, plat, base, h0, i):
    """Leg i's speed d|l_i|/dt [m/s] (eq. 2) and its gains per unit tilt pitch and roll rate
    [m/rad]: v = l̂·(ṙ + ω × R·s_o,i) = l̂·ṙ + ω·(R·s_o,i × l̂), with ω per unit Euler rate the
    columns of R·E (conventions.body_rate): roll R[:, 0], pitch cos φ·R[:, 1] − sin φ·R[:, 2]."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot
    q0, q1, q2, l0, l1, l2 = joint_and_leg(rot, pos, plat, base, h0, i)
    inv = 1.0 / math.sqrt(l0 * l0 + l1 * l1 + l2 * l2)
    m0 = (q1 * l2 - q2 * l1) * inv
    m1 = (q2 * l0 - q0 * l2) * inv
    m2 = (q0 * l1 - q1 * l0) * inv
    speed = (l0 * vel[0] + l1 * vel[1] + l2 * vel[2]) * inv + omega[0] * m0 + omega[1] * m1 + omega[2] * m2
    gain_roll = r00 * m0 + r10 * m1 + r20 * m2
    gain_pitch = cr * (r01 * m0 + r11 * m1 + r21 * m2) - sr * (r02 * m0 + r12 * m1 + r22 * m2)
    return speed, gain_pitch, gain_roll


STEPS = (rotation_of, joint_and_leg, leg_step, leg_speed_tilt_gains)
