# Default washout parameters for car driving (docs/algorithm.md). The same values are the defaults
# in mca_cli/config/washout.py; a key left out of a file takes that default.
name: car-default
rate_hz: 100.0              # MCA sample rate [Hz]; logs are resampled onto it

translation:                # high-pass of the scaled specific force, integrated twice
  scale: [0.5, 0.5, 0.5]    # input scale x, y, z [-]
  limit_mps2: [5.0, 5.0, 4.0]  # soft limit of the channel-scaled input u/sqrt(1+(u/L)^2) [m/s^2]
  cutoff_hz: 0.6            # 2nd-order high-pass natural frequency [Hz]
  damping: 1.0              # 2nd-order high-pass damping ratio [-]
  first_order_cutoff_hz: 0.1  # extra 1st-order high-pass so the position returns to 0 [Hz]; 0 = off

tilt:                       # tilt coordination: sustained f_x, f_y by gravity in the tilted platform
  scale: [0.5, 0.5]         # input scale of f_x (pitch) and f_y (roll) [-]
  cutoff_hz: 0.5            # 2nd-order low-pass natural frequency [Hz]
  damping: 1.0              # [-]
  rate_limit_degps: 6.0     # tilt-rate limit [deg/s]
  angle_limit_deg: 10.0     # tilt-angle limit [deg]

rotation:                   # high-pass of the scaled body rates, Euler-rate transform, integrated
  scale: [0.5, 0.5, 0.5]    # roll, pitch, yaw rate [-]
  limit_degps: [20.0, 20.0, 20.0]  # soft limit of the channel-scaled rate [deg/s]
  cutoff_hz: 0.3            # 2nd-order high-pass natural frequency [Hz]
  damping: 1.0              # [-]

adaptive:                   # the high-level unit (used with --algorithm adaptive)
  mode: restore             # restore: follow the map back up as the legs leave the corridor; release:
  #                           latch, and give the factors back once the stored motion has settled;
  #                           latch: keep the lowest factor reached (the paper). A derived map covers
  #                           the mode it was derived in and those that give back later (docs/algorithm.md)
  scale_translation: true   # the scale factor multiplies these paths' inputs (after the soft limit)
  scale_tilt: true
  scale_rotation: true
  filter_translation: true  # the filter factor divides these paths' cut-offs (faster washout)
  filter_rotation: false      # raising the rotation cut-off with stored state kicks the rate back
  filter_tilt: false
  factor_rate_down_per_s: 2.0  # how fast an applied factor may fall [1/s]
  factor_rate_up_per_s: 0.1    # how fast it may rise again (release, restore) [1/s]
