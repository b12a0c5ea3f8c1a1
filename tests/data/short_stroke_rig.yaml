# The shipped joints on short, slow actuators (0.3 m of stroke at 0.35 m/s): a rig whose tilt
# often sits at the angle limit that grows with the factor (tests/test_tilt_room.py). Its map,
# short_stroke_rig_map.yaml, is a derivation kept as a fixture; derive it again after a change of
# the derivation or the shipped washout: mca map generate --geometry tests/data/short_stroke_rig.yaml
# --out tests/data/short_stroke_rig_map.yaml
name: short-stroke-rig
base_joints:
  radius: 1.2
  angles_deg: [350, 10, 110, 130, 230, 250]
  z: 0.0
platform_joints:
  radius: 0.8
  angles_deg: [310, 50, 70, 170, 190, 290]
  z: 0.0
neutral_height: 0.9764
actuator:
  min_length: 1.10
  max_length: 1.40
  max_velocity: 0.35
  max_acceleration: 4.0
