"""The frames of a log read through a profile: earth-frame input turned into the vehicle frame
by a heading or a quaternion, and the whole-log decisions on gravity and levelling
(docs/input-profiles.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mca_cli.conventions import G, heading_rotation, matrix_from_quaternion, rotation_onto_z
from mca_cli.errors import InputError


def earth_to_vehicle(o, vals, src) -> np.ndarray:
    """(n, 3, 3) rotations vehicle -> earth from a heading or quaternion; rows as read."""
    if o.heading is not None:
        psi = vals[o.heading.key]
        if o.convention == "compass":
            psi = np.pi / 2 - psi
        return heading_rotation(psi)
    w, x, y, z = (vals[q.key] for q in o.quaternion)
    norm = np.sqrt(w * w + x * x + y * y + z * z)
    bad = ~(np.abs(norm - 1.0) <= 0.05)
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(src, f"quaternion columns ({o.quaternion[0].column} …)",
                         f"a quaternion of norm {norm[k]:.4g}; expected unit quaternions (w, x, y, z)")
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    return matrix_from_quaternion(w, x, y, z)


def level_and_check_gravity(p, scan, mapper, src: str) -> None:
    """After pass 1: the default form's gravity check, or the profile's note, levelling rotation
    (scan.rotation) and gravity check."""
    mean = scan.mean_accel
    if p is None:
        if abs(mean[2]) > 0.5 * G:
            raise InputError(src, "column 'az'",
                             f"mean is {mean[2]:.2f} m/s², so gravity looks included; expected gravity "
                             f"excluded (a vehicle at rest logs 0, 0, 0): subtract g or read the log "
                             f"with a profile that says gravity_included: true")
        return
    scan.notes.insert(0, f"read with input profile '{p.name}' ({Path(p.source).name})")
    if p.level == "mean_gravity":
        rot, angle_deg = rotation_onto_z(mean)
        scan.rotation = rot
        mean = rot @ mean
        scan.notes.append(f"levelled by the mean gravity direction: rotated {angle_deg:.2f} deg so the mean "
                          f"specific force ({scan.mean_accel[0]:.3f}, {scan.mean_accel[1]:.3f}, "
                          f"{scan.mean_accel[2]:.3f}) m/s² points along +z (assumes the drive's mean "
                          f"longitudinal and lateral acceleration are near zero; mount yaw cannot be "
                          f"corrected this way: use mount.yaw_deg)")
    if p.gravity_included:
        mean_up = float(mean[2])
        if p.frame == "earth":
            mean_up = mapper.up_sum / max(mapper.up_n, 1)
        z = p.accel[2]
        if mean_up < 0.5 * G:
            raise InputError(src, f"column '{z.column}' ({z.key})",
                             f"with gravity included the mean vertical specific force after mapping is "
                             f"{mean_up:.2f} m/s²; expected about +{G:.2f} along +z (up): check the "
                             f"sign of {z.key} in profile {p.source}")
        scan.notes.append(f"gravity removed: g = {G} m/s² subtracted from az (mean vertical specific "
                          f"force was {mean_up:.3f} m/s², so az keeps a mean of {mean_up - G:+.3f} m/s²)")
