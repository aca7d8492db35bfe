"""The system libraries and compiled modules the project needs, checked before any work.

Three checks, run by ``make``: ``system`` and ``imports`` by ``make venv`` (and so by
``make test`` and ``make run``), ``tex`` by ``make test`` only:

``python3 geocage/sysdeps.py system [--install]``
    Before the virtual environment exists (standard library only, any Python 3).
    Every shared object in :data:`SYSTEM_LIBRARIES` is looked up by what it
    provides (``dlopen`` of its soname), not by a package list, so a distribution
    that has the libraries under other package names passes. Missing ones are
    installed with ``apt-get`` when ``--install`` is given, the process is root and
    ``apt-get`` exists; otherwise one sentence names the packages to install and
    the exit status is 1.

``python3 geocage/sysdeps.py tex [--install]``
    Before the tests (``make test`` only; running the pipeline needs no TeX): pdflatex
    with booktabs and siunitx, and pdftoppm, which the tests use to compile
    ``table1.tex`` and render it; installed with ``apt-get`` the same way.

``python -m geocage.sysdeps imports``
    After ``pip install``: imports every compiled dependency in
    :data:`COMPILED_MODULES`, each in its own interpreter (one crash cannot hide the
    others), and checks that the MeshLab filters the stages call exist
    (:data:`MESHLAB_FILTERS`: pymeshlab loads filters as plugins and silently drops
    a plugin whose libraries are missing, which shows only later as an
    AttributeError). A failure names the module, the library it could not load and
    the Debian/Ubuntu package that provides it; exit status 1.

:func:`meshlab_filter` is what the stages call instead of ``getattr(meshset, name)``,
so a missing filter is the same clear message there too.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import re
import shutil
import subprocess
import sys

# soname -> Debian/Ubuntu package. What the wheels of open3d, pymeshlab and their
# plugins load from the system at import time (found with ldd on a minimal Debian 12,
# see .ci/fresh-debian).
SYSTEM_LIBRARIES = {
    "libusb-1.0.so.0": "libusb-1.0-0",   # open3d
    "libEGL.so.1": "libegl1",            # open3d
    "libGL.so.1": "libgl1",              # pymeshlab
    "libOpenGL.so.0": "libopengl0",      # pymeshlab's filter plugins (libfilter_meshing.so, libio_base.so, ...)
}
# Libraries a failed import may name that are not in SYSTEM_LIBRARIES, for the message.
KNOWN_PACKAGES = {
    **SYSTEM_LIBRARIES,
    "libgomp.so.1": "libgomp1",
    "libGLX.so.0": "libglx0",
    "libGLdispatch.so.0": "libglvnd0",
    "libX11.so.6": "libx11-6",
    "libXext.so.6": "libxext6",
    "libstdc++.so.6": "libstdc++6",
    "libgfortran.so.5": "libgfortran5",
}
# import name -> distribution name, as pyproject.toml lists them
COMPILED_MODULES = {
    "open3d": "open3d",
    "pymeshlab": "pymeshlab",
    "pybullet": "pybullet",
    "coacd": "coacd",
    "gpytoolbox": "gpytoolbox",
    "potpourri3d": "potpourri3d",
    "manifold3d": "manifold3d",
    "numba": "numba",
}
# Every pymeshlab MeshSet filter a stage calls.
MESHLAB_FILTERS = (
    "generate_surface_reconstruction_screened_poisson",   # reconstruct
    "meshing_repair_non_manifold_edges",                  # reconstruct
    "meshing_repair_non_manifold_vertices",               # reconstruct
    "meshing_close_holes",                                # reconstruct
    "meshing_decimation_quadric_edge_collapse",           # remesh
)
# What the tests need to compile Table I into a PDF and render it: command -> package,
# and LaTeX packages (found with kpsewhich) -> Debian/Ubuntu package. Not needed to run.
TEX_TOOLS = {"pdflatex": "texlive-latex-base", "kpsewhich": "texlive-latex-base", "pdftoppm": "poppler-utils"}
TEX_FILES = {"booktabs.sty": "texlive-latex-recommended", "siunitx.sty": "texlive-science"}
MISSING_SO = re.compile(r"(lib[\w.+-]*\.so(?:\.\d+)*)")


class MissingSystemLibrary(RuntimeError):
    """A compiled dependency cannot work on this machine; the message says what to install."""


# ----------------------------------------------------------------------------- shared objects


def library_loads(soname: str) -> bool:
    """Whether the dynamic loader finds and loads ``soname`` (e.g. ``libEGL.so.1``)."""
    try:
        ctypes.CDLL(soname)
    except OSError:
        return False
    return True


def missing_libraries(libraries: dict | None = None) -> dict:
    """``{soname: package}`` of the libraries that do not load here."""
    libraries = SYSTEM_LIBRARIES if libraries is None else libraries
    return {name: package for name, package in libraries.items() if not library_loads(name)}


def install_sentence(missing: dict) -> str:
    """The one sentence that says what to install."""
    names = ", ".join(sorted(missing))
    packages = " ".join(sorted(set(missing.values())))
    return (f"the system libraries {names} are missing (open3d and pymeshlab load them at import time): "
            f"install them (Debian/Ubuntu: sudo apt-get install {packages}) and run make again.")


def _apt_install(packages: list[str], log, why: str = "system libraries for open3d and pymeshlab") -> bool:
    quiet = ["-y", "-qq", "--no-install-recommends"]
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    log(f"installing {' '.join(packages)} ({why})")
    if subprocess.run(["apt-get", "install", *quiet, *packages], env=env,
                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode == 0:
        return True
    # a fresh machine has no package lists yet
    if subprocess.run(["apt-get", "update", "-qq"], env=env, stdout=subprocess.DEVNULL).returncode != 0:
        return False
    return subprocess.run(["apt-get", "install", *quiet, *packages], env=env,
                          stdout=subprocess.DEVNULL).returncode == 0


def can_install() -> bool:
    """Root, with apt-get, and not told otherwise (GEOCAGE_NO_SYSTEM_INSTALL=1)."""
    if os.environ.get("GEOCAGE_NO_SYSTEM_INSTALL") == "1":
        return False
    return hasattr(os, "geteuid") and os.geteuid() == 0 and shutil.which("apt-get") is not None


def ensure_system_libraries(install: bool, libraries: dict | None = None, log=print) -> int:
    """Check (and where allowed install) the system libraries; 0 when all load."""
    libraries = SYSTEM_LIBRARIES if libraries is None else libraries
    missing = missing_libraries(libraries)
    if not missing:
        return 0
    if install and can_install():
        if _apt_install(sorted(set(missing.values())), log):
            missing = missing_libraries(missing)
            if not missing:
                return 0
    print(f"error: {install_sentence(missing)}", file=sys.stderr)
    return 1


def missing_tex() -> dict:
    """``{what: package}`` of the TeX commands and LaTeX packages the tests need and lack."""
    missing = {tool: package for tool, package in TEX_TOOLS.items() if shutil.which(tool) is None}
    if "kpsewhich" in missing:
        return {**missing, **TEX_FILES}
    for name, package in TEX_FILES.items():
        found = subprocess.run(["kpsewhich", name], capture_output=True, text=True)
        if found.returncode != 0 or not found.stdout.strip():
            missing[name] = package
    return missing


def ensure_tex(install: bool, log=print) -> int:
    """Check (and where allowed install) what compiling Table I needs; 0 when all is there."""
    missing = missing_tex()
    if missing and install and can_install():
        _apt_install(sorted(set(missing.values())), log, why="TeX, to compile Table I in the tests")
        missing = missing_tex()
    if not missing:
        return 0
    print(f"error: {', '.join(sorted(missing))} are missing (the tests compile reports/table1.tex with pdflatex "
          f"and render it with pdftoppm): install them (Debian/Ubuntu: sudo apt-get install "
          f"{' '.join(sorted(set(missing.values())))}) and run make test again.", file=sys.stderr)
    return 1


# ----------------------------------------------------------------------------- imports


def explain_import_error(module: str, message: str) -> str:
    """A one-line explanation of why ``module`` failed to import."""
    found = MISSING_SO.search(message)
    if found and ("cannot open shared object" in message or "not found" in message):
        library = found.group(1)
        package = KNOWN_PACKAGES.get(library)
        where = f"Debian/Ubuntu package {package}" if package else "install the package that provides it"
        return (f"{module} cannot load the system library {library} ({where}: "
                f"sudo apt-get install {package or '...'})")
    return f"{module} failed to import: {message.strip().splitlines()[-1] if message.strip() else 'no message'}"


def _probe(module: str) -> tuple[bool, str]:
    """Import ``module`` in a fresh interpreter; (ok, the error text)."""
    code = (f"import {module}\n" if module != "pymeshlab" else
            "import pymeshlab, sys\n"
            f"missing = [f for f in {MESHLAB_FILTERS!r} if not hasattr(pymeshlab.MeshSet(), f)]\n"
            "sys.exit('pymeshlab lacks the MeshLab filters ' + ', '.join(missing)) if missing else None\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    return done.returncode == 0, (done.stderr or done.stdout)


def missing_filter_message(missing: list[str]) -> str:
    """What to say when pymeshlab lacks filters: a plugin of it could not load its libraries."""
    absent = missing_libraries()
    cause = (f"its plugins cannot load {', '.join(sorted(absent))} "
             f"(Debian/Ubuntu: sudo apt-get install {' '.join(sorted(set(absent.values())))})" if absent else
             "a plugin could not load its system libraries (run ldd on the plugins in "
             "pymeshlab/lib/plugins to see which)")
    return f"pymeshlab lacks the MeshLab filters {', '.join(missing)}: {cause}"


def check_imports(modules: dict | None = None, log=print) -> int:
    """Import every compiled dependency; 0 when all work, else 1 with one line per failure."""
    modules = COMPILED_MODULES if modules is None else modules
    failures = []
    for module in modules:
        ok, error = _probe(module)
        if ok:
            continue
        if module == "pymeshlab" and "lacks the MeshLab filters" in error:
            names = error.strip().splitlines()[-1].split("filters ", 1)[1].split(", ")
            failures.append(missing_filter_message(names))
        else:
            failures.append(explain_import_error(module, error))
    for line in failures:
        print(f"error: {line}", file=sys.stderr)
    if not failures:
        log(f"checked {len(modules)} compiled modules and {len(MESHLAB_FILTERS)} MeshLab filters: all load")
    return 1 if failures else 0


def meshlab_filter(meshset, name: str):
    """``getattr(meshset, name)``, or a MissingSystemLibrary that says why the filter is absent."""
    try:
        return getattr(meshset, name)
    except AttributeError:
        raise MissingSystemLibrary(missing_filter_message([name])) from None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="check", required=True)
    system = sub.add_parser("system", help="the shared libraries the wheels load (standard library only)")
    system.add_argument("--install", action="store_true", help="apt-get install what is missing when root")
    sub.add_parser("imports", help="import every compiled dependency and check pymeshlab's filters")
    tex = sub.add_parser("tex", help="pdflatex, booktabs, siunitx and pdftoppm, for the tests (standard library only)")
    tex.add_argument("--install", action="store_true", help="apt-get install what is missing when root")
    args = parser.parse_args(argv)
    if args.check == "system":
        return ensure_system_libraries(args.install)
    if args.check == "tex":
        return ensure_tex(args.install)
    return check_imports()


if __name__ == "__main__":
    sys.exit(main())
