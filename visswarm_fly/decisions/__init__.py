"""Pure decisions shared by the onboard agent, the simulator and the rehearsal.

- `lifecycle`: the agent's states and what each command or event decides (typed decisions).
- `effects`: what a decision asks the agent to do, in order (the interpreters' vocabulary).
- `safety`: takeoff blockers, command clamps, geofence and altitude checks.
- `autopilot_link`: whether the autopilot link is up, from telemetry times passed in.
- `setpoint_authority`: who holds the setpoint stream (nobody, the control loop, the
  watchdog) and whether the loop commands offboard, with its transitions.

No I/O and no clocks: every time is an argument (s on one monotonic clock). `sim` and
`agent` both import this layer; it imports only `mission` (limits and fences) and numpy.
"""
