"""Simulation in PyBullet: bodies and worlds, a hand in a world (builders, reach, sampling),
tracing, the shake test (verify), the escape search (certify) and the records they store.

Importing this package imports PyBullet once with standard output pointing at standard
error, so that its build banner never reaches a command's standard output (every module
that imports pybullet lives here or in :mod:`geocage.grasp`, which imports this package
first)."""


def _import_pybullet_quietly() -> None:
    """PyBullet prints its build banner ("pybullet build time: ...") on standard output
    when it is first imported; import it here once with standard output pointing at
    standard error, so that what a command prints on stdout is only its own output.
    Does nothing if PyBullet is missing or already imported (the set-up checks report a
    missing library themselves)."""
    import importlib.util
    import os
    import sys

    if "pybullet" in sys.modules or importlib.util.find_spec("pybullet") is None:
        return
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):
        return
    try:
        os.dup2(2, 1)
        try:
            import pybullet  # noqa: F401
        except Exception:  # noqa: BLE001 - a broken install is reported where pybullet is used
            pass
        try:
            import ctypes

            ctypes.CDLL(None).fflush(None)  # the banner sits in C's stdout buffer until flushed
        except (OSError, AttributeError):
            pass
    finally:
        os.dup2(saved, 1)
        os.close(saved)


_import_pybullet_quietly()
