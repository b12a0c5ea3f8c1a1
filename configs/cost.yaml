# The cue cost (docs/fidelity.md, "The cue cost"): the one number every judgement and every
# optimisation of cue fidelity uses. Per sample
#   c = sum over the six cues of weight * ((sim - veh) / threshold)^2
#       + penalty_per_degps * sum over roll, pitch of max(0, |w_sim - w_veh| - limit_degps) [in deg/s]
# reported per second of drive (the time average of c) and per cue. The same values are the
# defaults in mca_cli/config/cost.py; a key left out of a file takes that default.
name: cue-cost-default

thresholds:                     # perception thresholds: an error of one threshold costs 1 per sample
  specific_force_mps2: [0.17, 0.17, 0.28]   # x (surge), y (sway), z - g (heave) [m/s^2]
  angular_rate_degps: [3.0, 3.6, 2.6]       # x (roll), y (pitch), z (yaw) rate [deg/s]

weights:                        # each cue's weight in the sum [-]
  specific_force: [1.0, 1.0, 1.0]   # x, y, z - g
  angular_rate: [1.0, 1.0, 1.0]     # roll, pitch, yaw rate

false_rotation:                 # the platform turning in roll or pitch when the vehicle does not
  limit_degps: 6.0              # |w_sim - w_veh| up to this is free of the penalty [deg/s] (the washout's tilt-rate limit)
  penalty_per_degps: 7.0        # cost per sample per deg/s beyond the limit [1/(deg/s)] (an exact, L1 penalty)

regularisation:                 # only for the optimisers (optimal, mpc): not part of the reported cost
  jerk_scale_mps3: 200.0        # the plan's jerk costs (jerk / scale)^2 per sample [m/s^3] ...
  angular_jerk_scale_radps3: 20.0   # ... and its angular jerk [rad/s^3]
  pose_scale_m: 2.0             # a weak pull toward neutral: (position / scale)^2 per sample [m] ...
  pose_scale_rad: 2.0           # ... and (angle / scale)^2 [rad]
