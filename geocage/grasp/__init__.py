"""Grasp synthesis: the net of points, placing a hand on the ball, approach and autoclose, and the
closed hand of a grasp."""

import geocage.sim  # noqa: F401  (PyBullet imported quietly before grasp's modules import it)
