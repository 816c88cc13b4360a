# Deliberately broken fixture: tests/test_scenario_errors.py expects every message at once.
name: demo
seed: 7
map:
  grid: |
    ..........
    ..##......
    ..##.....
    ....x.....
  cell_size: 1.0
  connectivity: 6
  corner_cuting: false
stations:
  - {name: M1, cell: [0, 9], kind: machine}
  - {name: W1, cell: [2, 2], kind: warehouse}
agvs:
  - {id: AGV1, start: [0, 0], speed: -1}
  - {id: AGV1, start: [0, 20]}
  - {id: AGV3, start: [0, 1], speed: fast}
tasks:
  - {id: J1, pickup: M1, dropoff: M2, priority: 0, release: -1.0, agv: AGV9}
  - {id: J1, dropoff: [0, 5]}
planner: {algorithm: aco-improvd, ants: 10}
coordination: {policy: balanced, window: 2.0}
simulation: {until: 1000, replan_after: 3.0}
