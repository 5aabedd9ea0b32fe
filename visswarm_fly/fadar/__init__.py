"""FADAR over Eclipse Zenoh: key space, message schemas, geodesy, sessions and the exchange.

FADAR (formation-aware data relay) is the position exchange between agents that stands in
for the vision sensor's detections in real flight: each agent publishes its own RTK pose,
everyone converts the others' poses to local ENU about the mission origin.
"""
