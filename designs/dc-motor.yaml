# A plant given by its linear model alone: a DC motor driving an inertia,
# x = [angle (rad), speed (rad/s), current (A)], u = voltage (V), with the
# parameters of the University of Michigan "Control Tutorials for MATLAB and
# Simulink" DC motor example (J = 0.01 kg m^2, b = 0.1 N m s, K = 0.01 N m/A
# or V s, R = 1 ohm, L = 0.5 H):
#   d(angle)/dt = speed
#   J d(speed)/dt = -b speed + K i - (load torque)
#   L di/dt = -R i - K speed + u
# An encoder, a tachometer and a current sensor measure the three states.

plant: linear
linear:
  A_c: [[0, 1, 0],
        [0, -10, 1],
        [0, -0.02, -2]]
  B_c: [[0],
        [0],
        [2]]
  C: [[1, 0, 0],
      [0, 1, 0],
      [0, 0, 1]]

# CHOSEN: the open-loop voltage of scenarios on this plant, u(t) = 6 sin(2 t) V.
input:
  amplitude: 6.0
  omega: 2.0

sampling:
  dt: 0.001                 # s
  discretization: zoh

structure:
  # One fault per sensor; the load torque enters the speed. The structure
  # is that of the discrete model (eq. 10): dt/J = 0.001/0.01 = 0.1 per
  # N m held over a sample.
  Bf: [[0, 0, 0], [0, 0, 0], [0, 0, 0]]
  Df: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
  Bd: [[0], [-0.1], [0]]
  Dd: [[0], [0], [0]]
