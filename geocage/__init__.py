"""Shared library code of the geocage pipeline (caging with geodesic balls), by topic in
its subpackages (docs/index.md draws the layout)."""
