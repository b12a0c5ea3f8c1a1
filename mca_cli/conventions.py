"""Frames, attitude and gravity (docs/conventions.md), as array functions; and the block size
every streamed stage shares.

ISO 8855 frames: x forward, y left, z up. Attitude (roll φ, pitch θ, yaw ψ) with
R = Rz(ψ)·Ry(θ)·Rx(φ) mapping platform-frame vectors into the base frame. Positive
pitch is nose down and positive roll right side down (right-hand rule about y and x).

`rotation_entries` and `euler_rate_entries` hold the two formulas once. They are plain
arithmetic on the angles' cosines and sines, so the same function serves arrays (numpy) and
the compiled kernel's scalars (numba compiles them where the kernel calls them).
"""

from __future__ import annotations

import numpy as np

G = 9.80665  # [m/s²] standard gravity

# Samples per block of every streamed stage (reading, engine, sinks): large enough that the
# per-block cost vanishes, small enough that a few blocks of every channel stay a few MB.
BLOCK_SAMPLES = 65536


def specific_force(accel_mps2) -> np.ndarray:
    """f = a − g_vec: (n, 3) acceleration without gravity [m/s²] → specific force (rest: 0, 0, +g)."""
    return np.asarray(accel_mps2, dtype=float) + np.array([0.0, 0.0, G])


def rotation_entries(cf, sf, ct, st, cp, sp):
    """The nine entries of R = Rz(ψ)·Ry(θ)·Rx(φ), row by row, from cos and sin of roll φ (cf,
    sf), pitch θ (ct, st) and yaw ψ (cp, sp): scalars or arrays of one shape."""
    return (cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf,
            sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf,
            -st, ct * sf, ct * cf)


def base_from_platform(roll, pitch, yaw) -> np.ndarray:
    """Rotation matrices R = Rz·Ry·Rx for angles of shape (n,) [rad] → (n, 3, 3)."""
    roll, pitch, yaw = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (roll, pitch, yaw))
    entries = rotation_entries(np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw))
    r = np.empty(roll.shape + (3, 3))
    for k, value in enumerate(entries):
        r[:, k // 3, k % 3] = value
    return r


def euler_rate_entries(cf, sf, ct, st):
    """The entries of E, ω_body = E·(φ̇, θ̇, ψ̇) for R = Rz·Ry·Rx, that are not 0 or 1:
    E = [[1, 0, e02], [0, e11, e12], [0, e21, e22]] → (e02, e11, e12, e21, e22), from cos and
    sin of roll (cf, sf) and pitch (ct, st); scalars or arrays."""
    return -st, cf, sf * ct, -sf, cf * ct


def body_rate(cf, sf, ct, st, droll, dpitch, dyaw):
    """Body angular rate (p, q, r) [rad/s] = E·(φ̇, θ̇, ψ̇) (`euler_rate_entries`), for scalars
    or arrays of one shape."""
    e02, e11, e12, e21, e22 = euler_rate_entries(cf, sf, ct, st)
    return droll + e02 * dyaw, e11 * dpitch + e12 * dyaw, e21 * dpitch + e22 * dyaw


def body_rate_from_euler_rate(roll, pitch, euler_rate) -> np.ndarray:
    """Body angular rate (p, q, r) from Euler-angle rates for R = Rz·Ry·Rx.

    roll, pitch : (n,) [rad]; euler_rate : (n, 3) (φ̇, θ̇, ψ̇) [rad/s] → (n, 3) [rad/s].
    """
    d = np.asarray(euler_rate, dtype=float)
    p, q, r = body_rate(np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), d[:, 0], d[:, 1], d[:, 2])
    return np.stack([p, q, r], axis=1)


def heading_rotation(yaw) -> np.ndarray:
    """Rotations about z by yaw (n,) [rad] (R = Rz(ψ), vehicle → earth for a level vehicle)
    → (n, 3, 3)."""
    yaw = np.atleast_1d(np.asarray(yaw, dtype=float))
    zero = np.zeros_like(yaw)
    return base_from_platform(zero, zero, yaw)


def matrix_from_quaternion(w, x, y, z) -> np.ndarray:
    """Rotation matrices of unit quaternions (w, x, y, z), each (n,) → (n, 3, 3)."""
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                     np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                     np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], 1)


def rotation_onto_z(vector: np.ndarray) -> tuple[np.ndarray, float]:
    """The smallest rotation taking `vector` (3,) onto +z: (R (3, 3), angle [deg]) (Rodrigues);
    a drive's mean specific force onto +z levels a tilted mount."""
    u = vector / np.linalg.norm(vector)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(u, z)
    s, c = np.linalg.norm(axis), float(np.dot(u, z))
    if s < 1e-12:
        return (np.eye(3), 0.0) if c > 0 else (np.diag([1.0, -1.0, -1.0]), 180.0)
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - c) * (kx @ kx), float(np.degrees(np.arctan2(s, c)))


# compiled into the kernel's loop (kernel.build_kernel)
STEPS = (rotation_entries, euler_rate_entries, body_rate)
