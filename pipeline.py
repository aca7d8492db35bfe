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
import re
import shutil
import signal
import sys
from pathlib import Path

from geocage.reporting.entities import entity_path
from geocage.workflow.cache import Store, write_problem
from geocage.workflow.cluster import check_workers
from geocage.workflow.graph import STAGES, build_graph
from geocage.workflow.params import PROJECT_ROOT, ParamsError, load_params
from geocage.workflow.provenance import now, run_record, write_json
from geocage.workflow.publish import merge_object_recordings, publish_reports, relative
from geocage.workflow.run import Terminated, run_graph, summary_lines
from geocage.workflow.selection import parse_where, select
from geocage.workflow.status import Explainer, plan_states


def _add_experiment_args(parser: argparse.ArgumentParser) -> None:
    """--params, -P and --store: which experiment, and where its artefacts are (every command)."""
    parser.add_argument("--params", default=str(PROJECT_ROOT / "params.yaml"), help="parameter file")
    parser.add_argument("-P", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override one parameter (repeatable); the value is read as YAML")
    parser.add_argument("--store", default=str(PROJECT_ROOT / "data" / "derived"), help="artefact folder")


def _add_selection_args(parser: argparse.ArgumentParser) -> None:
    """--until, --only and --where: which tasks of the experiment."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--until", choices=STAGES, help="this stage and exactly the tasks it needs")
    group.add_argument("--only", choices=STAGES, help="only this stage's tasks (their inputs must be cached)")
    parser.add_argument("--where", metavar="LABEL=VALUE[,...]",
                        help="only tasks with these labels (object, sample, scale, hand, cage, replicate, ranking, "
                             "rank; '|' between alternatives), and what they need: --where hand=schunk_sdh,scale=4|8")


def _selected(args, graph):
    """The tasks of ``graph`` that ``--until/--only/--where`` select; ValueError for a bad --where."""
    where = parse_where(args.where) if args.where else None
    return select(graph, until=args.until, only=args.only, where=where)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_experiment_args(parser)
    _add_selection_args(parser)
    parser.add_argument("--force", nargs="?", const="", default=None, metavar="STAGE",
                        help="recompute STAGE (or every selected stage) even if cached")
    parser.add_argument("--dry-run", action="store_true", help="list what would be computed; compute nothing")
    parser.add_argument("--why", action="store_true",
                        help="with --dry-run: say for each task what changed since it was last computed")
    parser.add_argument("--debug", action="store_true", help="print the full traceback of a failed task")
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
    parser.add_argument("--no-recordings", action="store_true",
                        help="publish the tables and run.json but merge no recordings (the task recordings stay "
                             "in the store; for ablations and sweeps that only read verdicts)")
    args = parser.parse_args(argv)
    if args.force and args.force not in STAGES:
        parser.error(f"--force: unknown stage {args.force!r} (choose from {', '.join(STAGES)})")
    return args


KEEP_PARTIAL = 10  # partial-run report folders kept under reports/partial/


def partial_reasons(args: argparse.Namespace, report) -> list[str]:
    """Why a run covers only part of the experiment (empty for a complete run)."""
    reasons = []
    if args.only:
        reasons.append(f"--only {args.only}")
    if args.until and args.until != STAGES[-1]:
        reasons.append(f"--until {args.until}")
    if args.where:
        reasons.append(f"--where {args.where}")
    if report.failed or report.blocked:
        reasons.append(f"{len(report.failed)} failed and {len(report.blocked)} blocked task(s)")
    return reasons


def partial_folder(reports: Path) -> Path:
    """A new ``reports/partial/<UTC time>-<run number>/`` (``latest`` links to it); only
    the newest KEEP_PARTIAL such folders are kept."""
    import shutil
    import time

    root = reports / "partial"
    root.mkdir(parents=True, exist_ok=True)
    runs = _partial_runs(root)
    number = _run_number(runs[-1]) + 1 if runs else 1
    while True:  # two runs starting at once take consecutive numbers
        folder = root / f"{time.strftime('%Y%m%d-%H%M%S', time.gmtime())}-{number:04d}"
        try:
            folder.mkdir()
            break
        except FileExistsError:
            number += 1
    latest = root / "latest"
    tmp = root / f".latest.{os.getpid()}"
    tmp.unlink(missing_ok=True)
    tmp.symlink_to(folder.name)
    os.replace(tmp, latest)
    for old in runs[:max(0, len(runs) - (KEEP_PARTIAL - 1))]:
        shutil.rmtree(old, ignore_errors=True)
    return folder


def earlier_recordings(reports: Path) -> list[Path]:
    """Recording folders of earlier runs, the complete run's first, then the partial runs'
    newest first: a merged file made from the same task recordings is reused from there."""
    root = reports / "partial"
    runs = _partial_runs(root) if root.is_dir() else []
    return [reports / "recordings", *(run / "recordings" for run in reversed(runs))]


def _partial_runs(root: Path) -> list[Path]:
    """The partial-run folders under ``root`` (not ``latest``), oldest first."""
    return sorted((p for p in root.iterdir() if p.is_dir() and not p.is_symlink() and p.name[:1].isdigit()),
                  key=_run_number)


def _run_number(folder: Path) -> int:
    """The run number a partial folder's name ends with (``20261215-201538-0007`` -> 7)."""
    tail = folder.name.rsplit("-", 1)[-1]
    return int(tail) if tail.isdigit() and folder.name.count("-") == 2 else 0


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


def dry_run(tasks, store: Store, force: set[str] | None, *, why: bool = False) -> int:
    """List what a run would compute or could not run, and per stage how many; with
    ``why`` the reasons each task is not cached."""
    plan, damaged = plan_states(tasks, store, force)
    explain = Explainer(store)
    for task in tasks:
        state = plan.state[task.key]
        if state == "blocked":
            print(f"would not run {task.name}: needs {', '.join(plan.missing[task.key])}, not cached")
        elif state == "compute":
            line = f"would compute {task.name} -> {relative(store.path(task.stage, task.key))}"
            if why:
                forced = force is not None and (not force or task.stage in force)
                line += "\n    because " + "; ".join(explain.reasons(task, forced=forced))
            print(line)
    for name, problem in damaged:
        print(f"damaged: {name}: {problem}")
    for line in _stage_counts(tasks, plan):
        print(line)
    return 0


def _stage_counts(tasks, plan) -> list[str]:
    lines = []
    for stage in STAGES:
        states = [plan.state[t.key] for t in tasks if t.stage == stage]
        if states:
            b = states.count("blocked")
            lines.append(f"{stage}: {states.count('compute')} to compute, {states.count('cached')} cached"
                         + (f", {b} blocked" if b else ""))
    return lines


def status(argv: list[str]) -> int:
    """``pipeline.py status``: per stage, how many tasks are cached, to compute or blocked,
    and why those to compute are not cached (what changed since their label's artefact
    was made: a code file, a library version, a parameter old -> new, an input)."""
    parser = argparse.ArgumentParser(prog="pipeline.py status", description=status.__doc__)
    _add_experiment_args(parser)
    _add_selection_args(parser)
    parser.add_argument("--all", action="store_true", help="one line per task instead of reasons grouped")
    args = parser.parse_args(argv)
    try:
        params, base = load_params(args.params, args.overrides)
        tasks = _selected(args, build_graph(params, base))
    except (ParamsError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    store = Store(args.store)
    plan, damaged = plan_states(tasks, store, None)
    explain = Explainer(store)
    for stage in STAGES:
        stage_tasks = [t for t in tasks if t.stage == stage]
        if not stage_tasks:
            continue
        print(_stage_counts(stage_tasks, plan)[0])
        groups: dict[str, list[str]] = {}
        for task in stage_tasks:
            state = plan.state[task.key]
            if state == "cached":
                continue
            if state == "blocked":
                reason = f"blocked: needs {', '.join(plan.missing[task.key])}, not cached"
                if not args.all:  # one group per kind of missing input, not per task
                    reason = "blocked: needs " + ", ".join(sorted({m.split("[", 1)[0] for m in
                                                                   plan.missing[task.key]})) + " not cached"
            else:
                reason = "; ".join(explain.reasons(task))
                if not args.all:  # "input mesh (remesh[cup, 1]) changed" -> "input mesh changed"
                    reason = re.sub(r" \([^()]*\[[^\]]*\]\)", "", reason)
            if args.all:
                print(f"  {task.name}: {reason}")
            else:
                groups.setdefault(reason, []).append(task.name)
        for reason, names in sorted(groups.items(), key=lambda item: -len(item[1])):
            print(f"  {len(names)} because {reason}; e.g. {names[0]}")
    for name, problem in damaged:
        print(f"damaged: {name}: {problem}")
    return 0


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


def _dask_executor(address: str, store: Store, stages: set[str]):
    """(client, executor) for the Dask scheduler at ``address`` once its workers are checked
    to run this experiment's code; or an error message."""
    from distributed import Client

    try:
        client = Client(address, timeout=30)
    except (OSError, TimeoutError) as exc:
        return None, f"error: cannot reach the Dask scheduler at {address}: {exc}"
    problems = check_workers(client, store.root, stages)
    if problems:
        client.close()
        return None, "\n".join([f"error: the Dask workers at {address} cannot run this experiment:",
                                *(f"  {line}" for line in problems)])
    # impure: distributed names a pure call by its arguments, and a task submitted again (a
    # suspect rerun alone after KilledWorker) would get back the failed future still held
    return client, client.get_executor(pure=False)


def _run(args, tasks, store: Store, force, executor):
    """run_graph with SIGTERM turned into a clean stop; (report, None) or (None, exit status)."""
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return run_graph(tasks, store, force_stages=force, jobs=args.jobs, executor=executor,
                         progress=not args.no_progress, log=lambda m: print(m, file=sys.stderr)), None
    except Terminated:
        print("terminated (SIGTERM): workers stopped, finished artefacts are kept; rerun to continue",
              file=sys.stderr)
        return None, 143
    except KeyboardInterrupt:
        print("interrupted: workers stopped, finished artefacts are kept; rerun to continue", file=sys.stderr)
        return None, 130
    finally:
        signal.signal(signal.SIGTERM, previous)


def _publish(args, argv, params, graph, tasks, store: Store, report, started) -> None:
    """Merged recordings, tables and run.json: into reports/ after a complete run, else into
    a new reports/partial/ folder; Table I printed when it was made."""
    partial = partial_reasons(args, report)
    target = Path(args.reports) if not partial else partial_folder(Path(args.reports))
    if partial:
        print(f"partial run ({'; '.join(partial)}): reports go to {relative(target)}/, "
              f"{relative(Path(args.reports))}/ is left as the last complete run made it", file=sys.stderr)
    # a merged recording holds every cached task of its object, not only this run's; the
    # objects are those of the run's tasks and of their inputs (aggregate reads them all)
    objects = {t.label.get("object", t.stage) for task in tasks for t in [task, *task.inputs.values()]}
    everything = [t for t in graph if t.label.get("object", t.stage) in objects]
    merged = [] if args.no_recordings else merge_object_recordings(
        everything, store, target / "recordings", params.experiment.name, log=lambda m: print(m, file=sys.stderr),
        jobs=args.jobs or os.cpu_count() or 1, reuse=earlier_recordings(Path(args.reports)),
        ups={name: spec.up for name, spec in params.objects.items()})
    for path in merged:
        print(f"recording: {relative(path)}")
    published = publish_reports(tasks, store, target)
    counts = {stage: report.stage_counts(stage) for stage in STAGES if any(t.stage == stage for t in tasks)}
    record = run_record(argv=argv, params=params.model_dump(mode="json"), overrides=args.overrides,
                        complete=not partial, reasons=partial, started=started, counts=counts,
                        published=[p.name for p in published])
    write_json(target / "run.json", record)
    table = target / "table1.txt"
    if published and table in published:
        print(f"\nTable I ({params.experiment.name}; tables and plots in {relative(target)}/):")
        print(table.read_text())


def disk_full_message(store: Store, tasks, report) -> str:
    """One message for a run stopped by a full disk: the store, its free space, and what the
    tasks not yet in it need, estimated from the artefacts of their stages already there."""
    free = shutil.disk_usage(store.root).free
    largest: dict[str, int] = {}
    missing: dict[str, int] = {}
    for task in tasks:  # committed artefacts have their meta.json (written last); no need to hash them here
        folder = store.path(task.stage, task.key)
        if (folder / "meta.json").is_file():
            size = sum(f.stat().st_size for f in folder.iterdir() if f.is_file())
            largest[task.stage] = max(largest.get(task.stage, 0), size)
        else:
            missing[task.stage] = missing.get(task.stage, 0) + 1
    needed = float(sum(count * largest.get(stage, 0) for stage, count in missing.items()))
    return (f"error: the store {store.root} is full (no space left on device) while {report.disk_full} was "
            f"written: {free / 1e6:.1f} MB free there, and the tasks not yet in it need about {needed / 1e6:.1f} MB "
            f"more (as many as their stages' largest artefacts so far). The run stopped; finished artefacts are "
            f"kept and none is half written. Free space there, then rerun.")


def _report_failures(report, debug: bool) -> int:
    """List the failed and blocked tasks on standard error; the exit status (1 if any)."""
    if not (report.failed or report.blocked):
        return 0
    print(f"\n{len(report.failed)} task(s) failed, {len(report.blocked)} not run because of them:",
          file=sys.stderr)
    for name, error in report.failed:
        print(f"  FAILED {name}: {error}", file=sys.stderr)
        if debug and report.tracebacks.get(name):
            print("    " + report.tracebacks[name].replace("\n", "\n    "), file=sys.stderr)
    if report.failed and not debug:
        print("  (--debug prints each failure's traceback)", file=sys.stderr)
    for name, reason in report.blocked[:20]:
        print(f"  not run {name}: {reason}", file=sys.stderr)
    if len(report.blocked) > 20:
        print(f"  ... and {len(report.blocked) - 20} more not run", file=sys.stderr)
    return 1


def view_result(argv: list[str]) -> int:
    """``pipeline.py view OBJECT [--where hand=...,scale=...,sample=...]``: open Rerun's viewer on
    the object's merged recording, its layout on the first grasp the selection names (or print
    the command that does, where there is no display or with --print)."""
    from geocage.reporting.blueprint import TABS
    from geocage.workflow import view

    parser = argparse.ArgumentParser(prog="pipeline.py view", description=view_result.__doc__)
    _add_experiment_args(parser)
    parser.add_argument("object", help="an object of the experiment")
    parser.add_argument("--where", metavar="LABEL=VALUE[,...]", help="which grasp: hand, cage, scale, sample, ...")
    parser.add_argument("--reports", default=str(PROJECT_ROOT / "reports"), help="where the run published")
    parser.add_argument("--tab", choices=TABS, default="grasp", help="the tab it opens on")
    parser.add_argument("--print", dest="print_only", action="store_true", help="print the command, open nothing")
    args = parser.parse_args(argv)
    try:
        params, base = load_params(args.params, args.overrides)
        rrd, layout, grasp = view.grasp_layout(params, base, Path(args.reports), args.object, args.where, args.tab,
                                               store=Path(args.store))
    except (ParamsError, view.ViewError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    launch = view.has_display() and not args.print_only
    command = view.open_in_viewer(rrd, layout, launch=launch)
    if grasp is not None:
        print(f"grasp: {grasp.name}")
    print(("opened: " if launch else "") + view.quoted(command))
    return 0


SUBCOMMANDS = {"show": show, "gc": gc, "status": status, "view": view_result}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] and argv[0] in SUBCOMMANDS:
        return SUBCOMMANDS[argv[0]](argv[1:])
    args = parse_args(argv)
    if args.check_cache:
        return check_cache(Store(args.store))
    try:
        params, base = load_params(args.params, args.overrides)
    except ParamsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    store = Store(Path(args.store).resolve())  # absolute: workers elsewhere get the same path
    try:
        graph = build_graph(params, base)
    except ParamsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        tasks = _selected(args, graph)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    force = None if args.force is None else ({args.force} if args.force else set())
    if args.dry_run:
        return dry_run(tasks, store, force, why=args.why)
    for role, folder in (("store", store.root), ("reports folder", Path(args.reports).resolve())):
        problem = write_problem(folder)
        if problem:
            print(f"error: the {role} {problem}: nothing was computed (choose another with "
                  f"--{'store' if role == 'store' else 'reports'})", file=sys.stderr)
            return 2
    store.clean_tmp()
    started = now()
    client = executor = None
    if args.scheduler:
        client, executor = _dask_executor(args.scheduler, store, {t.stage for t in tasks})
        if client is None:
            print(executor, file=sys.stderr)
            return 2
    try:
        report, status_code = _run(args, tasks, store, force, executor)
    finally:
        if client is not None:
            client.close()
    if report is None:
        return status_code
    if report.disk_full:
        print(disk_full_message(store, tasks, report), file=sys.stderr)
        return 3
    _publish(args, argv, params, graph, tasks, store, report, started)
    for line in summary_lines(tasks, report):
        print(line)
    return _report_failures(report, args.debug)


if __name__ == "__main__":
    sys.exit(main())
