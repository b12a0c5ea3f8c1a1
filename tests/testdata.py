"""Fixtures shared by the numeric tests, written out here rather than read from configs/,
so that a change of the shipped defaults does not move the tests' reference cases."""

from mca_cli.config.geometry import geometry_from_mapping

# The design contract's hexapod with the neutral pose at mid-stroke (legs 1.250 m).
GEOMETRY = geometry_from_mapping({
    "base_joints": {"radius": 1.2, "angles_deg": [350, 10, 110, 130, 230, 250], "z": 0.0},
    "platform_joints": {"radius": 0.8, "angles_deg": [310, 50, 70, 170, 190, 290], "z": 0.0},
    "neutral_height": 0.9764,
    "actuator": {"min_length": 1.05, "max_length": 1.45, "max_velocity": 0.5},
}, "test-geometry.yaml")
