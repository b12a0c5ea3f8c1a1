# The search space of `mca tune` (docs/tuning.md): every tunable washout parameter, in the units of
# the washout YAML (configs/washout.yaml), with the bounds the search keeps it within. A parameter's
# name is its washout key, with the axis after a dot for the per-axis lists. `--free NAMES` picks a
# subset by name or by prefix (`tilt`, `translation.scale`); `--free scale` is the uniform scale of
# every path (the paper's worst-case tuning, a bisection). `log: true` searches a parameter on a
# logarithmic axis (cut-offs and limits span decades; scales and damping ratios do not).
#
# The bounds are those of a car-driving washout on any hexapod, not of one drive set:
# - scales 0..1: beyond 1 the simulator would cue more than the vehicle felt;
# - cut-offs 0.05..2 Hz: below, the washout holds motion for tens of seconds; above, it passes no
#   onset worth a cue (and stays far below rate_hz/10, where the discrete filters hold);
# - damping 0.5..2: under 0.5 the high-pass overshoots into a false cue; over 2 it is two real poles;
# - tilt rate 1..30 deg/s and angle 1..30 deg: the cue cost's false-rotation penalty, not these
#   bounds, is what keeps the tilt near its perception threshold;
# - soft limits: translation 0.5..15 m/s^2 (0.05..1.5 g of scaled input), rotation 2..90 deg/s.
parameters:
  translation.scale.x:             {unit: "-", low: 0.0, high: 1.0}
  translation.scale.y:             {unit: "-", low: 0.0, high: 1.0}
  translation.scale.z:             {unit: "-", low: 0.0, high: 1.0}
  translation.limit_mps2.x:        {unit: m/s^2, low: 0.5, high: 15.0, log: true}
  translation.limit_mps2.y:        {unit: m/s^2, low: 0.5, high: 15.0, log: true}
  translation.limit_mps2.z:        {unit: m/s^2, low: 0.5, high: 15.0, log: true}
  translation.cutoff_hz:           {unit: Hz, low: 0.05, high: 2.0, log: true}
  translation.damping:             {unit: "-", low: 0.5, high: 2.0}
  translation.first_order_cutoff_hz: {unit: Hz, low: 0.01, high: 1.0, log: true}
  tilt.scale.x:                    {unit: "-", low: 0.0, high: 1.0}
  tilt.scale.y:                    {unit: "-", low: 0.0, high: 1.0}
  tilt.cutoff_hz:                  {unit: Hz, low: 0.05, high: 2.0, log: true}
  tilt.damping:                    {unit: "-", low: 0.5, high: 2.0}
  tilt.rate_limit_degps:           {unit: deg/s, low: 1.0, high: 30.0, log: true}
  tilt.angle_limit_deg:            {unit: deg, low: 1.0, high: 30.0}
  rotation.scale.roll:             {unit: "-", low: 0.0, high: 1.0}
  rotation.scale.pitch:            {unit: "-", low: 0.0, high: 1.0}
  rotation.scale.yaw:              {unit: "-", low: 0.0, high: 1.0}
  rotation.limit_degps.roll:       {unit: deg/s, low: 2.0, high: 90.0, log: true}
  rotation.limit_degps.pitch:      {unit: deg/s, low: 2.0, high: 90.0, log: true}
  rotation.limit_degps.yaw:        {unit: deg/s, low: 2.0, high: 90.0, log: true}
  rotation.cutoff_hz:              {unit: Hz, low: 0.05, high: 2.0, log: true}
  rotation.damping:                {unit: "-", low: 0.5, high: 2.0}
