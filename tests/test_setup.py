"""The set-up's checks of system libraries and compiled modules (geocage/sysdeps.py).

The full proof on a brand-new machine is .ci/fresh-debian (minutes, not part of make test);
these tests check the messages by simulating what is missing.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from geocage import sysdeps

ROOT = Path(__file__).resolve().parent.parent


def test_this_machine_has_every_system_library_and_module():
    assert sysdeps.missing_libraries() == {}
    assert sysdeps.check_imports(log=lambda message: None) == 0


def test_system_check_runs_with_the_standard_library_only():
    # make runs it with the system python before the venv exists: no geocage import, no third-party module
    done = subprocess.run([sys.executable, "-S", str(ROOT / "geocage" / "sysdeps.py"), "system"],
                          capture_output=True, text=True, cwd="/")
    assert done.returncode == 0, done.stderr


def test_library_lookup_is_by_soname():
    assert sysdeps.library_loads("libc.so.6")
    assert not sysdeps.library_loads("libgeocage-does-not-exist.so.7")


def test_missing_library_without_root_names_the_packages(monkeypatch, capsys):
    absent = {"libEGL.so.1", "libOpenGL.so.0"}
    monkeypatch.setattr(sysdeps, "library_loads", lambda name: name not in absent)
    monkeypatch.setenv("GEOCAGE_NO_SYSTEM_INSTALL", "1")
    calls = []
    monkeypatch.setattr(sysdeps, "_apt_install", lambda packages, log: calls.append(packages) or True)
    assert sysdeps.ensure_system_libraries(install=True) == 1
    assert calls == []  # not allowed to install: nothing tried
    error = capsys.readouterr().err.strip()
    assert error.count("\n") == 0  # one sentence
    assert error == ("error: the system libraries libEGL.so.1, libOpenGL.so.0 are missing (open3d and pymeshlab "
                     "load them at import time): install them (Debian/Ubuntu: sudo apt-get install libegl1 "
                     "libopengl0) and run make again.")


def test_this_machine_can_compile_the_latex_table():
    """make test installs pdflatex, booktabs, siunitx and pdftoppm before the tests."""
    assert sysdeps.missing_tex() == {}


def test_missing_tex_without_root_names_the_packages_and_as_root_installs_them(monkeypatch, capsys):
    monkeypatch.setattr(sysdeps.shutil, "which", lambda tool: None if tool in ("pdflatex", "kpsewhich") else "/bin/x")
    monkeypatch.setenv("GEOCAGE_NO_SYSTEM_INSTALL", "1")
    assert sysdeps.ensure_tex(install=True) == 1
    error = capsys.readouterr().err.strip()
    assert error.count("\n") == 0 and "sudo apt-get install texlive-latex-base texlive-latex-recommended " \
        "texlive-science" in error and "siunitx.sty" in error
    monkeypatch.setattr(sysdeps, "can_install", lambda: True)
    installed = []
    monkeypatch.setattr(sysdeps, "_apt_install", lambda packages, log, why="": installed.append(packages) or True)
    monkeypatch.setattr(sysdeps, "missing_tex", lambda: {} if installed else {"pdflatex": "texlive-latex-base"})
    assert sysdeps.ensure_tex(install=True) == 0
    assert installed == [["texlive-latex-base"]]


def test_missing_library_as_root_is_installed_with_apt(monkeypatch, capsys):
    absent = {"libGL.so.1"}
    monkeypatch.setattr(sysdeps, "library_loads", lambda name: name not in absent)
    monkeypatch.setattr(sysdeps, "can_install", lambda: True)

    def install(packages, log):
        absent.clear()
        return packages == ["libgl1"]

    monkeypatch.setattr(sysdeps, "_apt_install", install)
    assert sysdeps.ensure_system_libraries(install=True) == 0
    assert capsys.readouterr().err == ""


def test_failed_apt_install_still_says_what_to_install(monkeypatch, capsys):
    monkeypatch.setattr(sysdeps, "library_loads", lambda name: name != "libusb-1.0.so.0")
    monkeypatch.setattr(sysdeps, "can_install", lambda: True)
    monkeypatch.setattr(sysdeps, "_apt_install", lambda packages, log: False)
    assert sysdeps.ensure_system_libraries(install=True) == 1
    assert "sudo apt-get install libusb-1.0-0" in capsys.readouterr().err


def test_import_error_names_library_and_package():
    message = "ImportError: libEGL.so.1: cannot open shared object file: No such file or directory"
    assert sysdeps.explain_import_error("open3d", message) == (
        "open3d cannot load the system library libEGL.so.1 (Debian/Ubuntu package libegl1: "
        "sudo apt-get install libegl1)")
    other = sysdeps.explain_import_error("coacd", "Traceback ...\nModuleNotFoundError: No module named 'coacd'")
    assert other == "coacd failed to import: ModuleNotFoundError: No module named 'coacd'"


def test_import_check_reports_each_failure(capsys):
    assert sysdeps.check_imports({"json": "json", "geocage_no_such_module": "x"}, log=lambda m: None) == 1
    error = capsys.readouterr().err
    assert "geocage_no_such_module failed to import: ModuleNotFoundError" in error
    assert "json" not in error


def test_missing_meshlab_filter_is_a_clear_error_in_the_stages(monkeypatch):
    import pymeshlab

    from geocage.mesh import remesh

    class PluginLess:  # a MeshSet whose filter plugin failed to load
        def add_mesh(self, mesh):
            pass

    monkeypatch.setattr(pymeshlab, "MeshSet", PluginLess)
    monkeypatch.setattr(sysdeps, "library_loads", lambda name: name != "libOpenGL.so.0")
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    with pytest.raises(sysdeps.MissingSystemLibrary) as error:
        remesh.decimate(vertices, faces, 2)
    assert str(error.value) == (
        "pymeshlab lacks the MeshLab filters meshing_decimation_quadric_edge_collapse: its plugins cannot "
        "load libOpenGL.so.0 (Debian/Ubuntu: sudo apt-get install libopengl0)")
    assert isinstance(error.value, RuntimeError)  # the scheduler reports it as the task's failure


def test_every_meshlab_filter_the_stages_call_is_checked():
    import re

    called = set()
    for path in [*(ROOT / "stages").glob("*.py"), *(ROOT / "geocage").rglob("*.py")]:
        called |= set(re.findall(r'meshlab_filter\(meshset, "(\w+)"\)', path.read_text()))
        assert not re.search(r"meshset\.(meshing|generate|compute|apply)_", path.read_text()), path
    assert called == set(sysdeps.MESHLAB_FILTERS)


def test_makefile_runs_both_checks():
    text = (ROOT / "Makefile").read_text()
    assert "geocage/sysdeps.py system --install" in text
    assert "-m geocage.sysdeps imports" in text
