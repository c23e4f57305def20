# The 2-DOF manipulator of the paper with the unknown input in the joint
# accelerations (B_d spans the columns of B): load torques, payload and
# friction error all enter there, so an observer decoupled from B_d is
# decoupled from them. What remains is the kinematics q' = dq.
# State x = [q1, q2, dq1, dq2]; every state is measured (C = I4).

robot:                       # Table 1
  p: [3.473, 0.193, 0.242]   # inertia parameters p1, p2, p3 (kg m^2)
  fd: [1.3, 0.88]            # viscous friction f_d1, f_d2 (N m s)
  fs: [1.519, 0.932]         # Coulomb friction f_s1, f_s2 (N m)
  coulomb_smoothing: 0.01    # eps of tanh(dq/eps) for model-based observers (EKF); the simulated robot uses sgn(dq)

controller:                  # Table 2, one PID per joint
  kp: [100, 80]
  kd: [25, 20]
  ki: [5, 5]

reference:                   # q_d(t) = amplitude * sin(omega * t) for both joints
  amplitude: 1.5
  omega: 1.75

sampling:
  dt: 0.01                   # s
  discretization: euler      # euler (eq. 7-8) or zoh (exact matrix exponential)

linearization:
  q: [0.0, 0.0]              # rest pose of the linearisation (x_e = 0)

structure:                   # eq. (10) and (30); matrices are lists of rows
  Bf: [[0, 0, 0, 0],
       [0, 0, 0, 0],
       [0, 0, 0, 0],
       [0, 0, 0, 0]]
  Df: [[1, 0, 0, 0],
       [0, 1, 0, 0],
       [0, 0, 1, 0],
       [0, 0, 0, 1]]
  Bd: [[0, 0],               # the joint accelerations: span(B_d) = span(B) = span([0; I])
       [0, 0],
       [1, 0],
       [0, 1]]
  Dd: [[0, 0],
       [0, 0],
       [0, 0],
       [0, 0]]

design:
  # Poles of the `analytic` (Chen–Patton) design: the kinematic observer.
  # Its q rows integrate dq and are pulled towards the measured q at
  # 1 − 0.97 per sample (a 0.33 s time constant), so a q-sensor step stays
  # in the residual long enough for a sequential test to see it. Chosen on
  # torque-paper.yaml's runs under another seed (777), not on the shipped
  # seeds: 0.95 halves f2's detection, 0.98 starts to exceed the budget.
  poles: [0.97, 0.97, 0.5, 0.5]
