# A forest (obstacles): 25 agents (5x5 grid, 6 m apart, planar response) fly to a shared
# goal 90 m east through 25 poles (radius 0.3 m, 30 m tall) on a staggered 10 m lattice:
# five rows 10 m apart from x = 30 m, every other row shifted 5 m north. Each agent sees the
# poles in its picture beside its peers and answers them with the obstacle class's law
# (observation.classes, defaults: docs/model.md, "Obstacles and outsiders"). The bar: the
# centre of mass within 5 m of the goal, no contact with a pole (summary.json `contacts`).
# It is flown at the simulator's default speed limit (5 m/s; the agents reach the poles at
# ~3 m/s): the obstacle law's lookahead counts a pole flown toward as nearer by the way
# covered in 1 s, so an agent brakes and turns in time.
name: forest
swarm:
  agents: 25
  radius: 0.5
  start:
    grid: {shape: [5, 5, 1], spacing: 6.0, center: [0.0, 0.0, 10.0]}
    jitter: 0.2
observation:
  noise_std: 0.05
controller:
  response: planar
  s_rep: 80.0
  s_att: 2.7
  s_vis: 1.5
  # Drag 0.3 (not the open-sky 0.05): squeezed between the poles at 0.05, the agents
  # overshoot into each other closer than 3 m (min d_min 2.5 m on seeds 11-13); at 0.3,
  # 3.5-3.9 m on seeds 11-15, and the swarm settles on the goal as compactly.
  drag: 0.3
  target: {kp: 0.2, ki: 0.0, kd: 0.9, max: 0.5}
world:
  obstacles:
    # x = 30 m
    - cylinder: {center: [30.0, -20.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [30.0, -10.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [30.0, 0.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [30.0, 10.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [30.0, 20.0], radius: 0.3, bottom: 0.0, top: 30.0}
    # x = 40 m
    - cylinder: {center: [40.0, -15.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [40.0, -5.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [40.0, 5.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [40.0, 15.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [40.0, 25.0], radius: 0.3, bottom: 0.0, top: 30.0}
    # x = 50 m
    - cylinder: {center: [50.0, -20.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [50.0, -10.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [50.0, 0.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [50.0, 10.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [50.0, 20.0], radius: 0.3, bottom: 0.0, top: 30.0}
    # x = 60 m
    - cylinder: {center: [60.0, -15.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [60.0, -5.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [60.0, 5.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [60.0, 15.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [60.0, 25.0], radius: 0.3, bottom: 0.0, top: 30.0}
    # x = 70 m
    - cylinder: {center: [70.0, -20.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [70.0, -10.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [70.0, 0.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [70.0, 10.0], radius: 0.3, bottom: 0.0, top: 30.0}
    - cylinder: {center: [70.0, 20.0], radius: 0.3, bottom: 0.0, top: 30.0}
sim:
  duration: 120.0
  seed: 11
flight:
  # Where it may fly for real: a secured agent takes a handed-out mission only with a
  # geofence (the simulator checks only the starts and the targets against it).
  geofence: {min: [-200.0, -200.0, -1.0], max: [200.0, 200.0, 110.0]}
steps:
  - at: 0.0
    name: through the forest
    target: {agents: all, position: [90.0, 0.0, 10.0]}
