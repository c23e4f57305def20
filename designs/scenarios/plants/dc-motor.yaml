# The DC motor of ../../dc-motor.yaml under its open-loop voltage for 10 s:
# an encoder, a tachometer and a current sensor, a fault on the tachometer,
# an offset of the current sensor and a load torque.
#
# CHOSEN: noise of 1 mrad, 0.01 rad/s and 0.01 A (variances 1e-6, 1e-4,
# 1e-4); the faults above the sizes `uio-fdi analyze designs/dc-motor.yaml`
# predicts a decoupled residual detects within 0.2 s (0.28 rad/s on the
# tachometer, 0.2 A on the current sensor).

spec: ../../dc-motor.yaml
duration: 10.0
seed: 11
noise_variance: [1e-6, 1e-4, 1e-4]

faults:
  - {sensor: 2, shape: step, magnitude: 0.5, start: 3.0, end: 5.0}       # tachometer offset (rad/s)
  - {sensor: 3, shape: step, magnitude: 0.5, start: 6.5, end: 8.5}       # current sensor offset (A)

disturbances:
  - {channel: 1, magnitude: 0.002, start: 5.5, end: 8.0}                 # load torque (N m)
