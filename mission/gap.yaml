# A gap (obstacles): 16 agents (4x4 grid, 6 m apart, planar response) fly to a shared
# goal 90 m east; on the way stand two buildings (10 m deep, 20 m wide, 20 m tall) with a
# 14 m gap between them, right on the route (the gap is narrower than the swarm, 18 m
# across: it has to close up to pass; the buildings are wide, so the way round is longer
# than the way through). The bar: every agent through the gap, no contact with either
# building (summary.json `contacts`), the centre of mass at the goal.
name: gap
swarm:
  agents: 16
  radius: 0.5
  start:
    grid: {shape: [4, 4, 1], spacing: 6.0, center: [0.0, 0.0, 10.0]}
    jitter: 0.2
observation:
  noise_std: 0.05
controller:
  response: planar
  s_rep: 80.0
  s_att: 2.7
  s_vis: 1.5
  # Drag 0.3 (not the open-sky 0.05), as in every bundled world: pushed aside by the
  # world, the agents would overshoot into each other closer than 3 m.
  drag: 0.3
  target: {kp: 0.2, ki: 0.0, kd: 0.9, max: 0.5}
world:
  obstacles:
    - box: {min: [40.0, -27.0, 0.0], max: [50.0, -7.0, 20.0]}   # south of the gap
    - box: {min: [40.0, 7.0, 0.0], max: [50.0, 27.0, 20.0]}     # north of the gap
sim:
  duration: 150.0
  seed: 13
flight:
  # Where it may fly for real: a secured agent takes a handed-out mission only with a
  # geofence (the simulator checks only the starts and the targets against it).
  geofence: {min: [-200.0, -200.0, -1.0], max: [200.0, 200.0, 110.0]}
steps:
  - at: 0.0
    name: through the gap
    target: {agents: all, position: [90.0, 0.0, 10.0]}
