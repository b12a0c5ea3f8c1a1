# Kart Racing Pro (racing simulator) "PiBoSo CSV File" export, CRG Mini60 at Essay.
# Layout: 12 metadata lines, a blank line, the names row (line 14), a units row (line 15),
# a blank line, then quoted data rows at 10 Hz.
# Channels: LonAcc and LatAcc in G, YawVel in deg/s. No vertical acceleration and no roll or
# pitch rate: az, wx, wy are set to 0 (the report notes it).
# Signs: KRP's YawVel is positive for a RIGHT (clockwise seen from above) turn, and LatAcc
# shares its sign (corr(LatAcc*g, v*YawVel) = 0.95). Evidence: the plugin API documents the
# steer input as "Negative = left", and Steer correlates +0.94 with YawVel; the course angle
# of the PosX/PosY trace turns the opposite way to the integrated YawVel. ISO 8855 has y left
# and yaw positive to the left, so both are negated. LonAcc is positive forward (it tracks
# d(Speed)/dt, corr 0.93).
# KRP expresses G as 9.81 m/s²; mca uses 9.80665 (0.04 % apart).
name: krp-kart-essay
description: Kart Racing Pro export, LatAcc/LonAcc in G, YawVel deg/s, 10 Hz
csv:
  header_line: 14
  skip_lines: [15]     # the units row
  delimiter: ","
  quotechar: '"'
time:
  column: Time
  unit: s
accel:
  unit: G
  gravity_included: false
  x: LonAcc
  y: -LatAcc
gyro:
  unit: deg/s
  z: -YawVel
speed: {column: Speed, unit: km/h}
