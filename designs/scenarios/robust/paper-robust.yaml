# The paper's arm as a family of true robots and conditions: what the
# detector designs/detectors/paper-robust.detector.yaml is calibrated on and
# claims to cover. Every run draws its own robot and disturbances:
# - the inertia parameters p1..p3 scaled together by 0.8-1.2 (a payload, or
#   its absence), the viscous friction by 0.5-1.5, the Coulomb friction by
#   0.5-1.5 (the observers and the EKF keep the spec's values);
# - the paper's two rate disturbances (B_d of eq. 30: an extra rate on q1,
#   then on q2) at 0.1-0.5 rad/s of either sign, for 3-8 s, starting at
#   3-9 s and 40-55 s.
# CHOSEN: the paper gives no ranges (its Table 5 is missing); these are the
# issue's. The faults are Table 4's, as in ../paper.yaml.
spec: ../../manipulator-2dof.yaml
duration: 100.0
seed: 21
noise_variance: [0.01, 0.01, 0.01, 0.01]
faults:
  - {sensor: 1, magnitude: 0.2, start: 15, shape: step}    # f1: q1 encoder, 0.2 rad
  - {sensor: 2, magnitude: 0.1, start: 35, shape: step}    # f2: q2 encoder, 0.1 rad
  - {sensor: 3, magnitude: 0.25, start: 70, shape: step}   # f3: dq1 sensor, 0.25 rad/s
  - {sensor: 4, magnitude: 0.35, start: 75, shape: step}   # f4: dq2 sensor, 0.35 rad/s
disturbances:
  - {channel: 1, magnitude: 0.25, start: 5, end: 10, entry: state}
  - {channel: 2, magnitude: 0.2, start: 45, end: 55, entry: state}
family:
  truth_scale: {p: [0.8, 1.2], fd: [0.5, 1.5], fs: [0.5, 1.5]}
  disturbances:
    - {magnitude: [0.1, 0.5], either_sign: true, start: [3, 9], duration: [3, 8]}
    - {magnitude: [0.1, 0.5], either_sign: true, start: [40, 55], duration: [3, 8]}
