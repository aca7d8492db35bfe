#!/usr/bin/env python
"""Run the caging experiment: noise -> reconstruct -> remesh -> scores -> ... (cached).

    python pipeline.py                      # everything, with params.yaml
    python pipeline.py --until remesh       # stop after a stage
    python pipeline.py --dry-run            # what would be computed, computing nothing
    python pipeline.py -P noise.sigma=0.02  # override a parameter

Artefacts go to data/derived/<stage>/<key>/; a rerun computes only what changed.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from geocage.cache import Store
from geocage.params import PROJECT_ROOT, ParamsError, load_params
from geocage.workflow import STAGES, RunReport, Terminated, build_graph, entity_path, merge_object_recordings, \
    plan, publish_reports, relative, run_graph, select, summary_lines, uncached_inputs


def _add_experiment_args(parser: argparse.ArgumentParser) -> None:
    """--params, -P and --store: which experiment, and where its artefacts are (every command)."""
    parser.add_argument("--params", default=str(PROJECT_ROOT / "params.yaml"), help="parameter file")
    parser.add_argument("-P", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override one parameter (repeatable); the value is read as YAML")
    parser.add_argument("--store", default=str(PROJECT_ROOT / "data" / "derived"), help="artefact folder")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_experiment_args(parser)
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--until", choices=STAGES, help="stop after this stage")
    group.add_argument("--only", choices=STAGES, help="run only this stage (its inputs must be cached)")
    parser.add_argument("--force", nargs="?", const="", default=None, metavar="STAGE",
                        help="recompute STAGE (or every selected stage) even if cached")
    parser.add_argument("--dry-run", action="store_true", help="list what would be computed; compute nothing")
    parser.add_argument("--jobs", "-j", type=_jobs, default=None, metavar="N|auto",
                        help="worker processes (default auto: every core, or none beside this process when "
                             "the work is too small to pay for starting them)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run tasks on a running Dask distributed scheduler (tcp://host:8786); "
                             "every worker must see the same --store folder")
    parser.add_argument("--reports", default=str(PROJECT_ROOT / "reports"), help="report folder")
    parser.add_argument("--check-cache", action="store_true",
                        help="verify every artefact in the store against its recorded hashes; compute nothing")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.force and args.force not in STAGES:
        parser.error(f"--force: unknown stage {args.force!r} (choose from {', '.join(STAGES)})")
    return args


def _terminate(signum, frame) -> None:
    raise Terminated()


def _jobs(text: str) -> int | None:
    if text == "auto":
        return None
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of workers or auto, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1 or auto, got {value}")
    return value


def check_cache(store: Store) -> int:
    """Report every artefact whose files do not match meta.json; 1 if any is damaged."""
    total, damaged = 0, []
    for stage, key in store.iter_artefacts():
        total += 1
        problem = store.check(stage, key)
        if problem is not None:
            damaged.append(f"{stage}/{key}: {problem}")
    for line in damaged:
        print(f"damaged: {line}")
    print(f"checked {total} artefact(s) in {relative(store.root)}: {len(damaged)} damaged"
          + ("; the next run recomputes them" if damaged else ""))
    return 1 if damaged else 0


def show(argv: list[str]) -> int:
    """``pipeline.py show "verify[bunny, 3, 8, schunk_sdh, S2]"``: where a task's artefact
    is, whether it is cached, its meta.json summary and its recording entity."""
    parser = argparse.ArgumentParser(prog="pipeline.py show", description=show.__doc__)
    parser.add_argument("task", help='a task name as a run prints it, e.g. "scores[cup, 1, 4]"')
    _add_experiment_args(parser)
    parser.add_argument("--reports", default=str(PROJECT_ROOT / "reports"), help="report folder")
    args = parser.parse_args(argv)
    try:
        params, base = load_params(args.params, args.overrides)
    except ParamsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    wanted = " ".join(args.task.replace(",", ", ").split()).replace("[ ", "[").replace(" ]", "]")
    tasks = {t.name: t for t in build_graph(params, base)}
    if wanted not in tasks:
        stage = wanted.split("[", 1)[0]
        examples = [name for name in tasks if name.startswith(stage + "[") or name == stage][:3]
        print(f"error: no task {wanted!r} in this experiment"
              + (f"; e.g. {', '.join(examples)}" if examples else f"; stages: {', '.join(STAGES)}"), file=sys.stderr)
        return 2
    task = tasks[wanted]
    store = Store(args.store)
    folder = store.path(task.stage, task.key)
    problem = store.check(task.stage, task.key)
    print(f"task:      {task.name}")
    print(f"key:       {task.key}")
    print(f"folder:    {relative(folder)} ({'cached' if problem is None else problem})")
    inputs = ", ".join(f"{name} = {dep.name}" for name, dep in sorted(task.inputs.items()))
    if inputs:
        print(f"inputs:    {inputs}")
    obj = task.label.get("object", task.stage)
    print(f"recording: {relative(Path(args.reports) / 'recordings' / f'{obj}.rrd')}, entity "
          f"{entity_path(task.stage, task.label)}")
    if problem is None:
        import json

        meta = json.loads((folder / "meta.json").read_text())
        print(f"files:     {', '.join(sorted(meta.get('files', {})))}")
        print(f"wall time: {meta.get('wall_time', float('nan')):.3f} s")
        for key, value in meta.get("summary", {}).items():
            print(f"  {key}: {value}")
        for message in meta.get("warnings", []):
            print(f"warning:   {message}")
    return 0


def gc(argv: list[str]) -> int:
    """``pipeline.py gc``: remove the artefacts that no task of the current params reaches
    (older params or code), stale lock files and left-over work folders. ``--keep
    PARAMS`` and ``--keep-override KEY=VALUE`` keep what another params file, or the
    current params with one override (an ablation), reach as well."""
    parser = argparse.ArgumentParser(prog="pipeline.py gc", description=gc.__doc__)
    _add_experiment_args(parser)
    parser.add_argument("--keep", action="append", default=[], metavar="PARAMS",
                        help="also keep what this params file reaches (repeatable)")
    parser.add_argument("--keep-override", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="also keep what the params with this one override reach (repeatable)")
    parser.add_argument("--dry-run", action="store_true", help="list what would be removed; remove nothing")
    args = parser.parse_args(argv)
    graphs = [(args.params, args.overrides)] + [(path, []) for path in args.keep] + [
        (args.params, args.overrides + [override]) for override in args.keep_override]
    reachable: set[str] = set()
    try:
        for path, overrides in graphs:
            params, base = load_params(path, overrides)
            reachable.update(t.key for t in build_graph(params, base))
    except ParamsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    store = Store(args.store)
    removed = store.collect_garbage(reachable, dry_run=args.dry_run)
    verb = "would remove" if args.dry_run else "removed"
    for stage, key, _ in removed["artefacts"]:
        print(f"{verb} {stage}/{key}")
    size = sum(b for _, _, b in removed["artefacts"]) / 1e6
    print(f"gc: {verb} {len(removed['artefacts'])} artefact(s) ({size:.1f} MB) that no task of "
          f"{len(graphs)} params set(s) reaches, {removed['locks']} stale lock file(s) and "
          f"{removed['work']} left-over work folder(s) in {relative(store.root)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["show"]:
        return show(argv[1:])
    if argv[:1] == ["gc"]:
        return gc(argv[1:])
    args = parse_args(argv)
    if args.check_cache:
        return check_cache(Store(args.store))
    try:
        params, base = load_params(args.params, args.overrides)
    except ParamsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    store = Store(args.store)
    tasks = select(build_graph(params, base), until=args.until, only=args.only)
    force = None if args.force is None else ({args.force} if args.force else set())

    if args.dry_run:
        report = RunReport()
        todo = plan(tasks, store, force, report)
        todo_keys = {t.key for t in todo}
        selected = {t.key for t in tasks}
        # an input outside the selection (--only) that is not cached blocks its task, and so on down
        blocked: set[str] = set()
        for task in todo:
            missing = uncached_inputs(task, selected, store) + [d.name for d in task.inputs.values()
                                                                 if d.key in blocked]
            if missing:
                blocked.add(task.key)
                print(f"would not run {task.name}: needs {', '.join(missing)}, not cached")
            else:
                print(f"would compute {task.name} -> {relative(store.path(task.stage, task.key))}")
        for name, problem in report.damaged:
            print(f"damaged: {name}: {problem}")
        for stage in STAGES:
            stage_tasks = [t for t in tasks if t.stage == stage]
            if stage_tasks:
                n = sum(t.key in todo_keys and t.key not in blocked for t in stage_tasks)
                b = sum(t.key in blocked for t in stage_tasks)
                print(f"{stage}: {n} to compute, {len(stage_tasks) - n - b} cached" + (f", {b} blocked" if b else ""))
        return 0

    store.clean_tmp()
    client = None
    executor = None
    if args.scheduler:
        from distributed import Client

        try:
            client = Client(args.scheduler, timeout=30)
        except (OSError, TimeoutError) as exc:
            print(f"error: cannot reach the Dask scheduler at {args.scheduler}: {exc}", file=sys.stderr)
            return 2
        executor = client.get_executor()
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        report = run_graph(tasks, store, force_stages=force, jobs=args.jobs, executor=executor,
                           progress=not args.no_progress, log=lambda m: print(m, file=sys.stderr))
    except Terminated:
        print("terminated (SIGTERM): workers stopped, finished artefacts are kept; rerun to continue",
              file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("interrupted: workers stopped, finished artefacts are kept; rerun to continue", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
        if client is not None:
            client.close()
    for path in merge_object_recordings(tasks, store, Path(args.reports) / "recordings", params.experiment.name,
                                        log=lambda m: print(m, file=sys.stderr),
                                        jobs=args.jobs or os.cpu_count() or 1):
        print(f"recording: {relative(path)}")
    published = publish_reports(tasks, store, Path(args.reports))
    table = Path(args.reports) / "table1.txt"
    if published and table in published:
        print(f"\nTable I ({params.experiment.name}; tables and plots in {relative(Path(args.reports))}/):")
        print(table.read_text())
    for line in summary_lines(tasks, report):
        print(line)
    if report.failed or report.blocked:
        print(f"\n{len(report.failed)} task(s) failed, {len(report.blocked)} not run because of them:",
              file=sys.stderr)
        for name, error in report.failed:
            print(f"  FAILED {name}: {error}", file=sys.stderr)
        for name, reason in report.blocked[:20]:
            print(f"  not run {name}: {reason}", file=sys.stderr)
        if len(report.blocked) > 20:
            print(f"  ... and {len(report.blocked) - 20} more not run", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
