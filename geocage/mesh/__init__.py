"""Meshes: reading and writing, users' object folders and their repairs, normalising, the noise
model, reconstruction, remeshing, convex parts, nearest points and normals, synthetic shapes."""
