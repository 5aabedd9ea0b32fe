"""`visswarm-fly demo`: SITL vehicles, onboard agents and the ground station on one machine."""
