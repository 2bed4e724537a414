"""The `contractile` command. It dispatches; it never computes.

Exit status (docs/theory.md §8): 0 success, 1 a failed self-check, 2 bad
input (a scene key, a parameter, an option, or a scene the chosen model cannot
represent), 3 a limit point met before the requested load, 4 a run that failed
(the solver stopped short, or its result was not finite; `sweep`: a case without
a result or a limit point), 130 an interrupted sweep (Ctrl-C; a rerun resumes it).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from contractile import results
from contractile.app import reference_build, sweep, sweep_table
from contractile.app.accuracy import LABELS, compiled_errors, describe_error
from contractile.app.paper import main as paper_report
from contractile.app.report import ReportError
from contractile.app.report import main as report
from contractile.app.run_case import OptionError, model_options, run_case
from contractile.app.sweep import SpecError
from contractile.app.tradeoff import main as tradeoff
from contractile.control.demo import main as demo
from contractile.control.shape_demo import SCENE as SHAPE_SCENE
from contractile.control.shape_demo import main as shape_demo
from contractile.fmu.build import DEFAULT_NODES, DEFAULT_SHEET_RESOLUTION, SHEET_RUNG, FMUBuildError, build, check_build, default_nodes, default_rung
from contractile.fullfield.linsolve import use_threads
from contractile.kernels import Kernel
from contractile.law import solid_point_function
from contractile.params import ParameterError
from contractile.reduced.averaged import FAMILIES
from contractile.reduced.ladder import UnknownRung, check_rung
from contractile.reference import ReferenceNotFound
from contractile.scene import DEFAULT_SCENE, SceneError, catalog_names, load_scene
from contractile.system import engine
from contractile.system.run import run
from contractile.system.spec import SystemSpecError, load_spec
from contractile.system.ssp import build_ssp, validate
from contractile.tolerances import tolerance, within
from contractile.verification import all_checks

MODELS = ("fullfield", "reduced")
REFERENCE_HELP = ("a full-field reference folder (holding manifest.json) instead of the dataset shipped with the "
                  "package; also $CONTRACTILE_REFERENCE")
EXIT_CHECK_FAILED, EXIT_BAD_INPUT, EXIT_RUN_FAILED = 1, 2, 4
EXIT_INTERRUPTED = 130  # Ctrl-C, as shells report it


def _scenes(args) -> int:
    if args.action == "list":
        width = max(map(len, catalog_names()))
        for name in catalog_names():
            print(f"{name:<{width}}  {load_scene(name).description}")
    else:
        sys.stdout.write(load_scene(args.name, args.set).to_toml())
    return 0


def _selfcheck(args) -> int:
    print("material law self-check (closed-form homogeneous states, docs/theory.md §2-§4)")
    failed = 0
    for check in all_checks():
        failed += not check.passed
        status = "ok  " if check.passed else "FAIL"
        print(f"  {status} {check.name}: {check.value:.6g} (expected {check.expected:.6g}, error {check.error:.1e} < {check.tolerance:.0e})")
    print(f"material kernel backend: {Kernel(solid_point_function()).backend}")
    print(f"{'all checks passed' if not failed else f'{failed} check(s) FAILED'}")
    return EXIT_CHECK_FAILED if failed else 0


def _run(args) -> int:
    if args.threads is not None:
        use_threads(args.threads)
    scene = load_scene(args.scene, args.set)
    out_dir = Path(args.out or Path("runs") / f"{scene.name}-{args.model}")
    options = model_options(args.model, {"mesh": args.mesh, "rung": args.rung, "nodes": args.nodes,
                                         "past_limit": args.past_limit,
                                         "orientation_average": args.orientation_average or None})
    outcome, path, result = run_case(args.model, scene, out_dir, options)
    if outcome == "limit":
        print(result.line())
        print(f"wrote {path}")
        return results.LIMIT_EXIT_STATUS
    print(f"peak deflection {result['peak_deflection_m'] * 1e3:.4f} mm; wrote {path}")
    for warning in result.get("warnings", []):
        print(f"warning: {warning}")
    stability = result.get("stability") or {}
    if stability.get("stable") is False:  # an equilibrium, but one the sheet would leave (buckle, wrinkle)
        print(f"unstable: the converged state has {stability.get('negative_pivots')} negative eigenvalues of the "
              f"tangent's symmetric part ({stability.get('reason') or stability.get('modes')}); see result.json")
    return 0


def _reference(args) -> int:
    """Dispatch to the full-field reference builder (app/reference_build.py), on dask as a sweep is."""
    _check_workers(args)
    for scene in args.scenes or ():
        load_scene(scene)  # an unknown scene is a clear error before any work
    client, close = sweep.connect(args.scheduler, args.workers)
    try:
        print(_dask_line(client))
        path = reference_build.build(args.scenes or None, Path(args.out) if args.out else reference_build.DEFAULT_OUT,
                                     client)
    except KeyboardInterrupt:
        print("contractile reference build: interrupted; the same command resumes it (the finished solves are kept)",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        close()
    print(f"wrote {path}")
    return 0


def _check_workers(args) -> None:
    if args.workers is not None and (args.scheduler or args.workers < 1):
        raise OptionError("--workers sizes the local cluster: an integer >= 1, and not with --scheduler "
                          "(a scheduler has the workers started for it)")


def _dask_line(client) -> str:
    return (f"dask: {len(client.scheduler_info()['workers'])} worker(s) at {client.scheduler.address}; "
            f"dashboard {client.dashboard_link}")


def _python_path_note(records: list[dict]) -> str:
    """How many reduced cases the compiled path left to the Python path (case.json says why)."""
    python = sum(r.get("path") == "python" for r in records)
    return f", {python} on the Python path: their case.json says why" if python else ""


def _sweep(args) -> int:
    """Cases of a spec as dask tasks (app/sweep.py), then the table and plots (sweep_table.py)."""
    _check_workers(args)
    spec = sweep.read_spec(Path(args.spec))
    out_dir = Path(args.out or Path("runs") / Path(args.spec).stem)
    client, close = sweep.connect(args.scheduler, args.workers)
    try:
        print(_dask_line(client))
        records = sweep.run(spec, out_dir, client)
    except KeyboardInterrupt:
        done = sum(sweep.finished(out_dir / "cases" / case.name) is not None for case in spec.cases)
        print(f"contractile sweep: interrupted with {done} of {len(spec.cases)} cases finished; "
              "the same command runs the rest", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        close()
    for path in sweep_table.write_all(spec, out_dir):
        print(f"wrote {path}")
    rows = sweep_table.collect(spec, out_dir)
    counts = {o: sum(r["outcome"] == o for r in rows) for o in ("result", "limit", "error", "not run")}
    print(f"{len(rows)} cases: {counts['result']} results, {counts['limit']} limit points, {counts['error']} errors"
          + (f", {counts['not run']} not run" if counts["not run"] else "")
          + f" ({len(records)} run now" + _python_path_note(records) + ")")
    return EXIT_RUN_FAILED if counts["error"] or counts["not run"] else 0


def _tradeoff(args) -> int:
    """Error against cost per model and resolution (app/tradeoff/)."""
    for scene in args.scenes or ():
        load_scene(scene)  # an unknown scene is a clear error before any work
    for path in tradeoff(args.scenes, Path(args.out), args.quick, args.reference, args.reduced_only,
                          args.sheet_only):
        print(f"wrote {path}")
    return 0


def _report(args) -> int:
    """The main job: the whole chain on one scene, and its one-page report (app/report.py)."""
    try:
        return report(args.scene, Path(args.out), args.reference, args.rung, args.nodes)
    except ReportError as err:
        raise OptionError(str(err)) from None


def _paper(args) -> int:
    """The paper-figure report (app/paper.py)."""
    print(f"wrote {paper_report(args.mesh, Path(args.out))}")
    return 0


def _fmu(args) -> int:
    """Generate the FMU from the reduced model (fmu/build.py)."""
    families = FAMILIES if args.orientation_average else 1
    scene = load_scene(args.scene, args.set)
    rung = args.rung or default_rung(scene, families)
    try:
        platforms = None if args.platforms is None else [name.strip() for name in args.platforms.split(",")]
        nodes = check_build(scene, rung, args.nodes, families)
        path = build(scene, args.out, args.fmi, nodes, rung, families, platforms)
    except FMUBuildError as err:
        raise OptionError(str(err)) from None
    shape = ("cap rung" if rung == "cap" else f"sheet rung, resolution {nodes}" if rung == SHEET_RUNG
             else f"{rung} rung, {nodes} elements")
    print(f"wrote {path} (FMI {args.fmi}.0, ME + CS, {shape}, scene {scene.name}): "
          f"{_accuracy_line(scene.name, rung, nodes, families, bool(args.set))}")
    return 0


def _accuracy_line(scene_name: str, rung: str, nodes: int, families: int, overridden: bool) -> str:
    """The FMU's errors against the committed full field on its scene, measured now on its own code
    (contractile.app.accuracy): the peak and the time measures, each against its documented
    tolerance; t90 judged only where the reference's is well conditioned."""
    if overridden:
        return "its error against the full field is not measured here (--set changes the scene the reference was made for)"
    errors = compiled_errors(scene_name, rung, nodes, families=families)
    if errors is None:
        return "its error against the full field is not measured here (no committed reference for this scene)"
    default = (scene_name, rung, nodes, families) == (DEFAULT_SCENE, "shell", DEFAULT_NODES["shell"], 1)
    sheet_default = rung == SHEET_RUNG and nodes == default_nodes(load_scene(scene_name), rung)
    kind = "fmu-default" if default else "fmu-sheet" if sheet_default else rung
    parts, verdicts = [], []
    for quantity in ("peak_deflection_m", "response_distance", "instant_fraction", "viscous_tau_s", "t90_s"):
        if quantity in errors["missing"]:
            parts.append(f"{LABELS[quantity]} not measured ({errors['missing'][quantity]})")
            continue
        if quantity not in errors:
            continue
        error, limit = errors[quantity], tolerance(kind, quantity)
        poor = quantity == "t90_s" and errors.get("t90_poorly_conditioned")
        parts.append(describe_error(quantity, error, None if poor else limit, poor))
        if limit is not None and not poor:
            verdicts.append(within(kind, quantity, error))
    verdict = ("" if not verdicts else "; meets its documented tolerance" if all(verdicts)
               else "; MISSES its documented tolerance (docs/validation.md)")
    return ("the accurate default; " if default else "") + "against the full field on this scene: " + ", ".join(parts) + verdict


def _control(args) -> int:
    """The closed-loop tracking demo (control/demo.py): NMPC on a cheap rung, the shell FMU as the plant;
    with --scene circle-zones-a the shape demo (control/shape_demo.py) on the sheet."""
    if args.scene is not None:
        if args.scene != SHAPE_SCENE:
            raise OptionError(f"--scene: the shape demo runs on {SHAPE_SCENE!r} (its zones and reference); without "
                              f"--scene the peak demo runs on circle-radial-fiber12, got {args.scene!r}")
        try:
            shape_demo(args.plot, args.fmu, args.python_plant)
        except FMUBuildError as err:
            raise OptionError(str(err)) from None
        return 0
    try:
        check_rung(args.rung)
    except UnknownRung as err:
        raise OptionError(str(err)) from None
    if args.rung != "cap" and args.nodes < 2:
        raise OptionError(f"--nodes must be >= 2, got {args.nodes}")
    if not args.duration > 1.0:
        raise OptionError(f"--duration must be > 1 s (the error is measured after the first second), got {args.duration}")
    try:
        demo(args.plot, args.rung, args.nodes, args.duration)
    except FMUBuildError as err:  # the plant FMU could not be built (no C compiler, a compile error)
        raise OptionError(str(err)) from None
    return 0


def _system(args) -> int:
    """The membrane in a pneumatic circuit: an SSP (system/ssp.py), run in ecos (engine.py)."""
    if args.action == "build":
        try:
            spec = load_spec(args.spec)
        except SystemSpecError as err:
            raise OptionError(str(err)) from None
        try:
            path = build_ssp(spec, args.out)
        except FMUBuildError as err:
            print(f"contractile: error: {err}", file=sys.stderr)
            return EXIT_BAD_INPUT
        problems = validate(path)
        if problems:
            print(f"contractile: the SSP does not validate: {problems[0]}", file=sys.stderr)
            return EXIT_RUN_FAILED
        print(f"wrote {path}: {len(spec.membranes)} membrane(s) and the supply, validated against the SSP 1.0 schema")
        return 0

    try:
        out = run(args.ssp, args.step, args.until, args.out, args.coupling,
                  warn=lambda text: print(f"contractile: warning: {text}", file=sys.stderr))
    except engine.EngineMissing as err:
        raise OptionError(str(err)) from None
    except engine.CouplingFailed as err:
        print(f"contractile: run failed: {err}", file=sys.stderr)
        return EXIT_RUN_FAILED
    except ValueError as err:
        raise OptionError(str(err)) from None
    e = out["estimate"]
    print(f"wrote {out['csv']} and {out['plot']} ({args.coupling}, step {args.step:g} s to {args.until:g} s); "
          f"coupling ratio a = {e['coupling_ratio']:.3g}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="contractile", description="Soft electrically contractile membranes: scenes, models, results.")
    sub = parser.add_subparsers(dest="command", required=True)

    check = sub.add_parser("selfcheck", help="check the material law against closed-form homogeneous solutions")
    check.set_defaults(handler=_selfcheck)

    scenes = sub.add_parser("scenes", help="the scene catalog")
    scene_sub = scenes.add_subparsers(dest="action", required=True)
    scene_sub.add_parser("list", help="list the catalog scenes")
    show = scene_sub.add_parser("show", help="print a scene as TOML, defaults filled in")
    show.add_argument("name", help="catalog name or scene file")
    show.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a dotted key")
    scenes.set_defaults(handler=_scenes)

    run = sub.add_parser("run", help="run a model on a scene and write result.json")
    run.add_argument("scene", help="catalog name or scene file")
    run.add_argument("--model", choices=MODELS, required=True)
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a dotted key, e.g. load.pressure_Pa=50")
    run.add_argument("--out", help="output folder (default runs/SCENE-MODEL)")
    run.add_argument("--mesh", help="full field: mesh level (coarse, medium, fine, paper)")
    run.add_argument("--rung", help="reduced: shell (default, the most accurate), membrane or cap; sheet "
                     "(the 2D mesh, default for scenes that are not axisymmetric)")
    run.add_argument("--nodes", type=int, help="reduced: number of nodes")
    run.add_argument("--threads", type=int, help="full field: threads of the sparse direct solver (default: MKL's, "
                                                 "or OMP_NUM_THREADS / MKL_NUM_THREADS)")
    run.add_argument("--past-limit", type=int, metavar="K",
                     help="reduced, steady: at a limit point, continue K points beyond it by arc length (into limit.json)")
    run.add_argument("--orientation-average", action="store_true",
                     help="reduced: run uniform fibers on the disc averaged over orientations (an approximation, docs/reduced.md)")
    run.set_defaults(handler=_run)

    sweep_parser = sub.add_parser("sweep", help="a design sweep: the cases of a spec as dask.distributed tasks, a table and plots")
    sweep_parser.add_argument("spec", help="the sweep spec (TOML; app/sweep.py describes it)")
    sweep_parser.add_argument("--scheduler", metavar="ADDRESS", help="a running dask scheduler (tcp://host:8786); default: a local cluster")
    sweep_parser.add_argument("--workers", type=int, help="local cluster: worker processes, one thread each (default: one per core)")
    sweep_parser.add_argument("--out", help="output folder (default runs/SPEC-NAME); a rerun into it skips the finished cases")
    sweep_parser.set_defaults(handler=_sweep)

    reference = sub.add_parser("reference", help="the full-field reference dataset")
    ref_sub = reference.add_subparsers(dest="action", required=True)
    ref_build = ref_sub.add_parser("build", help="solve catalog scenes on three levels and write the dataset")
    ref_build.add_argument("--scenes", nargs="+", help="catalog scenes (default: all)")
    ref_build.add_argument("--out", help="output folder (default: reference/fullfield under the working directory, "
                                         "the committed dataset when run from the clone)")
    ref_build.add_argument("--scheduler", metavar="ADDRESS", help="a running dask scheduler; default: a local cluster")
    ref_build.add_argument("--workers", type=int, help="local cluster: worker processes, one thread each (default: one per core)")
    reference.set_defaults(handler=_reference)

    paper = sub.add_parser("paper", help="the seed paper's Figures 2-7 with our law: markdown and PNG")
    paper.add_argument("--mesh", default="fine", help="3D mesh level of the non-axisymmetric cases (default fine)")
    paper.add_argument("--out", default="docs/paper", help="output folder (default docs/paper); solved cases are kept there")
    paper.set_defaults(handler=_paper)

    report = sub.add_parser("report", help="the main job: self-check, reduced model, FMU in fmpy, full field, "
                                           "judged against the reference and the documented tolerances (exit 1 "
                                           "when one is missed); a one-page report")
    report.add_argument("scene", nargs="?", default=DEFAULT_SCENE, help=f"catalog name (default {DEFAULT_SCENE})")
    report.add_argument("--out", default="runs/report", help="output folder (default runs/report)")
    report.add_argument("--reference", metavar="DIR", help=REFERENCE_HELP)
    report.add_argument("--rung", default="shell", help="the reduced rung and its FMU: shell (default), membrane or cap")
    report.add_argument("--nodes", type=int, help="their elements (default: the reduced run 80, the FMU its default build)")
    report.set_defaults(handler=_report)
    trade = sub.add_parser("tradeoff", help="error against cost of every model and resolution on scenes (docs/tradeoff/)")
    trade.add_argument("--scenes", nargs="+", help="catalog scenes (default: the ones docs/tradeoff/ holds)")
    how = trade.add_mutually_exclusive_group()
    how.add_argument("--quick", action="store_true",
                     help="solve only the full field's coarse levels (seconds each), read the finer ones from the "
                          "committed data, and run fewer element counts")
    how.add_argument("--reduced-only", action="store_true",
                     help="measure only the reduced rungs; keep the scene's other entries from its file in --out, "
                          "or read the full field from the committed data")
    how.add_argument("--sheet-only", action="store_true",
                     help="measure only the sheet rung (non-axisymmetric scenes); keep the scene's other entries from "
                          "its file in --out (a scene without one: as --reduced-only)")
    trade.add_argument("--out", default="docs/tradeoff", help="output folder (default docs/tradeoff)")
    trade.add_argument("--reference", metavar="DIR", help=REFERENCE_HELP)
    trade.set_defaults(handler=_tradeoff)

    fmu = sub.add_parser("fmu", help="the reduced model as an FMU")
    fmu_sub = fmu.add_subparsers(dest="action", required=True)
    fmu_build = fmu_sub.add_parser("build", help="generate an FMU (FMI 2.0 or 3.0, Model Exchange and Co-Simulation)")
    fmu_build.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version (default 2)")
    fmu_build.add_argument("--scene", default=DEFAULT_SCENE, help=f"scene whose loads are the inputs' start values (default {DEFAULT_SCENE})")
    fmu_build.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a dotted key of the scene")
    fmu_build.add_argument("--rung", help="reduced-model rung: shell (default on an axisymmetric scene, the most "
                                          "accurate), membrane or cap; sheet (the 2D rung: the default otherwise)")
    fmu_build.add_argument("--nodes", type=int, help=f"elements (default: shell {DEFAULT_NODES['shell']}, the coarsest within "
                                                      f"1 %% of the full field on the default scene; membrane "
                                                      f"{DEFAULT_NODES['membrane']}); the sheet's rings or cells along the "
                                                      f"half-length ({DEFAULT_SHEET_RESOLUTION['circle']} and "
                                                      f"{DEFAULT_SHEET_RESOLUTION['rectangle']}: the coarsest within 2 %% on "
                                                      f"the scenes it serves, docs/fmu.md)")
    fmu_build.add_argument("--orientation-average", action="store_true",
                           help="uniform fibers on the disc, averaged over orientations (an approximation, docs/reduced.md)")
    fmu_build.add_argument("--platforms", metavar="LIST",
                           help="binaries for these platforms, comma-separated, of linux64, win64, darwin64 (default: "
                                "this platform's); the others are cross-compiled by zig (python -m pip install ziglang)")
    fmu_build.add_argument("--out", required=True, help="the .fmu file to write")
    fmu.set_defaults(handler=_fmu)

    control = sub.add_parser("control", help="controllers on the reduced model (docs/control.md)")
    control_sub = control.add_subparsers(dest="action", required=True)
    demo = control_sub.add_parser("demo", help="NMPC tracking a peak reference with both fields, the shell FMU as the plant")
    demo.add_argument("--plot", help="write the plot (reference, peak, fields, pull-in margin against time) to this PNG")
    demo.add_argument("--rung", default="membrane", help="the controller's model: cap, membrane (default) or shell")
    demo.add_argument("--nodes", type=int, default=8, help="the controller model's elements (default 8; the cap has 1)")
    demo.add_argument("--duration", type=float, default=4.5, help="simulated time [s] (default 4.5)")
    demo.add_argument("--scene", default=None, help=f"{SHAPE_SCENE}: the shape demo (peak height, position and "
                      "centre slope with every zone's fields, docs/control.md)")
    demo.add_argument("--fmu", default=None, help="with --scene: this sheet FMU as the plant (default: the scene's, "
                      "built at 12 rings)")
    demo.add_argument("--python-plant", action="store_true", help="with --scene: the sheet rung stepped in Python "
                      "as the plant instead of its FMU")
    control.set_defaults(handler=_control)

    system = sub.add_parser("system", help="the membrane in a pneumatic circuit: an SSP, co-simulated (docs/system.md)")
    system_sub = system.add_subparsers(dest="action", required=True)
    system_build = system_sub.add_parser("build", help="write the circuit of SPEC.toml as an SSP 1.0 file with its FMUs")
    system_build.add_argument("spec", help="the system spec (TOML: membranes, supply, protocol; docs/system.md)")
    system_build.add_argument("--out", required=True, help="the .ssp file to write")
    system_run = system_sub.add_parser("run", help="co-simulate an SSP in ecos: CSV with units and a plot")
    system_run.add_argument("ssp", help="the .ssp file (contractile system build)")
    system_run.add_argument("--step", type=float, default=1e-3, help="communication step [s] (default 1e-3)")
    system_run.add_argument("--until", type=float, default=3.0, help="stop time [s] (default 3)")
    system_run.add_argument("--coupling", default="ecos", choices=("ecos", "jacobi", "gauss-seidel", "iterated"),
                            help="ecos (default; Jacobi), or our fmpy master: jacobi, gauss-seidel, or iterated "
                                 "(get/set FMU state, stable at any dead volume)")
    system_run.add_argument("--out", default="runs/system", help="folder for system.csv and system.png (default runs/system)")
    system.set_defaults(handler=_system)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except (SceneError, ParameterError, results.SceneNotModelled, OptionError, SpecError, ReferenceNotFound) as err:
        print(f"contractile: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (results.RunFailed, results.ResultError) as err:
        print(f"contractile: run failed: {err}", file=sys.stderr)
        return EXIT_RUN_FAILED
    except BrokenPipeError:  # output piped into `head`: not an error of ours
        sys.stdout = open(os.devnull, "w")
        return 0


if __name__ == "__main__":
    sys.exit(main())
