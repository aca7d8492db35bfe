"""Code identity: keys follow what the code means, found from the imports.

Each test works on a copy of the project's source tree, edits one module at a time and
asks the cache which task keys moved."""

from __future__ import annotations

import ast
import modulefinder
import shutil
from pathlib import Path

import pytest

from geocage.workflow import cache
from geocage.workflow.codeid import find_cycle, import_closure, import_graph, module_digest, module_name

ROOT = Path(__file__).resolve().parent.parent
STAGES = sorted(p.stem for p in (ROOT / "stages").glob("*.py") if p.stem != "__init__")
PROJECT_MODULES = sorted(p.relative_to(ROOT).as_posix() for package in ("geocage", "stages")
                         for p in (ROOT / package).rglob("*.py"))


@pytest.fixture
def tree(tmp_path, monkeypatch):
    """A copy of geocage/ and stages/ that the cache reads its code identities from."""
    for package in ("geocage", "stages"):
        shutil.copytree(ROOT / package, tmp_path / package, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(cache, "PROJECT_ROOT", tmp_path)
    return tmp_path


def keys(monkeypatch) -> dict[str, str]:
    """The key of one fixed task of every stage, from the code identity as it is now."""
    monkeypatch.setattr(cache, "_SOURCE_FILES", {})
    monkeypatch.setattr(cache, "_SOURCE_HASHES", {})
    return {stage: cache.Task(stage, {"object": "cup"}, {"x": 1}).key for stage in STAGES}


def reformatted(source: str) -> str:
    """The same code with every docstring reworded, laid out anew by ``ast.unparse`` (no
    comment survives, every line is re-wrapped) and a comment added."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body \
                and isinstance(node.body[0], ast.Expr) and isinstance(node.body[0].value, ast.Constant) \
                and isinstance(node.body[0].value.value, str):
            node.body[0].value.value = "A docstring that says\n    something else entirely.\n"
    if not ast.get_docstring(tree, clean=False):
        tree.body.insert(0, ast.Expr(ast.Constant("A new module docstring.")))
    return "# a comment added at the top\n" + ast.unparse(tree) + "\n\n\n# and one at the end\n"


def test_docstring_comment_and_formatting_edits_change_no_key(tree, monkeypatch):
    before = keys(monkeypatch)
    originals = {rel: (tree / rel).read_text() for rel in PROJECT_MODULES}
    for rel, original in originals.items():  # every module at once; one by one only to name a culprit
        edited = reformatted(original)
        assert edited != original
        (tree / rel).write_text(edited)
    if keys(monkeypatch) != before:
        for rel, original in originals.items():
            (tree / rel).write_text(original)
        for rel, original in originals.items():
            (tree / rel).write_text(reformatted(original))
            assert keys(monkeypatch) == before, f"a docstring/format-only edit of {rel} changed a key"
            (tree / rel).write_text(original)


def test_a_code_edit_changes_exactly_the_keys_of_the_stages_that_import_it(tree, monkeypatch):
    before = keys(monkeypatch)
    closures = {stage: set(import_closure(f"stages.{stage}", tree)) for stage in STAGES}
    touched_somewhere = set()
    for rel in PROJECT_MODULES:
        path = tree / rel
        original = path.read_text()
        path.write_text(original + "\n_CODE_EDIT_PROBE = 1\n")
        after = keys(monkeypatch)
        path.write_text(original)
        changed = {stage for stage in STAGES if after[stage] != before[stage]}
        holding = {stage for stage in STAGES if module_name(path, tree) in closures[stage]}
        assert changed == holding, f"an edit of {rel} changed {sorted(changed)}, expected {sorted(holding)}"
        touched_somewhere |= changed
    assert touched_somewhere == set(STAGES)
    assert keys(monkeypatch) == before


def test_status_names_the_module_whose_code_changed(tmp_path, monkeypatch, capsys):
    """A code edit of a module deep in a stage's closure (not the stage's own file) is
    what ``status`` gives as the reason, and only the stages that import it rerun."""
    from conftest import run_pipeline, write_params

    import pipeline

    params = write_params(tmp_path, ["cup"])
    store = tmp_path / "derived"
    assert run_pipeline(params, store, "--until", "noise") == 0
    copy = tmp_path / "tree"
    for package in ("geocage", "stages"):
        shutil.copytree(ROOT / package, copy / package, ignore=shutil.ignore_patterns("__pycache__"))
    (copy / "geocage" / "mesh" / "io.py").write_text((copy / "geocage" / "mesh" / "io.py").read_text()
                                                     + "\n_CODE_EDIT_PROBE = 1\n")
    monkeypatch.setattr(cache, "PROJECT_ROOT", copy)
    keys(monkeypatch)  # empties the code-identity caches
    capsys.readouterr()
    assert pipeline.main(["status", "--params", str(params), "--store", str(store), "--until", "noise"]) == 0
    out = capsys.readouterr().out
    assert "load: 1 to compute, 0 cached" in out and "noise: 1 to compute, 0 cached" in out
    assert "because code geocage/mesh/io.py changed" in out


def test_a_stage_module_edit_changes_only_its_own_key(tree, monkeypatch):
    before = keys(monkeypatch)
    path = tree / "stages" / "remesh.py"
    path.write_text(path.read_text().replace("def run(", "def _unused_probe():\n    return 1\n\n\ndef run(", 1))
    after = keys(monkeypatch)
    assert {stage for stage in STAGES if after[stage] != before[stage]} == {"remesh"}


@pytest.mark.parametrize("stage", STAGES)
def test_every_module_a_stage_can_import_is_in_its_closure(stage):
    """Checked against Python's own bytecode scanner (modulefinder reads the compiled code
    objects, functions' bodies included), not against a list or our AST walk."""
    finder = modulefinder.ModuleFinder(path=[str(ROOT)])
    finder.run_script(str(ROOT / "stages" / f"{stage}.py"))
    found = {name for name in finder.modules if name.split(".")[0] in ("geocage", "stages")}
    found.add(f"stages.{stage}")
    found.add("stages")
    closure = set(import_closure(f"stages.{stage}", ROOT))
    assert found - closure == set(), f"stages/{stage}.py reaches modules missing from its code identity"
    assert closure - found == set(), f"closure of stages/{stage}.py holds modules it never imports"
    assert "geocage" in closure  # every stage runs geocage/__init__.py


def test_sources_name_data_files_only_and_their_bytes_count(tree, monkeypatch):
    import stages.noise

    before = keys(monkeypatch)
    data = tree / "data" / "table.csv"
    data.parent.mkdir()
    data.write_text("a,b\n1,2\n")
    monkeypatch.setattr(stages.noise, "SOURCES", ("data/table.csv",), raising=False)
    with_data = keys(monkeypatch)
    assert {stage for stage in STAGES if with_data[stage] != before[stage]} == {"noise"}
    data.write_text("a,b\n1,3\n")
    assert keys(monkeypatch)["noise"] != with_data["noise"]
    monkeypatch.setattr(stages.noise, "SOURCES", ("geocage/mesh/io.py",))
    with pytest.raises(ValueError, match="SOURCES names data files only"):
        keys(monkeypatch)


@pytest.mark.parametrize("stage", STAGES)
def test_every_library_a_stage_can_import_is_in_its_key(stage):
    """Against modulefinder again: every module outside the project and the standard
    library that the stage's code can import belongs to a distribution whose exact
    version the key holds."""
    import sys
    from importlib.metadata import packages_distributions

    finder = modulefinder.ModuleFinder(path=[str(ROOT)])
    finder.run_script(str(ROOT / "stages" / f"{stage}.py"))
    outside = {name.split(".")[0] for name in finder.badmodules} - {"geocage", "stages", "__main__"}
    outside = {name for name in outside if name not in sys.stdlib_module_names}
    providers = packages_distributions()
    libraries = cache.stage_libraries(stage)
    assert outside, f"stages/{stage}.py imports no library?"
    missing = {name for name in outside if not set(providers.get(name, [name])) & set(libraries)}
    assert missing == set(), f"stages/{stage}.py reaches libraries its key does not hold: {sorted(missing)}"
    assert all(version != "absent" for version in libraries.values())


def test_only_sim_and_grasp_import_pybullet():
    """geocage.sim imports PyBullet with its banner sent to standard error; every module that
    imports pybullet is in that package or in geocage.grasp, whose package imports it first."""
    importers = sorted(name for name in import_graph(ROOT) if name.startswith("geocage")
                       and "pybullet" in {n.split(".")[0] for n in _third_party(name)})
    assert importers and all(name.startswith(("geocage.sim", "geocage.grasp")) for name in importers), importers
    assert "geocage.sim" in import_graph(ROOT)["geocage.grasp"]


def _third_party(name: str) -> set[str]:
    from geocage.workflow.codeid import _third_party_names, module_path

    return _third_party_names(module_path(name, ROOT))


def test_the_key_holds_the_python_minor_version(monkeypatch):
    import geocage.workflow.codeid as codeid

    before = keys(monkeypatch)
    monkeypatch.setattr(codeid, "python_minor", lambda: "3.99")
    assert all(key != before[stage] for stage, key in keys(monkeypatch).items())


def test_module_digest_ignores_docstrings_and_comments_but_not_code():
    base = 'def f(x):\n    """Twice x."""\n    return 2 * x  # doubled\n'
    assert module_digest(base) == module_digest("def f(x):\n    return (2 *\n            x)\n")
    assert module_digest(base) != module_digest('def f(x):\n    """Twice x."""\n    return 3 * x\n')
    assert module_digest("x = 'a string that is data'\n") != module_digest("x = 'other data'\n")


def test_no_import_cycle_among_the_project_modules():
    cycle = find_cycle(import_graph(ROOT))
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_find_cycle_finds_one():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


# Bottom to top: a module may import from its own layer and those below, never from above.
LAYERS = ("geocage", "geocage.digest", "geocage.sysdeps", "geocage.viewer_sysdeps", "geocage.mesh", "geocage.scores", "geocage.hands",
          "geocage.sim", "geocage.grasp", "geocage.reporting", "geocage.workflow", "stages")


def _layer(module: str) -> int:
    return max(i for i, prefix in enumerate(LAYERS) if module == prefix or module.startswith(prefix + "."))


def test_no_module_imports_one_above_it():
    upward = [f"{a} -> {b}" for a, imported in sorted(import_graph(ROOT).items()) for b in sorted(imported)
              if _layer(b) > _layer(a)]
    assert upward == []


def test_no_stage_imports_another_stage():
    graph = import_graph(ROOT)
    assert [f"stages.{s} -> {b}" for s in STAGES for b in sorted(graph[f"stages.{s}"]) if b.startswith("stages")] == []
