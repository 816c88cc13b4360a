# A small workshop using every feature of the scenario format (a test fixture).
name: stations-demo
seed: 11
map:
  file: ../room-small.map
  cell_size: 1.0
  connectivity: 8
  corner_cutting: false
stations:
  - {name: W1, cell: [0, 0], kind: warehouse}
  - {name: M1, cell: [0, 5], kind: machine}
  - {name: M2, cell: [4, 5], kind: machine}
  - {name: P1, cell: [4, 0], kind: parking}
  - {name: P2, cell: [3, 0], kind: parking}
fleet: {count: 2, speed: 1.0}
tasks:
  - {id: J1, pickup: W1, dropoff: M1, priority: 1, release: 2.5}
  - {id: J2, pickup: [2, 2], dropoff: M2, agv: AGV2}
generated_tasks:
  rate: 0.5
  count: 5
  priority: {values: [0, 1, 2], weights: [1, 2, 1]}
  from: [W1]
  to: [M1, M2]
planner: {algorithm: astar}
coordination: {policy: none, window: 2.0}
simulation: {until: 500, replan_after: 2.0}
