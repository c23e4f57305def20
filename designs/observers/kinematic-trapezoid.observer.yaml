spec: ../manipulator-2dof-torque.yaml
designed_for:
  dt: 0.01
  discretization: euler
  A:
    - [1.0, 0.0, 0.01, 0.0]
    - [0.0, 1.0, 0.0, 0.01]
    - [0.0, 0.0, 0.995632541655352, 0.0066634637478328075]
    - [0.0, 0.0, 0.009843753263843921, 0.9393854573559208]
  B:
    - [0.0, 0.0]
    - [0.0, 0.0]
    - [0.0033595833420369176, -0.007572117895264554]
    - [-0.007572117895264554, 0.06888016209554447]
  C:
    - [1.0, 0.0, 0.0, 0.0]
    - [0.0, 1.0, 0.0, 0.0]
    - [0.0, 0.0, 1.0, 0.0]
    - [0.0, 0.0, 0.0, 1.0]
  Bf:
    - [0.0, 0.0, 0.0, 0.0]
    - [0.0, 0.0, 0.0, 0.0]
    - [0.0, 0.0, 0.0, 0.0]
    - [0.0, 0.0, 0.0, 0.0]
  Df:
    - [1.0, 0.0, 0.0, 0.0]
    - [0.0, 1.0, 0.0, 0.0]
    - [0.0, 0.0, 1.0, 0.0]
    - [0.0, 0.0, 0.0, 1.0]
  Bd:
    - [0.0, 0.0]
    - [0.0, 0.0]
    - [1.0, 0.0]
    - [0.0, 1.0]
  Dd:
    - [0.0, 0.0]
    - [0.0, 0.0]
    - [0.0, 0.0]
    - [0.0, 0.0]
F:
  - [0.999, 0.0]
  - [0.0, 0.999]
G:
  - [0.0010000000000000009, 0.0, 0.009995, 0.0]
  - [0.0, 0.0010000000000000009, 0.0, 0.009995]
J:
  - [0.0, 0.0]
  - [0.0, 0.0]
L1:
  - [-1.0, -0.0]
  - [-0.0, -1.0]
L2:
  - [1.0, 0.0, -0.005, 0.0]
  - [0.0, 1.0, 0.0, -0.005]
T:
  - [1.0, 0.0, -0.005, 0.0]
  - [0.0, 1.0, 0.0, -0.005]
eigenvalues:
  - [0.999, 0.0]
  - [0.999, 0.0]
conditions:
  spectral_radius: 0.999
  eigenvalues:
    - [0.999, 0.0]
    - [0.999, 0.0]
  residuals:
    '17': 0.00034894259805088804
    '18': 0.000309616646022999
    '19': 0.0
    '20': 0.007071067811865475
    '21': 0.0
    '22': 0.014205634445529
    '23': 1.4142312399321406
fitness:
  total: 69.76276801008625
  terms:
    w1: 49.8002
    w2: 9.586246749453109e-9
    w3: 0.0
    w4: 0.00005
    w5: 0.0
    w6: 19.9620180005
    w7: 0.0005
  weights:
    w1: 100.0
    w2: 0.1
    w3: 0.1
    w4: 1.0
    w5: 1.0
    w6: 10.0
    w7: 10.0
  rho_star: 0.5
design:
  method: kinematic
  hard: []
  hard_note: "kinematic: each q against the trapezoidal integral of its measured rate, model-free (decoupled from whatever enters the accelerations on the arm itself); on the spec's Euler model (17)-(21) hold only to O(dt)"
  settings:
    method: kinematic
    hard: feasible
    weights:
      w1: 100.0
      w2: 0.1
      w3: 0.1
      w4: 1.0
      w5: 1.0
      w6: 10.0
      w7: 10.0
    rho_star: 0.5
    poles: [0.999, 0.999]
    seed: 1
    objective: fitness24
    band: [0.0, 0.0]
    qp:
      regularization: 1e-8
      tolerance: 1e-10
      max_iter: 200
      null_space: auto
    ga:
      population: 32
      generations: 60
      stall_generations: 20
      target_fitness: null
      tournament: 3
      crossover:
        kind: sbx
        eta: 15.0
      crossover_rate: 0.9
      mutation_rate: 0.15
      mutation_sigma: 0.05
      elitism: 2
      init_sigma: 0.2
  seed: 1
  solver: []
  evaluations: 0
