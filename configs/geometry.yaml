# Default simulator geometry: a generic mid-size driving-simulator hexapod.
#
# Where the numbers come from: this is the example geometry of the project's design
# contract (joint circles, angles and actuator limits), not any one product. A 1.2 m base
# circle, a 0.8 m platform circle with joint pairs 40 deg apart, and 0.4 m of actuator stroke
# at 0.5 m/s are of the order of electric hexapods that carry a seat mock-up. The neutral
# height is chosen so that every leg sits at mid-stroke (1.250 m) in the neutral pose.
# Replace it with your simulator's own numbers (docs/conventions.md gives the format).
name: generic-hexapod
base_joints:              # s_u,i: base frame, relative to P0 [m]
  radius: 1.2
  angles_deg: [350, 10, 110, 130, 230, 250]
  z: 0.0
platform_joints:          # s_o,i: platform frame, relative to the MRP [m]
  radius: 0.8
  angles_deg: [310, 50, 70, 170, 190, 290]
  z: 0.0
neutral_height: 0.9764    # z of the MRP above P0 in the neutral pose [m]
actuator:
  min_length: 1.05        # [m]
  max_length: 1.45        # [m]
  max_velocity: 0.5       # [m/s]
  max_acceleration: 5.0   # [m/s^2] used by `mca map generate` as the stopping deceleration
