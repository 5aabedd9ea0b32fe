# Default fleet of the SITL stub (`visswarm-fly sitl --fleet sitl/fleet.yaml`).
# Every key is optional; the values below are the defaults. Unknown keys are errors.
#
# Vehicle i (0-based): MAVLink system id i+1, component 1; it sends to
# 127.0.0.1:(14540+i) and listens on 14580+i (`--base-port` moves the 14540).

# How many vehicles (`--count` overrides; with `homes` given it defaults to their number).
count: 1

# Geodetic reference, the same as the mission files' default `origin`.
origin: {lat: 50.0764, lon: 14.4180, alt: 300.0}   # deg, deg, m AMSL (the ground)

# Without `homes`, vehicle i's home is `origin` moved i * spacing metres east.
spacing: 6.0   # m

# Explicit homes, one per vehicle (vehicles beyond the list continue the row above).
# Each is {lat, lon, alt} or {north, east[, alt]} metres from `origin`.
# LOCAL_POSITION_NED of a vehicle is relative to its OWN home (as on PX4).
homes: null
#  - {north: 0.0, east: 0.0}
#  - {lat: 50.07645, lon: 14.41810, alt: 300.0}

physics_hz: 100   # Hz, physics and telemetry scheduler rate (>= 100)
lag: 0.1          # s, first-order lag between commanded and actual acceleration

# Wind, as the disturbance acceleration it causes (m/s^2, NED): steady + seeded gusts.
wind: null
#  steady: [0.2, 0.0, 0.0]   # m/s^2 north, east, down
#  gust_std: 0.3             # m/s^2 per axis
#  gust_tau: 2.0             # s, gust correlation time
#  seed: 0

# A 4S battery that drains linearly with armed time.
battery: {cells: 4, endurance: 1200.0, capacity_mah: 5000.0}   # endurance in s

# PX4 parameter overrides for every vehicle (see docs/sitl.md for the table).
params: {}
#  MIS_TAKEOFF_ALT: 2.5
#  COM_OF_LOSS_T: 1.0

# Extra UDP destinations every vehicle streams to, e.g. QGroundControl.
outputs: []
#  - "127.0.0.1:14550"
