"""Frames, attitude and gravity (docs/conventions.md), as array functions.

ISO 8855 frames: x forward, y left, z up. Attitude (roll φ, pitch θ, yaw ψ) with
R = Rz(ψ)·Ry(θ)·Rx(φ) mapping platform-frame vectors into the base frame. Positive
pitch is nose down and positive roll right side down (right-hand rule about y and x).
"""

from __future__ import annotations

import numpy as np

G = 9.80665  # [m/s²] standard gravity
GRAVITY_BASE = np.array([0.0, 0.0, -G])  # g_vec in the base frame [m/s²]


def specific_force(accel_mps2) -> np.ndarray:
    """f = a − g_vec: (n, 3) acceleration without gravity [m/s²] → specific force (rest: 0, 0, +g)."""
    return np.asarray(accel_mps2, dtype=float) + np.array([0.0, 0.0, G])


def base_from_platform(roll, pitch, yaw) -> np.ndarray:
    """Rotation matrices R = Rz·Ry·Rx for angles of shape (n,) [rad] → (n, 3, 3)."""
    roll, pitch, yaw = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (roll, pitch, yaw))
    cf, sf = np.cos(roll), np.sin(roll)
    ct, st = np.cos(pitch), np.sin(pitch)
    cp, sp = np.cos(yaw), np.sin(yaw)
    r = np.empty(roll.shape + (3, 3))
    r[:, 0, 0] = cp * ct
    r[:, 0, 1] = cp * st * sf - sp * cf
    r[:, 0, 2] = cp * st * cf + sp * sf
    r[:, 1, 0] = sp * ct
    r[:, 1, 1] = sp * st * sf + cp * cf
    r[:, 1, 2] = sp * st * cf - cp * sf
    r[:, 2, 0] = -st
    r[:, 2, 1] = ct * sf
    r[:, 2, 2] = ct * cf
    return r


def body_rate_from_euler_rate(roll, pitch, euler_rate) -> np.ndarray:
    """Body angular rate (p, q, r) from Euler-angle rates for R = Rz·Ry·Rx.

    roll, pitch : (n,) [rad]; euler_rate : (n, 3) (φ̇, θ̇, ψ̇) [rad/s] → (n, 3) [rad/s].
    """
    cf, sf = np.cos(roll), np.sin(roll)
    ct, st = np.cos(pitch), np.sin(pitch)
    d = np.asarray(euler_rate, dtype=float)
    p = d[:, 0] - st * d[:, 2]
    q = cf * d[:, 1] + sf * ct * d[:, 2]
    r = -sf * d[:, 1] + cf * ct * d[:, 2]
    return np.stack([p, q, r], axis=1)
