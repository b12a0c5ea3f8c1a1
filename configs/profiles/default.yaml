# The default drive form (docs/conventions.md), written out as an input profile.
# Reading a default-form CSV with this profile gives the same drive as reading it with no
# profile at all. Copy it as the starting point of a profile for another log; every key is
# explained in docs/input-profiles.md.
name: default
description: >-
  mca default drive form: time [s]; ax, ay, az [m/s², ISO 8855 vehicle frame x forward,
  y left, z up, gravity excluded]; wx, wy, wz [rad/s, roll, pitch, yaw rate].

csv:
  header_line: 1        # 1-based line number of the column-names row
  skip_lines: []        # further lines to skip (e.g. a units row); blank lines are always skipped
  delimiter: ","
  quotechar: '"'
  encoding: utf-8

time:
  column: time
  unit: s               # s, ms, us
  offset: first         # 'first': subtract the first stamp so the drive starts at 0

accel:
  unit: m/s^2           # m/s^2 (or m/s², m/s2), g (or G) = 9.80665 m/s²
  gravity_included: false
  level: none           # none | mean_gravity
  x: ax                 # vehicle x (forward) = column 'ax'; write '-name' to flip the sign
  y: ay                 # vehicle y (left)
  z: az                 # vehicle z (up)

gyro:
  unit: rad/s           # rad/s, deg/s
  x: wx                 # roll rate about x (forward)
  y: wy                 # pitch rate about y (left)
  z: wz                 # yaw rate about z (up)
