# comma2k19 highway segment (imu_derived.csv): Toyota RAV4 on I-280, dash-mounted device.
# The device logs the raw specific force (gravity included) and body rates in rad/s on
# axes forward / right / DOWN. ISO 8855 is forward / left / UP, so y and z change sign:
#   vehicle x = fwd, y = -right, z = -down   (for the accelerometer and the gyro alike).
# Checked with physics: after this mapping ay tracks can_speed * wz (positive correlation)
# and ax tracks d(can_speed)/dt.
# The device is tilted by a few degrees (acc_fwd averages -0.57 m/s² while the car gains
# speed), so the drive is levelled by the mean gravity direction. That assumes the mean
# longitudinal and lateral acceleration over the log are near zero (true here to about
# 0.05 m/s²); a misaligned mount yaw cannot be found from gravity and stays.
name: comma2k19-highway
description: comma2k19 Example_1 segment 40, IMU forward/right/down, gravity included, 104 Hz
csv:
  header_line: 1
time:
  column: t_rel_s
  unit: s
accel:
  unit: m/s^2
  gravity_included: true
  level: mean_gravity
  x: acc_fwd_mps2
  y: -acc_right_mps2
  z: -acc_down_mps2
gyro:
  unit: rad/s
  x: gyro_fwd_radps
  y: -gyro_right_radps
  z: -gyro_down_radps
speed: {column: can_speed_interp_mps, unit: m/s}
