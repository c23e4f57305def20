# The PUMA 560 of ../../puma560.yaml under its joint PIDs for 60 s, with
# gravity, one fault on an angle sensor, one on a rate sensor, and a
# torque disturbance on the shoulder.
#
# CHOSEN: encoder noise of 1 mrad (variance 1e-6 rad^2) on the angles and
# 0.01 rad/s (1e-4) on the rates; the faults and the disturbance are sized
# a few noise levels up, where the 2-DOF study's faults sit too.

spec: ../../puma560.yaml
duration: 60.0
seed: 7
substeps: 1                  # see tests/simulate.rs: puma_substeps_are_converged
noise_variance: [1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6,
                 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4]

faults:
  - {sensor: 2, shape: step, magnitude: 0.02, start: 15.0, end: 25.0}    # q2 encoder offset
  - {sensor: 9, shape: ramp, magnitude: 0.3, start: 35.0, end: 50.0, rise_time: 5.0}   # dq3 gain drift

disturbances:
  - {channel: 2, entry: torque, magnitude: 5.0, start: 28.0, end: 32.0}  # N m on the shoulder
