# Limited range (spec section 7): 27 agents (3x3x3 grid, spherical response) that detect
# neighbours only within 15 m. With the default S_att the swarm tears; a slightly
# stronger attraction (S_att 3.0 instead of 2.7) keeps it in one piece.
name: limited-range
swarm:
  agents: 27
  radius: 0.5
  start:
    grid: {shape: [3, 3, 3], spacing: 6.0, center: [0.0, 0.0, 20.0]}
    jitter: 0.2
observation:
  range: 15.0
  noise_std: 0.05
controller:
  response: spherical
  s_rep: 80.0
  s_att: 3.0
  s_vis: 1.5
  drag: 0.05
sim:
  duration: 120.0
  seed: 8
flight:
  # Where it may fly for real: a secured agent takes a handed-out mission only with a
  # geofence. Generous: a `sim --agents` regrid of a few thousand stays inside; the
  # simulator checks only the starts and the targets against it.
  geofence: {min: [-200.0, -200.0, -1.0], max: [200.0, 200.0, 110.0]}
