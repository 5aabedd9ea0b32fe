"""The onboard agent (`visswarm-fly agent`): one asyncio process per vehicle (docs/agent.md).

    command.py         the CLI subcommand
    agent.py           start-up, shutdown
    mission_wait.py    the mission: its file or the hand-out (and the status while none is there)
    task_supervisor.py the flying agent's tasks, restarted after a crash while it flies
    control_loop.py    the 30 Hz tick: commands, vehicle events, safety, setpoints
    command_gate.py    why a command is unsafe now
    lifecycle_events.py  what the vehicle did and the safety checks -> lifecycle events
    command_intake.py  ground-station commands -> lifecycle -> effects, acknowledgements
    vehicle_events.py  pure: what the vehicle did (airborne, landed, offboard lost)
    effects.py         carrying out the lifecycle's effects on controller and autopilot
    publishing.py      pose and status messages, the run summary
    swarm_step.py      the core SwarmController for one agent
    loop_timing.py     the loop's period statistics
    setpoints.py       ENU commands -> clamped NED setpoints and type masks (pure)
    vehicle.py         the autopilot link through MAVSDK 4 (the only MAVLink edge)
    watchdog.py        the thread that brakes and holds a stalled loop
    run_log.py         structured JSON logs

Its pure state machine, safety decisions and autopilot-link monitor are in
`visswarm_fly.decisions`, shared with the simulator.
"""
