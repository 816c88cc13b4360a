# workshop_6agv with a bypass lane: the same workshop, jobs, fleet and configuration, with
# one more free row along the south wall, so that the south aisle (row 12, a single lane
# between the bottom machines and the wall) becomes two lanes wide. The head-on deadlocks
# of workshop_6agv happen in that lane; see docs/simulation.md, "Deadlock forensics".
# An assembly workshop: a raw-material warehouse (the @ racks, west), eleven machines
# (the 2x2 # blocks) in three rows, six AGVs parked along the east aisle, and 24 jobs released
# every 2-4 T with mixed priorities (0 = urgent). Jobs move material warehouse ->
# machine, finished parts machine -> warehouse, and semi-finished parts machine ->
# machine. Pickups and dropoffs are the dock cells in front of each block:
#   warehouse docks [1,2] [1,5] [4,3] [5,4] [8,2] [8,5]
#   machines M1 [4,11]  M2 [4,16]  M3 [5,8]  M4 [5,13]  M5 [5,18]  M6 [8,9]
#            M7 [8,14]  M8 [8,19]  M9 [12,9] M10 [12,14] M11 [12,19]
name: workshop_6agv_bypass
seed: 7
map:
  grid: |
    ########################
    #......................#
    #.@@@@.....##...##.....#
    #.@@@@.....##...##.....#
    #......................#
    #......................#
    #.@@@@..##...##...##...#
    #.@@@@..##...##...##...#
    #......................#
    #......................#
    #.......##...##...##...#
    #.......##...##...##...#
    #......................#
    #......................#
    ########################
  cell_size: 1.0
  connectivity: 8
  corner_cutting: false
stations:  # named for the layout plot; the jobs below still give cells
  - {name: W1, cell: [1, 2], kind: warehouse}
  - {name: W2, cell: [1, 5], kind: warehouse}
  - {name: W3, cell: [4, 3], kind: warehouse}
  - {name: W4, cell: [5, 4], kind: warehouse}
  - {name: W5, cell: [8, 2], kind: warehouse}
  - {name: W6, cell: [8, 5], kind: warehouse}
  - {name: M1, cell: [4, 11]}
  - {name: M2, cell: [4, 16]}
  - {name: M3, cell: [5, 8]}
  - {name: M4, cell: [5, 13]}
  - {name: M5, cell: [5, 18]}
  - {name: M6, cell: [8, 9]}
  - {name: M7, cell: [8, 14]}
  - {name: M8, cell: [8, 19]}
  - {name: M9, cell: [12, 9]}
  - {name: M10, cell: [12, 14]}
  - {name: M11, cell: [12, 19]}
  - {name: P1, cell: [1, 22], kind: parking}
  - {name: P2, cell: [3, 22], kind: parking}
  - {name: P3, cell: [5, 22], kind: parking}
  - {name: P4, cell: [7, 22], kind: parking}
  - {name: P5, cell: [9, 22], kind: parking}
  - {name: P6, cell: [11, 22], kind: parking}
agvs:
  - {id: AGV1, start: [1, 22], speed: 1.0}
  - {id: AGV2, start: [3, 22], speed: 1.0}
  - {id: AGV3, start: [5, 22], speed: 1.0}
  - {id: AGV4, start: [7, 22], speed: 1.0}
  - {id: AGV5, start: [9, 22], speed: 1.0}
  - {id: AGV6, start: [11, 22], speed: 1.0}
tasks:
  - {id: J01, pickup: [1, 2], dropoff: [4, 16], priority: 2, release: 0.0}
  - {id: J02, pickup: [8, 9], dropoff: [5, 4], priority: 2, release: 2.0}
  - {id: J03, pickup: [4, 11], dropoff: [8, 19], priority: 0, release: 6.0}
  - {id: J04, pickup: [4, 3], dropoff: [12, 19], priority: 2, release: 8.0}
  - {id: J05, pickup: [4, 11], dropoff: [5, 4], priority: 0, release: 12.0}
  - {id: J06, pickup: [8, 19], dropoff: [12, 19], priority: 2, release: 14.0}
  - {id: J07, pickup: [8, 5], dropoff: [5, 18], priority: 0, release: 18.0}
  - {id: J08, pickup: [8, 9], dropoff: [4, 3], priority: 2, release: 20.0}
  - {id: J09, pickup: [12, 14], dropoff: [5, 13], priority: 0, release: 24.0}
  - {id: J10, pickup: [4, 3], dropoff: [12, 9], priority: 1, release: 26.0}
  - {id: J11, pickup: [8, 19], dropoff: [4, 3], priority: 2, release: 30.0}
  - {id: J12, pickup: [12, 14], dropoff: [12, 9], priority: 2, release: 32.0}
  - {id: J13, pickup: [8, 5], dropoff: [12, 19], priority: 0, release: 36.0}
  - {id: J14, pickup: [5, 8], dropoff: [1, 5], priority: 2, release: 38.0}
  - {id: J15, pickup: [12, 9], dropoff: [8, 9], priority: 1, release: 42.0}
  - {id: J16, pickup: [8, 5], dropoff: [8, 14], priority: 2, release: 44.0}
  - {id: J17, pickup: [5, 8], dropoff: [5, 4], priority: 2, release: 48.0}
  - {id: J18, pickup: [12, 9], dropoff: [12, 14], priority: 0, release: 50.0}
  - {id: J19, pickup: [8, 2], dropoff: [8, 9], priority: 2, release: 54.0}
  - {id: J20, pickup: [5, 13], dropoff: [1, 2], priority: 0, release: 56.0}
  - {id: J21, pickup: [12, 19], dropoff: [12, 14], priority: 1, release: 60.0}
  - {id: J22, pickup: [1, 5], dropoff: [4, 16], priority: 2, release: 62.0}
  - {id: J23, pickup: [8, 19], dropoff: [1, 2], priority: 1, release: 66.0}
  - {id: J24, pickup: [8, 9], dropoff: [12, 14], priority: 1, release: 68.0}
# The paper's system: the improved ACO (Algorithm 1's adaptive step, Algorithm 2's simplification,
# eq. 6's adaptive volatilisation) with the paper's parameters, and load-balancing coordination
# (eqs. 7-9) over record points with a 2 T window. The full colony fits this 22x12 floor: the run
# takes about 2 s of CPU, so nothing is tuned down.
# The exact reference and the uncoordinated baseline are one --set away:
#   workshop-sim run scenarios/workshop_6agv.yaml --set planner.algorithm=astar
#   workshop-sim run scenarios/workshop_6agv.yaml --set coordination.policy=none
# and `workshop-sim compare scenarios/workshop_6agv.yaml --policies none,load-balancing` puts the
# two policies side by side.
planner: {algorithm: aco-improved, ants: 50, iterations: 140, alpha: 1.0, beta: 7.0, rho: 0.4}
coordination: {policy: load-balancing, window: 2.0}
simulation: {until: 1000, replan_after: 3.0}
