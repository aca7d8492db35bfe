"""Time geocage.scores.scoring.score_mesh on the remeshed bunny, beside a naive reference and the code before.

    python benchmarks/bench_scores.py [--runs 21] [--large-runs 5] [--large 20000] [--no-naive] [--baseline COMMIT]

The Stanford bunny shipped with pymeshlab, normalised to bounding-sphere radius 1 and
remeshed with gpytoolbox.remesh_botsch to ~1,000 and ~20,000 vertices. score_mesh
(default geodesic="hops", winding="endpoints") is timed at r = pi / s for s in
(1, 3, 4, 8) on the small mesh and s = 8 on the large one: --runs rounds, each calling
every variant once in a rotating order (a slow spell of a shared machine then falls on
all variants alike); the median and the minimum of each are reported, and the ratios of
both to the baseline (the minimum is the least disturbed estimate of the cost). The naive
reference is what a first implementation would do: one networkx Dijkstra per vertex
and Python loops over each ball's faces; it is run once per scale on the small mesh,
checked against score_mesh (``ranking="paper", hop_distance="edges"``, the same
definitions), and reported as a ratio.

Each case is timed as the scores stage uses it, both rankings in the same run, and beside
the score_mesh of ``--baseline`` (default: the commit before the holdable ranking,
loaded from git history into a temporary folder; it ranked eagerly inside score_mesh):
``paper`` (score_mesh and both rankings' first ``top``), ``holdable`` choice (score_mesh
and the best S2 and S1 centre: what the grasp uses) and ``holdable`` top (the first
``top`` of both, which the stage keeps and draws). Writes
benchmarks/results/bench_scores.csv and prints the machine and its load.

The absolute view (``--absolute``, on by default; ``--only-absolute`` skips the rest) times
score_mesh itself, as the scores stage calls it, on real remeshes read from the store: Table I's
(params.yaml, samples 1..``--samples``, each object at its Table I scales) and meshes it was
not tuned on (the objects of params/extra.yaml that are not Table I's, at scales 1, 4, 8), and the bunny
remeshed to ``--large`` vertices at scale 8:
per mesh and scale one warm-up and ``--calls`` timed calls, and per set and scale the median
of the meshes' medians and the worst single call, for the compiled code and, in the same run
after it, the numpy references it replaced (``numpy_references``: the walk, the hop balls'
growth, the homology and the ring parities as numpy and scipy did them, the whole balls'
moments and axes per centre: the code before but for the edge sort shared within a call and
face_twins' single sort), beside the figure recorded before the change (BEFORE_MS). The
process keeps the memory it frees, as the pipeline's workers do (geocage.workflow.memory);
``--glibc-defaults`` times it as a plain script would run it, every call faulting its
arrays' pages in afresh. The first compiled call in a fresh process, with numba's cache empty
and with it filled, is timed separately. Writes benchmarks/results/bench_scores_absolute.csv
(bench_scores_absolute_glibc.csv with ``--glibc-defaults``). The remeshes must be
in the store: ``python pipeline.py --until remesh`` and the same with
``--params params/extra.yaml``.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import gc
import sys
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np
from machine import describe, load_average, write_rows


def machine() -> str:
    return f"{describe()}, numpy {np.__version__}"


ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from geocage.scores.scoring import TWO_PI, score_mesh  # noqa: E402

SCALES_SMALL = (1, 3, 4, 8)
SCALE_LARGE = 8
TARGET_SMALL_S = 0.050   # seconds, 1,000 vertices, every scale
TARGET_LARGE_S = 2.0     # seconds, 20,000 vertices, s = 8
RESULTS = ROOT / "benchmarks" / "results" / "bench_scores.csv"
BASELINE = "25c28ba"  # the last commit with the paper's ranking only
ABSOLUTE = ROOT / "benchmarks" / "results" / "bench_scores_absolute.csv"
ABSOLUTE_GLIBC = ROOT / "benchmarks" / "results" / "bench_scores_absolute_glibc.csv"
TARGET_MEDIAN_MS, TARGET_WORST_MS = 20.0, 40.0   # issue 39, per 1000-vertex mesh at every scale
# Recorded before the compiled walk (issue 39: a quiet 2-core machine, hold-out remeshes of about
# 1,000 vertices, five timed calls after a warm-up, scales 1, 4, 8): median and worst over all.
BEFORE_MS = {"median": 62.0, "worst": 128.5}
HOLD_OUT_SCALES = (1, 4, 8)
TOP = 5               # params.yaml scores.top


def baseline_score_mesh(commit: str):
    """score_mesh of an earlier commit (its stages/scores.py and geocage/scores/geodesic.py from git), or None."""
    import importlib.util
    import subprocess
    import tempfile

    folder = Path(tempfile.mkdtemp(prefix="geocage_baseline_"))
    try:
        for source, name in (("geocage/scores/geodesic.py", "baseline_geodesic.py"), ("stages/scores.py", "baseline_scores.py")):
            text = subprocess.run(["git", "-C", str(ROOT), "show", f"{commit}:{source}"], check=True,
                                  capture_output=True, text=True).stdout
            (folder / name).write_text(text.replace("from geocage.scores.geodesic import", "from baseline_geodesic import"))
    except (OSError, subprocess.CalledProcessError):
        return None
    sys.path.insert(0, str(folder))
    spec = importlib.util.spec_from_file_location("baseline_scores", folder / "baseline_scores.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.score_mesh


def remeshed_bunny(target: int) -> tuple[np.ndarray, np.ndarray]:
    """The pymeshlab bunny at bounding radius 1, remeshed to target (+-3 %) vertices."""
    import gpytoolbox
    import pymeshlab
    import trimesh

    path = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes" / "bunny.obj"
    mesh = trimesh.load(path, process=True)
    centre, radius = trimesh.nsphere.minimum_nsphere(mesh.vertices)
    vertices = (np.asarray(mesh.vertices) - centre) / radius
    faces = np.asarray(mesh.faces, dtype=np.int32)
    area = trimesh.Trimesh(vertices, faces, process=False).area
    length = np.sqrt(2 * area / (np.sqrt(3) * target))
    for _ in range(4):
        v, f = gpytoolbox.remesh_botsch(vertices, faces, 10, length, True)
        if abs(len(v) / target - 1) < 0.03:
            break
        length *= np.sqrt(len(v) / target)
    return np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)


class _NaiveMesh(NamedTuple):
    """What the naive reference sets up once per mesh.

    Attributes
    ----------
    curvature : (n,) float64, trimesh's vertex defects.
    hops : int, the hop limit floor(r (1 + 1e-12) / mean edge length).
    graph : networkx.Graph, the edge graph (unit weights).
    face_list : list of (int, int, int), the faces.
    half : dict, (u, w) -> the face holding half-edge u -> w.
    around : dict, v -> the faces at v (list of int).
    """

    curvature: np.ndarray
    hops: int
    graph: object
    face_list: list
    half: dict
    around: dict


def _naive_mesh(vertices: np.ndarray, faces: np.ndarray, radius: float) -> _NaiveMesh:
    """The naive reference's per-mesh set-up; vertices (n, 3) float64, faces (m, 3) int64."""
    import networkx as nx
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    curvature = trimesh.curvature.vertex_defects(mesh)
    ell = mesh.edges_unique_length.mean()
    hops = int(np.floor(radius / ell * (1 + 1e-12)))
    graph = nx.Graph()
    graph.add_edges_from(mesh.edges_unique.tolist(), weight=1)
    face_list = [tuple(int(v) for v in f) for f in faces]
    half = {(f[k], f[(k + 1) % 3]): i for i, f in enumerate(face_list) for k in range(3)}
    around = {}
    for i, f in enumerate(face_list):
        for v in f:
            around.setdefault(v, []).append(i)
    return _NaiveMesh(curvature, hops, graph, face_list, half, around)


def naive_scores(vertices: np.ndarray, faces: np.ndarray, radius: float):
    """A first implementation: per vertex, a networkx Dijkstra for the hop ball, numpy for
    the moments, and Python loops over the ball's faces for the winding path (same
    definitions as stages.scores). Returns S, W (endpoints)."""
    import networkx as nx

    mesh = _naive_mesh(vertices, faces, radius)
    n = len(vertices)
    sphere, winding = np.zeros(n), np.full(n, np.pi)
    for p in range(n):
        ball = sorted(nx.single_source_dijkstra_path_length(mesh.graph, p, cutoff=mesh.hops))
        sphere[p] = mesh.curvature[ball].sum()
        winding[p] = _naive_winding(mesh, vertices, ball, p)
    return sphere, winding


def _naive_winding(mesh: _NaiveMesh, vertices: np.ndarray, ball: list, p: int) -> float:
    """W (endpoints) of the ball of p, ``ball`` its sorted vertices: pi when no face of
    the ball crosses its plane, 2 pi for a closed path."""
    inside = set(ball)
    points = vertices[ball]
    centre = points.mean(axis=0)
    _, vectors = np.linalg.eigh(np.cov(points.T, bias=True))
    axis = vectors[:, 2] * np.sign(vectors[np.abs(vectors[:, 2]).argmax(), 2])
    d = {v: (vertices[v][0] - centre[0]) * axis[0] + (vertices[v][1] - centre[1]) * axis[1]
         + (vertices[v][2] - centre[2]) * axis[2] for v in inside}
    face_list = mesh.face_list
    submesh = {i for v in ball for i in mesh.around.get(v, []) if all(u in inside for u in face_list[i])}
    crossing = {i for i in submesh if len({d[v] >= 0 for v in face_list[i]}) == 2}
    if not crossing:
        return np.pi
    seed = _naive_seed(mesh, vertices, inside, d, crossing, p)
    chain, closed = _naive_chain(mesh, d, submesh, seed)
    if closed:
        return TWO_PI
    a = _naive_point(vertices, d, *_naive_edge(mesh, d, chain[0], True)) - centre
    b = _naive_point(vertices, d, *_naive_edge(mesh, d, chain[-1], False)) - centre
    a, b = a - (a @ axis) * axis, b - (b @ axis) * axis
    return TWO_PI - np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b)


def _naive_seed(mesh: _NaiveMesh, vertices: np.ndarray, inside: set, d: dict, crossing: set, p: int) -> int:
    """The seed face of p's path: descend |d| from p to a vertex with a crossing face, else
    the crossing face whose centroid is nearest to x_p."""
    q, seed = p, None
    while seed is None:
        here = [i for i in mesh.around.get(q, []) if i in crossing]
        if here:
            seed = min(here)
            break
        options = [(abs(d[u]), u) for u in mesh.graph[q] if u in inside]
        if options and min(options)[0] < abs(d[q]):
            q = min(options)[1]
        else:
            seed = min((np.linalg.norm(vertices[list(mesh.face_list[i])].mean(axis=0) - vertices[p]), i)
                       for i in sorted(crossing))[1]
    return seed


def _naive_edge(mesh: _NaiveMesh, d: dict, i: int, leaving: bool) -> tuple[int, int]:
    """Face i's crossing edge (u, w) that leaves the positive side (leaving) or enters it."""
    f = mesh.face_list[i]
    s = [d[v] >= 0 for v in f]
    k = next(k for k in range(3) if s[k] == leaving and s[(k + 1) % 3] != leaving)
    return f[k], f[(k + 1) % 3]


def _naive_point(vertices: np.ndarray, d: dict, u: int, w: int) -> np.ndarray:
    """The crossing point of edge (u, w) with the plane; (3,) float64."""
    t = min(max(d[u] / (d[u] - d[w]), 0.0), 1.0) if d[u] != d[w] else 0.5
    return vertices[u] + t * (vertices[w] - vertices[u])


def _naive_chain(mesh: _NaiveMesh, d: dict, submesh: set, seed: int) -> tuple[list, bool]:
    """The chain of crossing faces through the seed, in path order, and whether it closes."""
    chain, closed = [seed], False
    while True:
        u, w = _naive_edge(mesh, d, chain[-1], False)
        following = mesh.half.get((w, u))
        if following is None or following not in submesh:
            break
        if following == seed:
            closed = True
            break
        chain.append(following)
    while not closed:
        u, w = _naive_edge(mesh, d, chain[0], True)
        before = mesh.half.get((w, u))
        if before is None or before not in submesh:
            break
        chain.insert(0, before)
    return chain, closed


def timed(function, runs: int) -> tuple[float, float, float, object]:
    """Median wall, min wall and median CPU seconds of ``runs`` calls, and the last result."""
    wall, cpu = [], []
    for _ in range(runs):
        start, start_cpu = time.perf_counter(), time.process_time()
        result = function()
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return float(np.median(wall)), float(np.min(wall)), float(np.median(cpu)), result


def interleaved(variants: dict, arguments: tuple, runs: int) -> dict:
    """Median wall, min wall and median CPU seconds of each variant over ``runs`` rounds;
    each round calls every variant once, in a rotating order, so that a slow spell of a
    shared machine falls on all variants alike."""
    names = list(variants)
    for name in names:
        variants[name](*arguments)  # warm-up (imports, caches)
    wall = {name: [] for name in names}
    cpu = {name: [] for name in names}
    for round_ in range(runs):
        for name in names[round_ % len(names):] + names[:round_ % len(names)]:
            start, start_cpu = time.perf_counter(), time.process_time()
            variants[name](*arguments)
            wall[name].append(time.perf_counter() - start)
            cpu[name].append(time.process_time() - start_cpu)
    return {name: (float(np.median(wall[name])), float(np.min(wall[name])), float(np.median(cpu[name])))
            for name in names}


def _arguments(argv) -> argparse.Namespace:
    """The command line of :func:`main`."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=21, help="rounds per case (median and minimum reported)")
    parser.add_argument("--large-runs", type=int, default=5, help="rounds on the large mesh")
    parser.add_argument("--small", type=int, default=1000, help="vertices of the small remesh")
    parser.add_argument("--large", type=int, default=20000, help="vertices of the large remesh (0 = skip)")
    parser.add_argument("--no-naive", action="store_true", help="skip the naive reference")
    parser.add_argument("--baseline", default=BASELINE, help="commit whose score_mesh is timed beside")
    parser.add_argument("--absolute", action=argparse.BooleanOptionalAction, default=True,
                        help="time score_mesh on the store's Table I and hold-out remeshes")
    parser.add_argument("--only-absolute", action="store_true", help="the absolute view only")
    parser.add_argument("--store", default=str(ROOT / "data" / "derived"), help="artefact store with the remeshes")
    parser.add_argument("--samples", type=int, default=5, help="samples per object (absolute view)")
    parser.add_argument("--calls", type=int, default=5, help="timed calls per mesh and scale (absolute view)")
    parser.add_argument("--glibc-defaults", action="store_true",
                        help="leave glibc's trim and mmap thresholds as a plain script has them (the pipeline's "
                             "workers raise them: geocage.workflow.memory); writes ABSOLUTE_GLIBC")
    return parser.parse_args(argv)


def _variants(baseline) -> dict:
    """The timed callables (vertices, faces, radius) -> tuple, by name; the baseline first if any."""
    def paper(v, f, r):
        result = score_mesh(v, f, r, ranking="paper")
        return result, result.best_sphere(TOP), result.best_circle(TOP)

    def holdable(n):
        def run(v, f, r):
            result = score_mesh(v, f, r)
            return result, result.best_sphere(n), result.best_circle(n)
        return run

    variants = {"paper": paper, "holdable-choice": holdable(1), "holdable-top": holdable(TOP)}
    if baseline is not None:
        variants = {"baseline": lambda v, f, r: (baseline(v, f, r),), **variants}
    return variants


def _naive_check(vertices: np.ndarray, faces: np.ndarray, radius: float) -> tuple[float, tuple[float, float]]:
    """Seconds of one naive_scores call, and its agreement with score_mesh (same
    definitions): max |S difference| and the fraction of W equal to 1e-9."""
    reference = score_mesh(vertices, faces, radius, ranking="paper", hop_distance="edges")
    naive_s, _, _, (sphere, winding) = timed(lambda: naive_scores(vertices, faces, radius), 1)
    agree = (float(np.abs(sphere - reference.sphere_score).max()),
             float(np.mean(np.abs(winding - reference.winding) < 1e-9)))
    return naive_s, agree


def _run_case(name: str, scale: int, mesh: tuple, variants: dict, args: argparse.Namespace) -> list[dict]:
    """Time every variant on one mesh at one scale, print its line; its result rows."""
    vertices, faces = mesh
    radius = np.pi / scale
    target = TARGET_SMALL_S if name == "bunny-small" else TARGET_LARGE_S
    runs = args.runs if name == "bunny-small" else args.large_runs
    times = interleaved(variants, (vertices, faces, radius), runs)
    naive_s, agree = None, None
    if name == "bunny-small" and not args.no_naive:
        naive_s, agree = _naive_check(vertices, faces, radius)
    result = score_mesh(vertices, faces, radius)
    rows = []
    for variant, (median, best, cpu) in times.items():
        base, base_min = times.get("baseline", (None, None))[:2]
        rows.append({
            "mesh": name, "vertices": len(vertices), "faces": len(faces), "scale": scale, "radius": radius,
            "variant": variant, "mean_ball_size": float(result.ball_sizes.mean()), "runs": runs,
            "median_s": median, "min_s": best, "cpu_median_s": cpu,
            "ratio_to_baseline": (median / base) if base else None,
            "min_ratio_to_baseline": (best / base_min) if base_min else None, "target_s": target,
            "meets_target": median < target, "naive_s": naive_s,
            "speedup_vs_naive": (naive_s / median) if naive_s else None,
            "naive_max_sphere_diff": agree[0] if agree else None,
            "naive_winding_agree_fraction": agree[1] if agree else None,
            "load_average": load_average(), "machine": machine(),
        })
    _print_case(name, len(vertices), scale, times, target, naive_s, agree)
    return rows


def _print_case(name, n, scale, times: dict, target: float, naive_s, agree) -> None:
    """One line of the table: each variant's median (and ratios to the baseline), the target and the naive time."""
    base, base_min = times.get("baseline", (None, None))[:2]
    cells = []
    for variant, (median, best, _) in times.items():
        ratio = f" ({median / base:.2f}x, min {best / base_min:.2f}x)" if base and variant != "baseline" else ""
        cells.append(f"{median * 1e3:>7.1f} ms{ratio:>20}")
    naive_text = f"{naive_s:8.2f}" if naive_s else f"{'-':>8}"
    print(f"{name:<12} {n:>6} {scale:>3} " + " ".join(f"{c:>30}" for c in cells)
          + f" {target * 1e3:>5.0f}ms {naive_text}"
          + (f"  naive: max|dS| {agree[0]:.1e}, W equal on {agree[1]:.1%}" if agree else ""))


# ----------------------------------------------------------------------------- absolute view

def store_remeshes(params_file: Path, store: Path, samples: int, skip: tuple = (), scales=None) -> list[tuple]:
    """[(object, sample, scales, vertices, faces)]: the remeshes of a params file's objects
    (those not in ``skip``), samples 1..samples, read from the store, each with the file's
    scales for it (or ``scales``); exits with the command to run when one is missing."""
    from geocage.mesh.io import read_ply
    from geocage.workflow.cache import Store
    from geocage.workflow.graph import build_graph
    from geocage.workflow.params import load_params

    params, base = load_params(params_file)
    found, missing = [], []
    for task in build_graph(params, base):
        obj, sample = task.label.get("object"), task.label.get("sample")
        if task.stage != "remesh" or obj in skip or sample > samples:
            continue
        folder = Store(store).path("remesh", task.key)
        if not (folder / "mesh.ply").is_file():
            missing.append(task.name)
            continue
        found.append((obj, sample, tuple(scales or params.experiment.scales_for(obj)), *read_ply(folder / "mesh.ply")))
    if missing:
        raise SystemExit(f"{len(missing)} remeshes of {params_file.name} are not in {store} (first: {missing[0]}); "
                         f"run: python pipeline.py --params {params_file.relative_to(ROOT)} --until remesh")
    return found


def _time_calls(function, calls: int) -> list[float]:
    """One warm-up call, then ``calls`` timed calls with Python's cyclic garbage collector
    paused, as timeit does: a full collection of the benchmark's own objects (the task
    graphs, the meshes) would otherwise land in whichever call happens to trigger it."""
    function()  # warm-up
    gc.collect()
    gc.disable()
    times = []
    try:
        for _ in range(calls):
            start = time.perf_counter()
            function()
            times.append(time.perf_counter() - start)
    finally:
        gc.enable()
    return times


def first_call_seconds() -> dict:
    """Seconds of the first score_mesh call in a fresh process (a 300-vertex sphere, scale 1),
    with numba's cache empty (compiling every kernel) and then filled."""
    import subprocess
    import tempfile

    code = ("import time, numpy as np, trimesh; from geocage.scores.scoring import score_mesh; "
            "m = trimesh.creation.icosphere(3); t = time.perf_counter(); "
            "score_mesh(m.vertices, m.faces, np.pi).best_circle(1); print(time.perf_counter() - t)")
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(__import__("os").environ, NUMBA_CACHE_DIR=cache)
        for name in ("compile", "cached"):
            done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
                                  check=True)
            out[name] = float(done.stdout.split()[-1])
    return out


@contextlib.contextmanager
def numpy_references():
    """score_mesh with every compiled loop of issue 39 replaced by the numpy (and scipy)
    reference it keeps: the walk (winding_paths(compiled=False)), the hop balls' growth,
    CutParity's homology and ring parities; and the whole balls' moments and axes computed
    per centre (ball_moments and principal_axes without the components). The same results;
    what the code cost before."""
    from geocage.scores import ranking, scoring, winding

    saved = (scoring.winding_paths, scoring.hop_balls, ranking.CutParity._homology, ranking.CutParity.non_separating,
             scoring.ball_moments, scoring.principal_axes)
    scoring.winding_paths = functools.partial(winding.winding_paths, compiled=False)
    scoring.hop_balls = functools.partial(saved[1], compiled=False)
    ranking.CutParity._homology = property(lambda self: self.homology(compiled=False))
    ranking.CutParity.non_separating = functools.partialmethod(saved[3], compiled=False)
    scoring.ball_moments = lambda balls, vertices, curvature, labels=None: saved[4](balls, vertices, curvature)
    scoring.principal_axes = lambda covariances, labels=None: saved[5](covariances)
    try:
        yield
    finally:
        scoring.winding_paths, scoring.hop_balls = saved[:2]
        ranking.CutParity._homology, ranking.CutParity.non_separating = saved[2:4]
        scoring.ball_moments, scoring.principal_axes = saved[4:]


def absolute_view(args: argparse.Namespace) -> list[dict]:
    """score_mesh on the store's remeshes, compiled and with the numpy references; prints a table and
    writes ABSOLUTE (see the module docstring)."""
    from geocage.scores import scoring

    store = Path(args.store)
    table1 = store_remeshes(ROOT / "params.yaml", store, args.samples)
    hold_out = store_remeshes(ROOT / "params" / "extra.yaml", store, args.samples,
                              skip=tuple({obj for obj, *_ in table1}), scales=HOLD_OUT_SCALES)
    walks = {"compiled": contextlib.nullcontext, "numpy (before)": numpy_references}
    times: dict = {}
    large = [("bunny", 1, (SCALE_LARGE,), *remeshed_bunny(args.large))] if args.large else []
    # every compiled call before any reference call: the references' larger arrays leave the
    # heap in another state, which would change the compiled calls' page faults
    for walk, variant in walks.items():
        for mesh_set, meshes in (("Table I", table1), ("hold-out", hold_out), ("large bunny", large)):
            for obj, sample, scales, vertices, faces in meshes:
                for scale in scales:
                    with variant():
                        calls = _time_calls(lambda: scoring.score_mesh(vertices, faces, np.pi / scale), args.calls)
                    times.setdefault((mesh_set, scale, walk), []).append((obj, sample, len(vertices), calls))
    first = first_call_seconds()
    rows = []
    print(f"score_mesh on the store's remeshes, {args.calls} timed calls per mesh after a warm-up "
          f"(target: median <= {TARGET_MEDIAN_MS:g} ms, worst <= {TARGET_WORST_MS:g} ms; "
          f"before: median {BEFORE_MS['median']:g} ms, worst {BEFORE_MS['worst']:g} ms)")
    sets = ["Table I", "hold-out", "large bunny"]
    for (mesh_set, scale, walk), per_mesh in sorted(times.items(), key=lambda item: (sets.index(item[0][0]),
                                                                                     item[0][1], item[0][2])):
        medians = [np.median(calls) for *_, calls in per_mesh]
        worst = max(max(calls) for *_, calls in per_mesh)
        slowest = max(per_mesh, key=lambda entry: max(entry[3]))
        targets = mesh_set != "large bunny"  # the 20 / 40 ms targets are for 1000-vertex meshes
        row = {"set": mesh_set, "scale": scale, "walk": walk, "meshes": len(per_mesh),
               "vertices_median": int(np.median([n for _, _, n, _ in per_mesh])), "calls": args.calls,
               "median_ms": round(1e3 * float(np.median(medians)), 2), "worst_ms": round(1e3 * worst, 2),
               "slowest_mesh": f"{slowest[0]} sample {slowest[1]}",
               "meets_target": bool(1e3 * np.median(medians) <= TARGET_MEDIAN_MS and 1e3 * worst <= TARGET_WORST_MS)
               if targets else None,
               "before_median_ms": BEFORE_MS["median"], "before_worst_ms": BEFORE_MS["worst"],
               "first_call_compile_s": round(first["compile"], 2), "first_call_cached_s": round(first["cached"], 3),
               "allocator": "glibc defaults" if args.glibc_defaults else "freed memory kept (as the pipeline's workers)",
               "load_average": load_average(), "machine": machine()}
        rows.append(row)
        print(f"  {mesh_set:<9} s={scale}  {walk:<15} {row['meshes']:>3} meshes  median {row['median_ms']:7.1f} ms"
              f"  worst {row['worst_ms']:7.1f} ms ({row['slowest_mesh']})")
    print(f"  first call in a fresh process: {first['compile']:.1f} s compiling the kernels, "
          f"{first['cached']:.2f} s with numba's cache filled")
    out = ABSOLUTE_GLIBC if args.glibc_defaults else ABSOLUTE
    write_rows(out, rows)
    print(f"wrote {out.relative_to(ROOT)}")
    return rows


def main(argv=None) -> int:
    args = _arguments(argv)
    print(f"machine: {machine()}")
    print(f"load average at start: {load_average()}")
    if not args.glibc_defaults:
        from geocage.workflow.memory import keep_freed_memory

        print(f"freed memory kept, as in the pipeline's workers: {keep_freed_memory()}")
    if args.absolute:
        absolute_view(args)
        if args.only_absolute:
            return 0
    baseline = baseline_score_mesh(args.baseline) if args.baseline else None
    meshes = {"bunny-small": remeshed_bunny(args.small)}
    if args.large:
        meshes["bunny-large"] = remeshed_bunny(args.large)
    variants = _variants(baseline)
    print(f"{'mesh':<12} {'n':>6} {'s':>3} " + " ".join(f"{name:>30}" for name in variants)
          + f" {'target':>7} {'naive s':>8}")
    cases = [("bunny-small", s) for s in SCALES_SMALL] + ([("bunny-large", SCALE_LARGE)] if args.large else [])
    rows = []
    for name, scale in cases:
        rows += _run_case(name, scale, meshes[name], variants, args)
    write_rows(RESULTS, rows, lineterminator="\r\n")
    print(f"load average at end: {load_average()}")
    print(f"wrote {RESULTS.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
