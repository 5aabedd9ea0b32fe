# Emergent flocking (spec section 7): 27 agents (3x3x3 grid, spherical response) with
# self-propulsion toward 2 m/s and the turning limiter K = 0.5, inside a walled cube of
# 100 m. The flock flies one direction and re-aligns after each wall (polarization ~0.9).
# Started from rest, this 3-D swarm mills for minutes (polarization ~0.15) before any
# direction wins, so a 10 s direction goal kicks it off; after the release nothing but
# vision, propulsion and the limiter keeps it flocking. The wall planes also hold any agent
# that would reach them.
name: emergent-flocking
swarm:
  agents: 27
  radius: 0.5
  start:
    grid: {shape: [3, 3, 3], spacing: 6.0, center: [0.0, 0.0, 50.0]}
    jitter: 0.2
observation:
  noise_std: 0.05
controller:
  response: spherical
  s_rep: 80.0
  s_att: 2.7
  s_vis: 1.5
  drag: 0.05
  turning: 0.5
  speed: {target: 2.0, kp: 0.9, ki: 0.1, kd: 0.5, max: 0.5}
  walls: {min: [-50.0, -50.0, 0.0], max: [50.0, 50.0, 100.0], reach: 15.0, gain: 3.0}
sim:
  duration: 240.0
  seed: 5
flight:
  # Where it may fly for real: a secured agent takes a handed-out mission only with a
  # geofence. Generous: a `sim --agents` regrid of a few thousand stays inside; the
  # simulator checks only the starts and the targets against it.
  geofence: {min: [-200.0, -200.0, -1.0], max: [200.0, 200.0, 110.0]}
steps:
  - at: 0.0
    name: kick-off direction
    target: {agents: all, direction: [1.0, 0.0, 0.0]}
  - at: 10.0
    name: release, flock on its own
    release: {agents: all}
