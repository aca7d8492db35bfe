"""Hands: hand files and their specification, URDF hands, loading and hashing a hand, the URDF
of a hand for PyBullet."""
