"""The workspace table against hand computation, and `mca workspace`.

The single-DOF limits of a symmetric hexapod are solved here in closed form, leg by leg (a
quadratic for a translation, a cosine for yaw), independently of core/workspace's march and
bisection; velocities from finite differences of leg lengths computed in these tests."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hexapods import random_hexapod
from mca_cli.cli import main
from mca_cli.config import defaults
from mca_cli.config.geometry import load_geometry
from mca_cli.core import workspace as W


def legs(geo, pose):
    """Leg lengths written out here: R = Rz·Ry·Rx, l_i = r + R·p_i − b_i."""
    x, y, z, phi, th, psi = pose
    cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th), math.cos(psi), math.sin(psi)
    r = np.array([[cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
                  [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
                  [-st, ct * sf, ct * cf]])
    pts = geo.platform_joints_m @ r.T + np.array([x, y, geo.neutral_height_m + z]) - geo.base_joints_m
    return np.linalg.norm(pts, axis=1)


def translation_limit(geo, axis: int, sign: float) -> float:
    """Smallest q > 0 at which some leg, moved by sign·q along `axis`, reaches a length limit:
    |d + sign·q·ê|² = L² for each leg and each limit L, a quadratic in q."""
    d = geo.platform_joints_m + np.array([0, 0, geo.neutral_height_m]) - geo.base_joints_m
    roots = []
    for di in d:
        a_lin = sign * di[axis]
        c0 = float(di @ di)
        for lim in (geo.min_length_m, geo.max_length_m):
            disc = a_lin ** 2 - (c0 - lim ** 2)
            if disc >= 0:
                roots += [q for q in (-a_lin - math.sqrt(disc), -a_lin + math.sqrt(disc)) if q > 1e-12]
    return min(roots)


def yaw_limit(geo, sign: float) -> float:
    """Smallest ψ > 0 where a leg reaches a limit: |R(ψ)p − b|² + h² = L² gives
    cos(θp + ψ − θb) = (|p|² + |b|² + h² − L²)/(2|p||b|) for joints on circles at z = 0."""
    out = []
    h = geo.neutral_height_m
    for p, b in zip(geo.platform_joints_m, geo.base_joints_m):
        rp, rb = np.hypot(p[0], p[1]), np.hypot(b[0], b[1])
        ap, ab = math.atan2(p[1], p[0]), math.atan2(b[1], b[0])
        for lim in (geo.min_length_m, geo.max_length_m):
            c = (rp ** 2 + rb ** 2 + h ** 2 - lim ** 2) / (2 * rp * rb)
            if abs(c) <= 1:
                for base_angle in (math.acos(c), -math.acos(c)):
                    psi = (base_angle - (ap - ab)) * sign
                    psi = (psi + 2 * math.pi) % (2 * math.pi)
                    out.append(psi)
    return min(q for q in out if q > 1e-12)


@pytest.fixture(scope="module")
def shipped():
    return load_geometry(defaults.geometry_path())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_single_dof_limits_match_closed_form(shipped, seed):
    geo = shipped if seed == 0 else random_hexapod(np.random.default_rng(seed))
    ws = W.workspace(geo)
    for axis in range(3):
        assert ws.excursion_pos[axis] == pytest.approx(translation_limit(geo, axis, +1.0), abs=1e-7)
        assert ws.excursion_neg[axis] == pytest.approx(translation_limit(geo, axis, -1.0), abs=1e-7)
    assert ws.excursion_pos[5] == pytest.approx(yaw_limit(geo, +1.0), abs=1e-7)
    assert ws.excursion_neg[5] == pytest.approx(yaw_limit(geo, -1.0), abs=1e-7)
    # roll and pitch: at the limit one leg sits on its stroke end, just inside all are within
    for d in (3, 4):
        for sign, q in ((1, ws.excursion_pos[d]), (-1, ws.excursion_neg[d])):
            pose = np.zeros(6)
            pose[d] = sign * q
            lengths = legs(geo, pose)
            assert min(abs(lengths - geo.max_length_m).min(), abs(lengths - geo.min_length_m).min()) < 1e-7
            pose[d] = sign * (q - 1e-4)
            lengths = legs(geo, pose)
            assert np.all((lengths > geo.min_length_m) & (lengths < geo.max_length_m))


def test_shipped_symmetric_hexapod_sway_and_heave(shipped):
    """The shipped geometry is symmetric about x: sway is the same both ways; heave up stops at
    max_length with every leg equal: √(L_max² − ρ²) − h0 with ρ the joints' horizontal offset."""
    ws = W.workspace(shipped)
    assert ws.excursion_pos[1] == pytest.approx(ws.excursion_neg[1], abs=1e-9)
    d = shipped.platform_joints_m - shipped.base_joints_m
    rho = np.hypot(d[:, 0], d[:, 1])
    assert np.ptp(rho) < 1e-9
    up = math.sqrt(shipped.max_length_m ** 2 - rho[0] ** 2) - shipped.neutral_height_m
    down = shipped.neutral_height_m - math.sqrt(shipped.min_length_m ** 2 - rho[0] ** 2)
    assert ws.excursion_pos[2] == pytest.approx(up, abs=1e-9)
    assert ws.excursion_neg[2] == pytest.approx(down, abs=1e-9)


def test_velocity_limits_from_finite_differences(shipped):
    ws = W.workspace(shipped)
    h = 1e-6
    for d in range(6):
        pose = np.zeros(6)
        pose[d] = h
        rate = (legs(shipped, pose) - legs(shipped, -pose)) / (2 * h)
        assert ws.velocity[d] == pytest.approx(shipped.max_velocity_mps / np.abs(rate).max(), rel=1e-6)


@pytest.mark.parametrize("seed", [3, 4])
def test_box_excursion_bounds_every_pose_in_the_box(seed):
    rng = np.random.default_rng(seed)
    geo = random_hexapod(rng)
    th = rng.uniform(0, 0.3, 3) * geo.stroke_m
    rh = np.radians(rng.uniform(0, 8, 3))
    bound = W.box_excursion(geo, th, rh)
    poses = np.concatenate([rng.uniform(-th, th, (4000, 3)), rng.uniform(-rh, rh, (4000, 3))], axis=1)
    corners = np.array(np.meshgrid(*[[-1, 1]] * 6, indexing="ij")).reshape(6, -1).T * np.concatenate([th, rh])
    worst = max(np.abs(legs(geo, p) - geo.mid_length_m).max() for p in np.concatenate([poses, corners]))
    worst /= 0.5 * geo.stroke_m
    assert worst <= bound + 1e-9
    assert bound - worst < 0.02, "the bound is tight: its poses are in the box"


def test_held_tilt_keeps_the_reserve_and_is_the_largest(shipped):
    t = W.held_tilt_limit(shipped, excursion=0.8)
    grid = np.linspace(-1, 1, 41)

    def worst(angle):
        return max(np.abs(legs(shipped, (0, 0, 0, a * angle, b * angle, 0)) - shipped.mid_length_m).max()
                   for a in grid for b in grid) / (0.5 * shipped.stroke_m)

    assert worst(t) <= 0.8 + 1e-6
    assert worst(1.02 * t) > 0.8


def test_workspace_command_writes_table_json_and_plot(tmp_path, capsys):
    out = tmp_path / "ws"
    assert main(["workspace", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["workspace.json", "workspace.md", "workspace.png"]
    data = json.loads((out / "workspace.json").read_text())
    ws = W.workspace(load_geometry(defaults.geometry_path()))
    assert data["dof"]["heave"]["positive_mm"] == pytest.approx(1e3 * ws.excursion_pos[2], abs=1e-3)
    assert data["dof"]["yaw"]["velocity_degps"] == pytest.approx(math.degrees(ws.velocity[5]), abs=1e-3)
    md = (out / "workspace.md").read_text()
    assert "| surge |" in md and "held" in md
    assert main(["workspace", "--out", str(tmp_path / "bad"), "--plot-format", "xyz"]) == 2
    assert not (tmp_path / "bad").exists()
