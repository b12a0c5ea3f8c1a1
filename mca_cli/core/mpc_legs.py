"""The legs of many poses at once, compiled (core/jit.py): lengths, their Jacobian by the pose
and the leg velocities of a pose rate. The same numbers as pose_partials.legs_and_jacobian and
its Jacobian times the rate (tests/test_mpc.py holds them to each other); the controller needs them at a
few dozen points and at every output sample of a plan, every step, where numpy's overhead on
such small arrays was most of their time (docs/mpc.md, "Real time").
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from mca_cli.config.geometry import Geometry


def legs_loop(poses, rates, plat, base, h0, length, jac, ldot):
    """Per pose n and leg i: |l_i|, ∂|l_i|/∂pose and ∂|l_i|/∂pose·rate, l_i = R·p_i + t + h0·e_z − b_i
    with R = Rz(ψ)·Ry(θ)·Rx(φ) (conventions.rotation_entries, written out for the compiler)."""
    for n in range(poses.shape[0]):
        cf, sf = math.cos(poses[n, 3]), math.sin(poses[n, 3])
        ct, st = math.cos(poses[n, 4]), math.sin(poses[n, 4])
        cp, sp = math.cos(poses[n, 5]), math.sin(poses[n, 5])
        r00, r01, r02 = cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf
        r10, r11, r12 = sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf
        r20, r21, r22 = -st, ct * sf, ct * cf
        for i in range(6):
            px, py, pz = plat[i, 0], plat[i, 1], plat[i, 2]
            rp0 = r00 * px + r01 * py + r02 * pz
            rp1 = r10 * px + r11 * py + r12 * pz
            rp2 = r20 * px + r21 * py + r22 * pz
            l0 = rp0 + poses[n, 0] - base[i, 0]
            l1 = rp1 + poses[n, 1] - base[i, 1]
            l2 = rp2 + poses[n, 2] + h0[0] - base[i, 2]
            li = math.sqrt(l0 * l0 + l1 * l1 + l2 * l2)
            u0, u1, u2 = l0 / li, l1 / li, l2 / li
            # ∂R/∂φ·p (R's columns 1, 2 turned), ∂R/∂θ·p, ∂R/∂ψ·p (R·p's rows 0, 1 turned)
            a = u0 * (r02 * py - r01 * pz) + u1 * (r12 * py - r11 * pz) + u2 * (r22 * py - r21 * pz)
            b = (u0 * cp * (-st * px + ct * sf * py + ct * cf * pz) + u1 * sp * (-st * px + ct * sf * py + ct * cf * pz)
                 + u2 * (-ct * px - st * sf * py - st * cf * pz))
            c = -u0 * rp1 + u1 * rp0
            jac[n, i, 0], jac[n, i, 1], jac[n, i, 2] = u0, u1, u2
            jac[n, i, 3], jac[n, i, 4], jac[n, i, 5] = a, b, c
            length[n, i] = li
            ldot[n, i] = (u0 * rates[n, 0] + u1 * rates[n, 1] + u2 * rates[n, 2] + a * rates[n, 3] + b * rates[n, 4]
                          + c * rates[n, 5])


@lru_cache(maxsize=None)
def compiled():
    """The compiled loop (loaded from numba's cache after the first process): the controller
    asks for it when it is made, so that loading it is not counted as a step."""
    from mca_cli.core.jit import compile_loop

    return compile_loop(legs_loop, ("in f8 2", "in f8 2", "in f8 2", "in f8 2", "in f8 1", "out f8 2", "out f8 3",
                                    "out f8 2"), nogil=True, error_model="numpy")


def legs(poses: np.ndarray, rates: np.ndarray, geometry: Geometry):
    """|l_i| (n, 6), ∂|l_i|/∂pose (n, 6, 6) and d|l_i|/dt (n, 6) for poses and pose rates (n, 6)."""
    n = poses.shape[0]
    length, jac, ldot = np.empty((n, 6)), np.empty((n, 6, 6)), np.empty((n, 6))
    compiled()(np.ascontiguousarray(poses, dtype=float), np.ascontiguousarray(rates, dtype=float),
                np.ascontiguousarray(geometry.platform_joints_m, dtype=float),
                np.ascontiguousarray(geometry.base_joints_m, dtype=float),
                np.array([geometry.neutral_height_m]), length, jac, ldot)
    return length, jac, ldot
