# Head-on in a one-lane corridor with a passing bay halfway.
# AGV1 (urgent) drives west to east, AGV2 east to west. They meet past the bay:
# the wait-for cycle is detected at once; AGV2 cannot clear it (the bay is behind
# AGV1), so AGV1 backs into the bay, lets AGV2 pass, and continues.
name: corridor_passing_bay
seed: 7
map:
  grid: |
    ############
    #..........#
    #####.######
    ############
  cell_size: 1.0
  connectivity: 8
  corner_cutting: false
agvs:
  - {id: AGV1, start: [1, 1], speed: 1.0}
  - {id: AGV2, start: [1, 10], speed: 1.0}
tasks:
  - {id: J1, dropoff: [1, 10], priority: 0, release: 0.0, agv: AGV1}
  - {id: J2, dropoff: [1, 1], priority: 1, release: 0.0, agv: AGV2}
planner: {algorithm: astar}
coordination: {policy: none, window: 2.0}
simulation: {until: 200, replan_after: 3.0}
