"""Simulation in PyBullet: bodies and worlds, tracing, the shake test (verify) and the escape search (certify)."""
