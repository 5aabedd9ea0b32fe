# A crossing (outsiders): 16 agents (4x4 grid, 6 m apart, planar response) hover about a
# shared goal 15 m up while an outsider of radius 1 m (another aircraft, `world.traffic`)
# crosses the swarm's place at 2 m/s at the swarm's altitude, from 60 m west to 60 m east.
# Each agent sees it as a sphere of its radius (outsider class: observation.classes) and
# moves aside; the bar: no agent's centre within 2 m of the outsider's surface
# (summary.json `closest_outsider`), no contact, and the swarm back about its goal after.
name: crossing
swarm:
  agents: 16
  radius: 0.5
  start:
    grid: {shape: [4, 4, 1], spacing: 6.0, center: [0.0, 0.0, 15.0]}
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
  traffic:
    # [t s, x, y, z m]: 120 m in 60 s, through the swarm's centre at t = 40 s
    - id: 101
      radius: 1.0
      path: [[10.0, -60.0, 0.0, 15.0], [70.0, 60.0, 0.0, 15.0]]
sim:
  duration: 100.0
  seed: 12
flight:
  # Where it may fly for real: a secured agent takes a handed-out mission only with a
  # geofence (the simulator checks only the starts and the targets against it).
  geofence: {min: [-200.0, -200.0, -1.0], max: [200.0, 200.0, 110.0]}
steps:
  - at: 0.0
    name: hover
    target: {agents: all, position: [0.0, 0.0, 15.0]}
