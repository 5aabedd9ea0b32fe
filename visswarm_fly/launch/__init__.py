"""Real processes on one machine: SITL, agents, ground station, relays, fault injection."""
