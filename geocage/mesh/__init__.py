"""Meshes: reading and writing, normalising, the noise model, reconstruction, remeshing, convex parts, users' object folders."""
