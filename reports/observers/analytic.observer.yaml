spec: ../../designs/manipulator-2dof.yaml
F:
  - [0.5, 0.0, 0.0, 0.0]
  - [0.0, 0.5, 0.0, 0.0]
  - [0.0, 0.0, 0.5, 0.0]
  - [0.0, 0.0, 0.0, 0.5]
G:
  - [0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.495632541655352, 0.0066634637478328075]
  - [0.0, 0.0, 0.009843753263843921, 0.4393854573559208]
J:
  - [0.0, 0.0]
  - [0.0, 0.0]
  - [0.0033595833420369176, -0.007572117895264554]
  - [-0.007572117895264554, 0.06888016209554447]
L1:
  - [-1.0, -0.0, -0.0, -0.0]
  - [-0.0, -1.0, -0.0, -0.0]
  - [-0.0, -0.0, -1.0, -0.0]
  - [-0.0, -0.0, -0.0, -1.0]
L2:
  - [0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
T:
  - [0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
eigenvalues:
  - [0.5, 0.0]
  - [0.5, 0.0]
  - [0.5, 0.0]
  - [0.5, 0.0]
conditions:
  spectral_radius: 0.5
  eigenvalues:
    - [0.5, 0.0]
    - [0.5, 0.0]
    - [0.5, 0.0]
    - [0.5, 0.0]
  residuals:
    '17': 0.0
    '18': 0.0
    '19': 0.0
    '20': 0.0
    '21': 0.0
    '22': 0.6624594309926111
    '23': 1.4142135623730951
fitness:
  total: 45.68816499688509
  terms:
    w1: 0.0
    w2: 0.0
    w3: 0.0
    w4: 0.0
    w5: 0.0
    w6: 25.68816499688509
    w7: 20.0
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
  method: analytic
  hard: [17, 18, 19, 20, 21]
  hard_note: 'analytic: the Chen–Patton construction satisfies (17)-(21) by design'
  settings:
    method: analytic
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
    seed: 1
    qp:
      regularization: 1e-8
      tolerance: 1e-10
      max_iter: 200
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
  wall_time_s: 0.000019028
