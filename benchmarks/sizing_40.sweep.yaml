# The 40-run sweep of benchmarks/bench_sweep.py: the sizing workshop, 2 policies x 4 fleet sizes
# x 5 replications, with 120 jobs a run (about 0.5 s of CPU each) so that the runs, not the
# start-up of the workers, dominate.
scenario: ../scenarios/sizing/workshop.yaml
name: sizing_40
replications: 5
seed: 7
set:
  generated_tasks.count: 120
factors:
  coordination.policy: [none, load-balancing]
  fleet.count: [2, 3, 4, 6]
