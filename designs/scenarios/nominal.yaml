# Noise-free, fault-free closed loop: how well the PID tracks the reference.
# `uio-fdi simulate` prints the RMS tracking error per joint for it.
spec: ../manipulator-2dof.yaml
duration: 100.0
seed: 1
noise_variance: [0.0, 0.0, 0.0, 0.0]
