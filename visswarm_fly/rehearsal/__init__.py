"""Rehearsal: a mission through the whole flight stack in one process, on virtual time."""
