"""The real logs in their loggers' own formats through the shipped input profiles, with the
real command: the drive `mca` replays equals the converted sample drive in sample_drives/
(read in the default form and resampled the same way)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow.csv as pacsv
import pytest

from mca_cli.cli import main
from mca_cli.io.drive import read_drive
from mca_cli.io.resample import resample_drive

ROOT = Path(__file__).resolve().parents[1]
RAW = ROOT / "tests" / "data" / "raw"
LOGS = {
    "comma2k19_highway": "imu_derived.csv",
    "racekeeper_mettet_r8": "sample_output.csv",
    "krp_kart_essay": "Logdata Essay mini60 2023-10-31.csv",
}


@pytest.mark.parametrize("name", sorted(LOGS))
def test_raw_log_through_its_profile(tmp_path, name):
    out = tmp_path / "out"
    log = RAW / name / LOGS[name]
    profile = ROOT / "configs" / "profiles" / f"{name}.yaml"
    assert main(["replay", str(log), "--profile", str(profile), "--format", "csv", "--out", str(out),
                 "-q", "--no-plots", "--algorithm", "adaptive"]) == 0
    traces = pacsv.read_csv(out / "traces.csv")
    sample = resample_drive(read_drive(ROOT / "sample_drives" / f"{name}.csv"), 100.0)
    np.testing.assert_allclose(traces["time"].to_numpy(), sample.time_s, atol=1e-6)
    for i, axis in enumerate("xyz"):
        np.testing.assert_allclose(traces[f"veh_f{axis}"].to_numpy() - (9.80665 if axis == "z" else 0.0),
                                   sample.accel_mps2[:, i], rtol=1e-6, atol=1e-6)  # the samples keep 9 digits
        np.testing.assert_allclose(traces[f"veh_w{axis}"].to_numpy(), sample.omega_radps[:, i], rtol=1e-6, atol=1e-7)
    lengths = np.column_stack([traces[f"l{i}"].to_numpy() for i in range(1, 7)])
    assert np.all((lengths > 1.05) & (lengths < 1.45)), "adaptive keeps the shipped stroke on every real log"
