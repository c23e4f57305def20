# panda under its joint PIDs for 60 s: two sensor faults and a disturbance,
# written by `uio-fdi init` with panda.yaml.
# CHOSEN: faults of 20 (angles) and 30 (rates) noise levels, and the torque
# that joint 1's PID answers with a 10 mrad error.

spec: panda.yaml
duration: 60.0
seed: 1
substeps: 1
noise_variance: [1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 0.0001, 0.0001, 0.0001, 0.0001, 0.0001, 0.0001, 0.0001]
initial_state: [0, 0, 0, -1.5708, 0, 1.8675, 0, 0, 0, 0, 0, 0, 0, 0]         # at rest in the rest pose

faults:
  - {sensor: 2, shape: step, magnitude: 0.02, start: 15.0, end: 25.0}   # q2 offset
  - {sensor: 11, shape: ramp, magnitude: 0.3, start: 35.0, end: 50.0, rise_time: 5.0}   # dq4 drift

disturbances:
  - {channel: 1, entry: torque, magnitude: 0.33603, start: 28.0, end: 32.0}   # N m on joint 1
