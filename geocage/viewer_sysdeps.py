"""What screenshots of Rerun's own viewer need on a machine without a screen, checked by ``make test``.

``python3 geocage/viewer_sysdeps.py [--install]`` (standard library only, like geocage/sysdeps.py,
whose installer it uses): xvfb-run and xauth (a virtual X server) and Mesa's software Vulkan
driver, lavapipe (the viewer renders with wgpu on Vulkan). Missing ones are installed with
``apt-get`` when ``--install`` is given, the process is root and ``apt-get`` exists; otherwise
one sentence names the packages to install and the exit status is 1.

(A module of its own, not a part of geocage/sysdeps.py: every stage imports that one, so an
edit there would change every stage's cache key.)
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys

try:
    from geocage import sysdeps
except ImportError:  # run as a script before the virtual environment exists
    import sysdeps

VIEWER_TOOLS = {"xvfb-run": "xvfb", "xauth": "xauth"}  # command -> Debian/Ubuntu package
VULKAN_ICDS = "/usr/share/vulkan/icd.d"
LAVAPIPE = ("lvp_icd", "mesa-vulkan-drivers")  # the ICD file's name starts with this; its package


def lavapipe_icd() -> str | None:
    """The path of Mesa's software Vulkan driver's ICD file, or None."""
    try:
        names = sorted(os.listdir(VULKAN_ICDS))
    except OSError:
        return None
    found = [n for n in names if n.startswith(LAVAPIPE[0]) and n.endswith(".json")]
    return os.path.join(VULKAN_ICDS, found[0]) if found else None


def missing_viewer() -> dict:
    """``{what: package}`` of what a screenshot of Rerun's viewer needs and this machine lacks."""
    missing = {tool: package for tool, package in VIEWER_TOOLS.items() if shutil.which(tool) is None}
    if lavapipe_icd() is None:
        missing["Mesa's software Vulkan driver"] = LAVAPIPE[1]
    return missing


def ensure_viewer(install: bool, log=print) -> int:
    """Check (and where allowed install) what screenshots of the viewer need; 0 when all is there."""
    missing = missing_viewer()
    if missing and install and sysdeps.can_install():
        sysdeps._apt_install(sorted(set(missing.values())), log,
                             why="a virtual screen and software Vulkan, for screenshots of Rerun's viewer")
        missing = missing_viewer()
    if not missing:
        return 0
    print(f"error: {', '.join(sorted(missing))} are missing (the tests take screenshots of Rerun's viewer on a "
          f"virtual screen): install them (Debian/Ubuntu: sudo apt-get install "
          f"{' '.join(sorted(set(missing.values())))}) and run make test again.", file=sys.stderr)
    return 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--install", action="store_true", help="apt-get install what is missing when root")
    return ensure_viewer(parser.parse_args(argv).install)


if __name__ == "__main__":
    sys.exit(main())
