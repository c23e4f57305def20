# Faults that are harder to see than steps: a slow ramp, an intermittent
# contact fault and a drifting bias, with the paper's noise and disturbances.
# Magnitudes and timings are our choice.
spec: ../manipulator-2dof.yaml
duration: 100.0
seed: 3
# The 2-DOF study's numbers were made with the disturbances sampled at
# each RK4 stage; the default, split, is exact at their edges.
edges: sampled
noise_variance: [0.01, 0.01, 0.01, 0.01]
faults:
  - {sensor: 1, magnitude: 0.2, start: 15, end: 30, shape: ramp, rise_time: 5}
  - {sensor: 2, magnitude: 0.15, start: 35, end: 50, shape: intermittent, period: 2, duty: 0.5}
  - {sensor: 3, magnitude: 0.25, start: 60, end: 80, shape: drift, rate: 0.02}
  - {sensor: 4, magnitude: 0.35, start: 85, end: 95, shape: ramp, rate: 0.1}
disturbances:
  - {channel: 1, magnitude: 0.25, start: 5, end: 10, entry: state}
  - {channel: 2, magnitude: 0.2, start: 52, end: 58, entry: state}
