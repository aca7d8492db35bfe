"""Shared library code of the geocage pipeline (caging with geodesic balls)."""
