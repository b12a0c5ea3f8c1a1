"""Kinematics reference model (docs/conventions.md, docs/algorithm.md) against a published test vector, hand
computation, scipy's rotations and finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mca_cli.conventions import base_from_platform, body_rate_from_euler_rate
from mca_cli.config.geometry import geometry_from_mapping
from mca_cli.core.kinematics import leg_lengths, leg_vectors, leg_velocities, normalised_excursion

BASE_DEG = [350, 10, 110, 130, 230, 250]
PLAT_DEG = [310, 50, 70, 170, 190, 290]


def _geometry(neutral_height=1.0, lmin=1.05, lmax=1.45):
    return geometry_from_mapping({
        "name": "test-vector",
        "base_joints": {"radius": 1.2, "angles_deg": BASE_DEG, "z": 0.0},
        "platform_joints": {"radius": 0.8, "angles_deg": PLAT_DEG, "z": 0.0},
        "neutral_height": neutral_height,
        "actuator": {"min_length": lmin, "max_length": lmax, "max_velocity": 0.5},
    }, "test-vector.yaml")


# ------------------------------------------------------------------- test vector


def test_neutral_legs_test_vector():
    geo = _geometry(1.0)
    legs = leg_lengths(np.zeros((1, 6)), geo)[0]
    # By hand: every base joint is paired with a platform joint 40 deg away, so the
    # horizontal distance is sqrt(1.2² + 0.8² − 2·1.2·0.8·cos 40°); height 1.0.
    d2 = 1.2 ** 2 + 0.8 ** 2 - 2 * 1.2 * 0.8 * math.cos(math.radians(40))
    assert math.sqrt(d2 + 1.0) == pytest.approx(1.268540, abs=1e-6)
    np.testing.assert_allclose(legs, 1.268540, atol=1e-6)


def test_displaced_pose_test_vector():
    geo = _geometry(1.0)
    # MRP at (0.1, −0.05, 1.05) m: pose z is the displacement from neutral_height 1.0.
    pose = np.array([[0.1, -0.05, 0.05, math.radians(5), math.radians(-3), math.radians(10)]])
    legs = leg_lengths(pose, geo)[0]
    expected = [1.179321, 1.390202, 1.359569, 1.409833, 1.167822, 1.407799]
    np.testing.assert_allclose(legs, expected, atol=1e-6)


def test_leg_vectors_by_hand_for_one_leg():
    geo = _geometry(1.0)
    roll, pitch, yaw = 0.2, -0.1, 0.3
    pose = np.array([[0.02, 0.03, -0.04, roll, pitch, yaw]])
    vec = leg_vectors(pose, geo)[0]
    r = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
    for i in range(6):
        a, b = math.radians(BASE_DEG[i]), math.radians(PLAT_DEG[i])
        s_u = np.array([1.2 * math.cos(a), 1.2 * math.sin(a), 0.0])
        s_o = np.array([0.8 * math.cos(b), 0.8 * math.sin(b), 0.0])
        expected = -s_u + np.array([0.02, 0.03, 1.0 - 0.04]) + r @ s_o
        np.testing.assert_allclose(vec[i], expected, atol=1e-12)


def test_normalised_excursion_by_hand():
    geo = _geometry(1.0, lmin=1.0, lmax=1.5)   # mid 1.25, half stroke 0.25
    e = normalised_excursion(np.array([[1.0, 1.5, 1.25, 1.3, 1.125, 1.6]]), geo)
    np.testing.assert_allclose(e, [[-1.0, 1.0, 0.0, 0.2, -0.5, 1.4]], atol=1e-12)


# ------------------------------------------------------------------- rotations


def test_base_from_platform_matches_scipy_and_is_orthonormal():
    rng = np.random.default_rng(11)
    n = 200
    roll = rng.uniform(-1.2, 1.2, n)
    pitch = rng.uniform(-1.2, 1.2, n)
    yaw = rng.uniform(-math.pi, math.pi, n)
    r = base_from_platform(roll, pitch, yaw)
    assert r.shape == (n, 3, 3)
    ref = Rotation.from_euler("ZYX", np.stack([yaw, pitch, roll], axis=1)).as_matrix()
    np.testing.assert_allclose(r, ref, atol=1e-12)
    eye = np.einsum("nji,njk->nik", r, r)
    np.testing.assert_allclose(eye, np.broadcast_to(np.eye(3), eye.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)


def test_sign_conventions_pitch_nose_down_roll_right_down():
    a = math.radians(10)
    r_pitch = base_from_platform([0.0], [a], [0.0])[0]
    # positive pitch = nose down: the platform x axis (forward) points below the base plane
    assert r_pitch[2, 0] < 0
    assert r_pitch[2, 0] == pytest.approx(-math.sin(a), abs=1e-15)
    r_roll = base_from_platform([a], [0.0], [0.0])[0]
    # positive roll = right side down: the platform y axis (left) points up, −y (right) down
    assert r_roll[2, 1] > 0
    assert r_roll[2, 1] == pytest.approx(math.sin(a), abs=1e-15)
    r_yaw = base_from_platform([0.0], [0.0], [a])[0]
    # positive yaw = nose to the left (z up): x axis gets a positive base-y component
    assert r_yaw[1, 0] == pytest.approx(math.sin(a), abs=1e-15)


def test_sign_conventions_through_the_legs():
    geo = _geometry(1.0)
    a = math.radians(5)
    # platform joint z in the base frame = leg vector z + base joint z (= 0 here)
    z_pitch = leg_vectors(np.array([[0, 0, 0, 0.0, a, 0.0]]), geo)[0][:, 2]
    front = geo.platform_joints_m[:, 0] > 0
    assert np.all(z_pitch[front] < 1.0) and np.all(z_pitch[~front] > 1.0)
    z_roll = leg_vectors(np.array([[0, 0, 0, a, 0.0, 0.0]]), geo)[0][:, 2]
    right = geo.platform_joints_m[:, 1] < -1e-9
    left = geo.platform_joints_m[:, 1] > 1e-9
    assert np.all(z_roll[right] < 1.0) and np.all(z_roll[left] > 1.0)


# ------------------------------------------------------------------- velocities


def _trajectory(t, rng_coeffs):
    """A smooth pose trajectory and its analytic time derivative."""
    amp, freq, phase = rng_coeffs
    pose = amp * np.sin(2 * np.pi * freq * t[:, None] + phase)
    dpose = amp * 2 * np.pi * freq * np.cos(2 * np.pi * freq * t[:, None] + phase)
    return pose, dpose


def _omega_base_from_rotations(pose_fn, t, dt=1e-6):
    """Base-frame angular velocity from R(t+dt)·R(t−dt)ᵀ (scipy), independent of the
    Euler-rate formulas."""
    pm, pp = pose_fn(t - dt), pose_fn(t + dt)
    rm = Rotation.from_euler("ZYX", pm[:, [5, 4, 3]])
    rp = Rotation.from_euler("ZYX", pp[:, [5, 4, 3]])
    return (rp * rm.inv()).as_rotvec() / (2 * dt)


def test_leg_velocities_equal_finite_difference_of_lengths():
    geo = _geometry(1.0)
    rng = np.random.default_rng(3)
    coeffs = (np.array([0.1, 0.1, 0.08, 0.2, 0.2, 0.3]) * rng.uniform(0.3, 1.0, 6),
              rng.uniform(0.1, 1.5, 6), rng.uniform(0, 2 * np.pi, 6))
    t = np.linspace(0.0, 5.0, 101)

    def pose_fn(tt):
        return _trajectory(tt, coeffs)[0]

    pose, dpose = _trajectory(t, coeffs)
    omega = _omega_base_from_rotations(pose_fn, t)
    ldot = leg_velocities(pose, dpose[:, :3], omega, geo)
    h = 1e-6
    fd = (leg_lengths(pose_fn(t + h), geo) - leg_lengths(pose_fn(t - h), geo)) / (2 * h)
    assert np.max(np.abs(fd)) > 0.05   # the trajectory really moves the legs
    np.testing.assert_allclose(ldot, fd, atol=1e-7)


def test_body_rate_from_euler_rate_matches_rotation_derivative():
    rng = np.random.default_rng(5)
    coeffs = (np.array([0, 0, 0, 0.4, 0.4, 1.0]), rng.uniform(0.1, 1.0, 6), rng.uniform(0, 2 * np.pi, 6))
    t = np.linspace(0.0, 4.0, 41)

    def pose_fn(tt):
        return _trajectory(tt, coeffs)[0]

    pose, dpose = _trajectory(t, coeffs)
    omega_base = _omega_base_from_rotations(pose_fn, t)
    r = Rotation.from_euler("ZYX", pose[:, [5, 4, 3]]).as_matrix()
    omega_body = np.einsum("nji,nj->ni", r, omega_base)   # Rᵀ ω
    got = body_rate_from_euler_rate(pose[:, 3], pose[:, 4], dpose[:, 3:])
    np.testing.assert_allclose(got, omega_body, atol=1e-7)
