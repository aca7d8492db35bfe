"""Hands: hand files and their specification, URDF hands, the URDF of a hand for PyBullet."""
