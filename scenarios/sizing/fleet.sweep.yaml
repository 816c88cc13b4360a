# How many AGVs does scenarios/sizing/workshop.yaml need?  Run it with
#   workshop-sim sweep scenarios/sizing/fleet.sweep.yaml --out sweeps/sizing
# and read the knee in sweep.png (the smallest fleet within 5 % of the best throughput).
scenario: workshop.yaml
name: sizing
replications: 3
seed: 42
factors:
  coordination.policy: [none, load-balancing]
  fleet.count: [1, 2, 3, 4, 6]
