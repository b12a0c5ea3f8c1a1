"""The pose's kinematics with their partial derivatives, for the optimisers (optimal, mpc):
R = Rz(ψ)·Ry(θ)·Rx(φ) and ∂R, the Euler-rate matrix E and ∂E, the leg lengths and their
Jacobian, and the cues of a trajectory (docs/optimal.md, docs/mpc.md). Pure numpy.
"""

from __future__ import annotations

import numpy as np

from mca_cli.config.geometry import Geometry
from mca_cli.conventions import (G, base_from_platform, body_rate_from_euler_rate, euler_rate_entries,
                                 rotation_entries)

GZ = np.array([0.0, 0.0, G])


def rotation_and_partials(angles: np.ndarray) -> np.ndarray:
    """R = Rz(ψ)·Ry(θ)·Rx(φ) and ∂R/∂φ, ∂R/∂θ, ∂R/∂ψ for angles (n, 3) → (4, n, 3, 3)."""
    (cf, ct, cp), (sf, st, sp) = np.cos(angles).T, np.sin(angles).T
    out = np.zeros((4, angles.shape[0], 3, 3))
    R, dF, dT, dP = out
    (R[:, 0, 0], R[:, 0, 1], R[:, 0, 2], R[:, 1, 0], R[:, 1, 1], R[:, 1, 2],
     R[:, 2, 0], R[:, 2, 1], R[:, 2, 2]) = rotation_entries(cf, sf, ct, st, cp, sp)
    dF[:, :, 1], dF[:, :, 2] = R[:, :, 2], -R[:, :, 1]          # R·∂Rx/∂φ: columns 1, 2 turned
    dT[:, 0, 0], dT[:, 0, 1], dT[:, 0, 2] = -cp * st, cp * ct * sf, cp * ct * cf
    dT[:, 1, 0], dT[:, 1, 1], dT[:, 1, 2] = -sp * st, sp * ct * sf, sp * ct * cf
    dT[:, 2, 0], dT[:, 2, 1], dT[:, 2, 2] = -ct, -st * sf, -st * cf
    dP[:, 0], dP[:, 1] = -R[:, 1], R[:, 0]                      # ∂Rz/∂ψ·…: rows 0, 1 turned
    return out


def euler_matrix_and_partials(roll: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """E with ω_body = E·(φ̇, θ̇, ψ̇) (as conventions.body_rate_from_euler_rate), ∂E/∂φ, ∂E/∂θ."""
    cf, sf, ct, st = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    E = np.zeros((3, roll.shape[0], 3, 3))
    E[0, :, 0, 0] = 1.0
    E[0, :, 0, 2], E[0, :, 1, 1], E[0, :, 1, 2], E[0, :, 2, 1], E[0, :, 2, 2] = euler_rate_entries(cf, sf, ct, st)
    E[1, :, 1, 1], E[1, :, 1, 2], E[1, :, 2, 1], E[1, :, 2, 2] = -sf, cf * ct, -cf, -sf * ct
    E[2, :, 0, 2], E[2, :, 1, 2], E[2, :, 2, 2] = -ct, -sf * st, -cf * st
    return E


def legs_and_jacobian(poses: np.ndarray, geometry: Geometry):
    """|l_i| (n, 6) and ∂|l_i|/∂pose (n, 6, 6) for poses (n, 6)."""
    rp = rotation_and_partials(poses[:, 3:]) @ geometry.platform_joints_m.T   # R·p_i and ∂: (4, n, 3, 6)
    legs = rp[0] + (poses[:, :3] + np.array([0.0, 0.0, geometry.neutral_height_m]))[:, :, None]
    legs -= geometry.base_joints_m.T
    length = np.sqrt(np.einsum("nik,nik->nk", legs, legs))
    unit = legs / length[:, None, :]
    jac = np.empty(length.shape + (6,))
    jac[..., :3] = unit.transpose(0, 2, 1)
    jac[..., 3:] = np.einsum("nik,jnik->nkj", unit, rp[1:])
    return length, jac


def cues(pose: np.ndarray, rate: np.ndarray, accel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Simulator specific force and angular rate (platform frame) of a trajectory given by its
    pose, pose rate and pose acceleration (n, 6) each: f = Rᵀ(a − g_vec), ω = E·Euler rate."""
    r = base_from_platform(pose[:, 3], pose[:, 4], pose[:, 5])
    f = np.einsum("nji,nj->ni", r, accel[:, :3] + GZ)
    return f, body_rate_from_euler_rate(pose[:, 3], pose[:, 4], rate[:, 3:])

