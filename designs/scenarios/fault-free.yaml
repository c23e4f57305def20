# The paper scenario without faults or disturbances: noise only. Used to
# calibrate thresholds and to count false alarms.
spec: ../manipulator-2dof.yaml
duration: 100.0
seed: 1
noise_variance: [0.01, 0.01, 0.01, 0.01]
faults: []
disturbances: []
