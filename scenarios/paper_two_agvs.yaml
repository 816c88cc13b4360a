# The paper's worked example (Section VI, Fig. 9, Tables 3-5): two AGVs on a 10x10 floor.
# Paper labels A{row}{col} are 1-based: A43 = [3, 2]. AGV1 drives A43 -> A48, AGV2 A64 -> A69.
# The paper does not print Fig. 9's obstacles; this layout is the one found by
#   python -m workshop_sim.experiments.paper_layout --seed 2024 --tries 3000 --density 0.3
# (layout 688). With corner cutting on, AGV2's only shortest routes are Table 3's
# A64-A54-A45-A46-A57-A68-A69 and Table 5's A64-A74-A85-A86-A77-A68-A69 (both 7.24 m),
# and A43-A44 has M_1 = 8 segments in its preset range.
name: paper_two_agvs
seed: 7
map:
  grid: |
    ##.......#
    ....##.##.
    .###......
    .#........
    ....##.##.
    .#..###..#
    ....##.#..
    #.#.......
    .........#
    .....#....
  cell_size: 1.0
  connectivity: 8
  corner_cutting: true
agvs:
  - {id: AGV1, start: [3, 2], speed: 1.0}
  - {id: AGV2, start: [5, 3], speed: 1.0}
tasks:
  # AGV1 is planned first (more urgent), as in the paper.
  - {id: J1, dropoff: [3, 7], priority: 0, release: 0.0, agv: AGV1}
  - {id: J2, dropoff: [5, 8], priority: 1, release: 0.0, agv: AGV2}
planner: {algorithm: astar}
# policy none shows Table 3's conflict; --set coordination.policy=load-balancing gives Table 5.
coordination: {policy: none, window: 2.0}
simulation: {until: 100, replan_after: 3.0}
