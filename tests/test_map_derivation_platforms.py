"""The derived map on platforms of unusual shapes and speeds: slow actuators on real drives, wide,
compact and wide-spread platforms, a token platform and one that gets no map (issue 10). Apart
from tests/test_map_derivation.py so that the two files' derivations run on two test workers.

Limits are checked with leg lengths computed in these tests from the commanded pose
(hexapods.leg_lengths_independent), not with the kernel's own lengths.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hexapods import hexapod_mapping, outside, random_hexapod
from mca_cli.config.loaded_setup import load_setup
from mca_cli.core.engine import Engine
from mca_cli.core.map_derivation import derive_map
from mca_cli.io.drive import read_drive
from mca_cli.io.resample import resample_drive
from tracklap import CarLimits, lap_drive

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def setup():
    return load_setup()


def test_slow_actuators_keep_their_velocity_on_real_drives(setup):
    """The shipped platform on 0.12 m/s actuators (a quarter of its own), with the map derived for
    it, on the Monza lap and the kart drive: no sample leaves a limit. A factor that falls fast on
    a held input is nearly a step of the high-passed input, whose velocity on slow actuators is a
    large share of max_velocity: at 5 per second instead of the default 2 these drives left
    max_velocity by up to 17 % (docs/algorithm.md, "One loop", step 6)."""
    geo = replace(setup.geometry, max_velocity_mps=0.12)
    smap, _ = derive_map(geo, setup.washout)
    for name in ("monza_qss_lap.csv", "krp_kart_essay.csv"):
        d = resample_drive(read_drive(ROOT / "sample_drives" / name), setup.washout.rate_hz)
        block = Engine(geo, setup.washout, smap, adaptive=True).step_block(d.accel_mps2, d.omega_radps)
        assert outside(geo, block, setup.washout.rate_hz) == (0, 0), name


def test_wide_and_compact_platforms(setup, test_drives):
    """The two shapes the old fixed map failed on: a wide platform (1 m radius on 0.3 m of
    stroke) and a compact rig (0.12 m of stroke); and a wide-spread platform with fast
    actuators (joints spread 37° on both rings, 0.74 m/s) on a 1.6 g lap besides."""
    rng = np.random.default_rng(5)
    lap = lap_drive(ROOT / "sample_drives" / "racelines" / "Spielberg.csv", CarLimits(mu=1.6), 100.0)
    drives = {**test_drives, "Spielberg 1.6 g": (lap.accel_mps2, lap.omega_radps)}
    for fixed in ({"stroke": 0.3, "base_radius": 1.0, "platform_ratio": 1.0},
                  {"stroke": 0.12, "base_radius": 0.5, "platform_ratio": 0.6},
                  {"base_spread": 37.0, "platform_spread": 37.0, "max_velocity": 0.74}):
        geo = random_hexapod(rng, **fixed)
        smap, _ = derive_map(geo, setup.washout)
        for name, (acc, om) in drives.items():
            block = Engine(geo, setup.washout, smap, adaptive=True).step_block(acc, om)
            assert outside(geo, block, 100.0) == (0, 0), (fixed, name)


def test_token_platform_is_named_and_impossible_one_refused(tmp_path):
    import yaml

    tiny = hexapod_mapping(np.random.default_rng(0), stroke=0.1, max_velocity=0.3, base_radius=1.0, platform_ratio=0.8)
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(tiny))
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-m", "mca_cli", "map", "generate", "--geometry", str(tmp_path / "tiny.yaml"),
                          "--out", str(tmp_path / "tiny_map.yaml"), "-q"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "token cue" in res.stderr and res.stderr.count("\n") == 1   # -q: the warning alone, no progress
    assert (tmp_path / "tiny_map.yaml").exists()
    # a well-conditioned platform (legs of about 1 m) with 1 cm of stroke: it holds no tilt
    flat = hexapod_mapping(np.random.default_rng(0), stroke=0.01, base_radius=1.0, platform_ratio=0.8,
                           leg_over_stroke=100)
    (tmp_path / "flat.yaml").write_text(yaml.safe_dump(flat))
    res = subprocess.run([sys.executable, "-m", "mca_cli", "map", "generate", "--geometry", str(tmp_path / "flat.yaml"),
                          "--out", str(tmp_path / "flat_map.yaml")], capture_output=True, text=True, timeout=300)
    assert res.returncode == 2
    assert res.stderr.startswith("mca: error:") and "no safe map" in res.stderr and res.stderr.count("\n") == 1
    assert not (tmp_path / "flat_map.yaml").exists()
