"""FADAR over Eclipse Zenoh: key space, message schemas, geodesy, sessions and the exchange.

FADAR is the agents' position exchange that stands in for the vision sensor's detections
in real flight: each agent publishes its own RTK pose, everyone converts the others' poses
to local ENU about the mission origin and feeds them to the swarm controller.
"""
