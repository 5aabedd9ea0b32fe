# Blind spots, vertical (spec section 7): a planar swarm of 25 agents (5x5 grid) in which
# every agent sees only neighbours within 45 degrees of its horizon. The planar response
# survives it: the swarm still settles into a disc at a common altitude.
name: blind-vertical
swarm:
  agents: 25
  radius: 0.5
  start:
    grid: {shape: [5, 5, 1], spacing: 6.0, center: [0.0, 0.0, 10.0]}
    jitter: 0.2
observation:
  blind_spots: vertical
  noise_std: 0.02
controller:
  response: planar
  s_rep: 80.0
  s_att: 2.7
  s_vis: 1.5
  drag: 0.05
sim:
  duration: 120.0
  seed: 6
flight:
  # Where it may fly for real: a secured agent takes a handed-out mission only with a
  # geofence. Generous: a `sim --agents` regrid of a few thousand stays inside; the
  # simulator checks only the starts and the targets against it.
  geofence: {min: [-200.0, -200.0, -1.0], max: [200.0, 200.0, 110.0]}
