"""The caging scores on a mesh: geodesic balls, Gauss curvature (S2), winding paths (S1), slip
margins, rankings, and score_mesh, which computes them for every ball."""
