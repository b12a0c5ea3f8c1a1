# Race-Keeper log of an Audi R8 at Circuit de Mettet (rkd-telemetry-extractor sample_output.csv).
# Accelerometer x forward, y LEFT, z UP in m/s², gravity included (z reads about +9.8).
# Time is 'utc (ms)': Unix milliseconds, 32/33 ms steps (about 31.2 Hz).
#
# Yaw rate: the logged 'gyro z (deg/s)' is not usable as is. It alternates between runs of
# about 6-9 rows near 0 and runs that read about twice the yaw rate from the GPS course
# (e.g. 50 deg/s while the heading turns at 26 deg/s), so corr(ay, v*wz) is only 0.44. This
# profile takes the yaw rate from the GPS course instead: wz = -d/dt heading, because the
# heading is a compass angle (clockwise from north) while wz is positive to the left (z up).
# With it, ay tracks 'speed (m/s)' * wz (corr > 0.9). To use the gyro anyway, replace the
# gyro.z entry by   z: "gyro z (deg/s)"
# Roll and pitch rates come from the gyro as logged (small, approximate scale upstream).
name: racekeeper-mettet-r8
description: Race-Keeper Audi R8 at Mettet, x fwd / y left / z up, gravity included, gyro deg/s
csv:
  header_line: 1
time:
  column: utc (ms)
  unit: ms
accel:
  unit: m/s^2
  gravity_included: true
  x: accel x (m/s²)
  y: accel y (m/s²)
  z: accel z (m/s²)
gyro:
  unit: deg/s
  x: gyro x (deg/s)
  y: gyro y (deg/s)
  z:
    column: heading (deg)
    unit: deg
    differentiate: true
    sign: -1
speed: {column: "speed (m/s)", unit: m/s}
