# A two-lane four-way crossing: four AGVs enter the 2x2 intersection at the same time,
# one from each side, each heading straight across. With 4-connectivity the four
# requests form one wait-for cycle; the least urgent AGV backs off and the rest flow.
name: four_way_crossing
seed: 7
map:
  grid: |
    ###..###
    ###..###
    ###..###
    ........
    ........
    ###..###
    ###..###
    ###..###
  cell_size: 1.0
  connectivity: 4
  corner_cutting: false
agvs:
  - {id: N, start: [0, 3], speed: 1.0}
  - {id: S, start: [7, 4], speed: 1.0}
  - {id: W, start: [4, 0], speed: 1.0}
  - {id: E, start: [3, 7], speed: 1.0}
tasks:
  - {id: JN, dropoff: [7, 3], priority: 0, release: 0.0, agv: N}
  - {id: JS, dropoff: [0, 4], priority: 0, release: 0.0, agv: S}
  - {id: JW, dropoff: [4, 7], priority: 1, release: 0.0, agv: W}
  - {id: JE, dropoff: [3, 0], priority: 1, release: 0.0, agv: E}
planner: {algorithm: astar}
coordination: {policy: none, window: 2.0}
simulation: {until: 200, replan_after: 3.0}
