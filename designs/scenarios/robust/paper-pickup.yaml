# A payload picked up in the middle of the run: the paper-robust family's
# robot becomes 30 % heavier (p1..p3 x 1.3) at 30 s, with a fault on each
# side of it (a q1 step at 15 s, a dq1 step at 50 s, a dq2 step at 80 s).
# The pickup is not a sensor fault: a detector should say "model change",
# or nothing, and see the faults after it as it sees them before.
spec: ../../manipulator-2dof.yaml
duration: 100.0
seed: 22
noise_variance: [0.01, 0.01, 0.01, 0.01]
faults:
  - {sensor: 1, magnitude: 0.2, start: 15, shape: step}
  - {sensor: 3, magnitude: 0.25, start: 50, shape: step}
  - {sensor: 4, magnitude: 0.35, start: 80, shape: step}
disturbances:
  - {channel: 1, magnitude: 0.25, start: 5, end: 10, entry: state}
  - {channel: 2, magnitude: 0.2, start: 60, end: 68, entry: state}
family:
  truth_scale: {p: [0.8, 1.2], fd: [0.5, 1.5], fs: [0.5, 1.5]}
changes:
  - {at: 30, truth_scale: {p: 1.3}}
