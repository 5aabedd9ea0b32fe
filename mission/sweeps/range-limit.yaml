# The range-limit study (the thesis, limited range): does the swarm of limited-range.yaml
# (27 agents, spherical response) stay in one piece, for each attraction strength S_att and
# detection range? torn_apart's mean over the seeds is the fraction of runs that tore.
mission: limited-range
vary:
  controller.s_att: [2.4, 2.7, 3.0, 3.3]
  observation.range: [10.0, 15.0, 20.0]
seeds: {count: 10, root: 2024}
set: {sim.duration: 120.0}
collect: [torn_apart, groups, min_dmin, collided, mean_davgmin]
