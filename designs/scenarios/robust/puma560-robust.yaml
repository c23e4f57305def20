# The PUMA 560 of ../plants/puma560.yaml carrying a payload of 0-3 kg at its
# flange (a point mass 5 cm out along the last link's z axis), its links'
# inertias each within 5 % of the URDF's, and a shoulder load torque of
# 2-8 N m of either sign: what designs/detectors/puma560-robust.detector.yaml
# is calibrated on. Faults as in ../plants/puma560.yaml.
spec: ../../puma560.yaml
duration: 60.0
seed: 25
substeps: 1                  # see tests/simulate.rs: puma_substeps_are_converged
noise_variance: [1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6,
                 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4]
faults:
  - {sensor: 2, shape: step, magnitude: 0.02, start: 15.0, end: 25.0}    # q2 encoder offset
  - {sensor: 9, shape: ramp, magnitude: 0.3, start: 35.0, end: 50.0, rise_time: 5.0}   # dq3 gain drift
disturbances:
  - {channel: 2, entry: torque, magnitude: 5.0, start: 28.0, end: 32.0}  # N m on the shoulder
family:
  payload: {mass: [0.0, 3.0], offset: [0.0, 0.0, 0.05]}
  link_mass_scale: [0.95, 1.05]
  disturbances:
    - {magnitude: [2.0, 8.0], either_sign: true}
