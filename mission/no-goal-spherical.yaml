# No goal, spherical response (spec section 7): 27 agents start on a 3x3x3 grid 6 m apart
# and settle into a crystal-like ball that stays nearly still. A little observation noise
# (spec section 7) breaks the perfect symmetry of the grid start.
name: no-goal-spherical
swarm:
  agents: 27
  radius: 0.5
  start:
    grid: {shape: [3, 3, 3], spacing: 6.0, center: [0.0, 0.0, 20.0]}
    jitter: 0.2
observation:
  noise_std: 0.05
controller:
  response: spherical
  s_rep: 80.0
  s_att: 2.7
  s_vis: 1.5
  drag: 0.05
sim:
  duration: 120.0
  seed: 1
flight:
  # Where it may fly for real: a secured agent takes a handed-out mission only with a
  # geofence. Generous: a `sim --agents` regrid of a few thousand stays inside; the
  # simulator checks only the starts and the targets against it.
  geofence: {min: [-200.0, -200.0, -1.0], max: [200.0, 200.0, 110.0]}
