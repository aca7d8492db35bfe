"""Grasp synthesis: the net of points, placing a hand on the ball, approach and autoclose, the closed hand of a grasp."""
