# A small assembly workshop for the fleet-sizing example (scenarios/sizing/fleet.sweep.yaml).
# Four warehouse docks (W, beside the @ racks, west), eight machine docks (M, beside the 2x2
# # blocks) and six parking places on the east wall.  Jobs arrive as a Poisson process, one
# every 4 T on average, each from a dock to another dock drawn at random, so every replication
# seed gives another job list.  The sweep varies fleet.count; the homes are the parking places
# in order.
name: sizing_workshop
seed: 1
map:
  grid: |
    ################
    #..............#
    #.@@..##..##...#
    #.@@..##..##...#
    #..............#
    #..............#
    #.@@..##..##...#
    #.@@..##..##...#
    #..............#
    ################
stations:
  - {name: W1, cell: [1, 2], kind: warehouse}
  - {name: W2, cell: [4, 2], kind: warehouse}
  - {name: W3, cell: [5, 3], kind: warehouse}
  - {name: W4, cell: [8, 2], kind: warehouse}
  - {name: M1, cell: [1, 6]}
  - {name: M2, cell: [4, 7]}
  - {name: M3, cell: [1, 10]}
  - {name: M4, cell: [4, 11]}
  - {name: M5, cell: [5, 6]}
  - {name: M6, cell: [8, 7]}
  - {name: M7, cell: [5, 10]}
  - {name: M8, cell: [8, 11]}
  - {name: P1, cell: [1, 14], kind: parking}
  - {name: P2, cell: [2, 14], kind: parking}
  - {name: P3, cell: [3, 14], kind: parking}
  - {name: P4, cell: [6, 14], kind: parking}
  - {name: P5, cell: [7, 14], kind: parking}
  - {name: P6, cell: [8, 14], kind: parking}
fleet: {count: 4}
generated_tasks:
  rate: 0.25
  count: 24
  priority: {values: [0, 1, 2], weights: [1, 2, 2]}
  from: [W1, W2, W3, W4, M1, M2, M3, M4, M5, M6, M7, M8]
  to: [W1, W2, W3, W4, M1, M2, M3, M4, M5, M6, M7, M8]
planner: {algorithm: astar}
coordination: {policy: none}
simulation: {until: 1000, replan_after: 3.0}
