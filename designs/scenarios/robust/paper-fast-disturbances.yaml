# Fast rate disturbances: 0.3-0.5 rad/s of either sign, for 4-8 s, on both
# joints, with faults whose onsets fall inside them (f2 at 35 s inside the
# q2 disturbance that starts at 32-34 s; f1 at 65 s inside the q1 one that
# starts at 62-64 s; f4 at 85 s inside the q2 one that starts at 82-84 s),
# over the paper-robust family's robots.
spec: ../../manipulator-2dof.yaml
duration: 100.0
seed: 23
noise_variance: [0.01, 0.01, 0.01, 0.01]
faults:
  - {sensor: 3, magnitude: 0.25, start: 15, shape: step}
  - {sensor: 2, magnitude: 0.1, start: 35, shape: step}
  - {sensor: 1, magnitude: 0.2, start: 65, shape: step}
  - {sensor: 4, magnitude: 0.35, start: 85, shape: step}
disturbances:
  - {channel: 1, magnitude: 0.4, start: 5, end: 10, entry: state}
  - {channel: 2, magnitude: 0.4, start: 33, end: 40, entry: state}
  - {channel: 1, magnitude: 0.4, start: 63, end: 70, entry: state}
  - {channel: 2, magnitude: 0.4, start: 83, end: 90, entry: state}
family:
  truth_scale: {p: [0.8, 1.2], fd: [0.5, 1.5], fs: [0.5, 1.5]}
  disturbances:
    - {magnitude: [0.3, 0.5], either_sign: true, start: [3, 8], duration: [4, 8]}
    - {magnitude: [0.3, 0.5], either_sign: true, start: [32, 34], duration: [4, 8]}
    - {magnitude: [0.3, 0.5], either_sign: true, start: [62, 64], duration: [4, 8]}
    - {magnitude: [0.3, 0.5], either_sign: true, start: [82, 84], duration: [4, 8]}
