"""The caging scores on a mesh: geodesic balls, Gauss curvature (S2), winding paths (S1), slip margins, rankings."""
