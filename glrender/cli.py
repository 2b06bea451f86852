"""Command line: `glrender render | batch | validate | plan | info | bench`.

Exit codes: 0 success, 1 internal error (including no GL context),
2 bad input (a scene that breaks the format, bad arguments).
"""

from __future__ import annotations

if __name__ == "__main__":  # python -m glrender.cli: a signal while importing ends it quietly (interrupts.py)
    from glrender.interrupts import exit_quietly_on_signals

    exit_quietly_on_signals()

import argparse
import json
import os
import sys
import traceback
import warnings
from pathlib import Path

from . import __version__
from .errors import ContextError, GlrenderError, SceneError
from .files import atomic_write, atomic_write_bytes
from .gbuffer_layout import GBUFFER_LAYOUTS
from .interrupts import (
    exit_code,
    exit_program,
    exit_quietly_on_signals,
    interrupts_deferred,
    sigterm_as_interrupt,
)
from .options import SHADING_PATHS, RenderOptions
from .output_paths import STDOUT, UsageError, resolve_outputs

__all__ = ["atomic_write", "build_parser", "main"]

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT = 0, 1, 2


def _size(text: str):
    try:
        w, h = (int(v) for v in text.lower().split("x"))
        if w < 1 or h < 1:
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, e.g. 640x480, got {text!r}") from None
    return w, h


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def _outputs(text: str) -> tuple:
    from .frame_outputs import parse_outputs

    try:
        return parse_outputs(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _scene_options(parser):
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scene value before validation, e.g. settings.features.shadows=false (repeatable)",
    )
    parser.add_argument("--size", type=_size, metavar="WxH", help="output size, overrides settings.width/height")
    parser.add_argument(
        "--allow-outside-paths", action="store_true", help="allow file paths that resolve outside the scene's folder"
    )
    parser.add_argument(
        "--shading",
        choices=SHADING_PATHS,
        default="auto",
        help="forward: the paper's prepass + a pass per light; single: one pass where nothing needs the "
        "stencil; deferred: a G-buffer and a screen pass per light; masked: deferred, stencil lights as mask bits and "
        "one screen pass (with none, the unshadowed lights' passes in one); auto (default): the plan's choice",
    )
    parser.add_argument(
        "--gbuffer",
        choices=GBUFFER_LAYOUTS,
        default="compact",
        help="the deferred G-buffer's layout: compact (default; 40 bytes a pixel, up to 64 with specular and "
        "metallic-roughness maps) or full (64 bytes); the same image",
    )
    parser.add_argument(
        "--no-direct-ldr",
        dest="direct_ldr",
        action="store_false",
        help="keep the HDR target and the resolve pass where a one-pass frame could write sRGB8 itself",
    )


def _memory(text: str) -> int:
    from .limits import parse_bytes

    try:
        return parse_bytes(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a size such as 8G or 512M, got {text!r}") from None


def _budget_option(parser):
    from .limits import DEFAULT_MAX_MEMORY, format_bytes

    parser.add_argument(
        "--max-memory",
        type=_memory,
        default=DEFAULT_MAX_MEMORY,
        metavar="SIZE",
        help=f"refuse a scene whose estimated memory exceeds SIZE (e.g. 2G, 512M; default "
        f"{format_bytes(DEFAULT_MAX_MEMORY)}); see README, 'Untrusted scenes'",
    )


def _backend_option(parser):
    parser.add_argument(
        "--backend",
        choices=("auto", "egl", "osmesa"),
        default=None,
        help="GL backend (default: $GLRENDER_BACKEND or auto = EGL, then OSMesa)",
    )


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = 0.0
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a number of seconds > 0, got {text!r}")
    return value


def _batch_parser(sub):
    batch = sub.add_parser(
        "batch",
        help="render many jobs (a jobs file or an orbit sweep) in worker processes",
        description="Render every job of a JSON-lines jobs file (or --orbit N views of one scene) into "
        "DIR, recording each in DIR/manifest.jsonl. Bad jobs and crashing ones are recorded and the "
        "others go on; the exit code is the worst outcome (0 ok, 2 bad input, 1 failed).",
    )
    batch.add_argument("input", type=Path, help="JOBS.jsonl, or SCENE.json with --orbit N")
    batch.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    batch.add_argument("--orbit", type=_positive_int, metavar="N", help="N views on a circle around the camera target")
    batch.add_argument(
        "--outputs", type=_outputs, default=("rgb",), metavar="KINDS", help="default outputs of a job (rgb)"
    )
    batch.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scene value for every view of an --orbit sweep",
    )
    batch.add_argument("--workers", type=_positive_int, help="worker processes (default: one per two CPU cores)")
    batch.add_argument("--threads", type=_positive_int, help="llvmpipe threads per worker (LP_NUM_THREADS; default 2)")
    batch.add_argument("--engine", choices=("local", "ray"), default="local", help="local processes or a Ray cluster")
    batch.add_argument(
        "--ray-address", metavar="ADDR", help="Ray cluster to join (auto: the running one); default: start a local Ray"
    )
    batch.add_argument("--resume", action="store_true", help="skip jobs whose manifest record is ok and files decode")
    batch.add_argument("--job-timeout", type=_positive_float, metavar="S", help="fail a job after S seconds")
    batch.add_argument("-q", "--quiet", action="store_true", help="no progress bar or per-job errors; the summary only")
    batch.add_argument("--allow-outside-paths", action="store_true")
    _backend_option(batch)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="glrender", description=__doc__.split("\n")[0])
    parser.add_argument("--version", action="version", version=f"glrender {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    render = sub.add_parser(
        "render",
        help="render scene files to PNG images",
        description="Render one or more scene files. One bad scene does not stop "
        "the others; the exit code reports the worst outcome.",
    )
    render.add_argument("scenes", nargs="+", type=Path, help="scene JSON files")
    render.add_argument(
        "-o",
        "--output",
        metavar="OUT",
        help="NAME.png: that file (one scene); DIR/ or an existing folder: DIR/<scene>.png; "
        "-: the PNG to stdout; default: next to each scene, same name with .png",
    )
    render.add_argument(
        "--outputs",
        type=_outputs,
        default=("rgb",),
        metavar="KINDS",
        help="what to write, comma-separated: rgb (NAME.png), depth (metric, NAME.depth.npy), "
        "hdr (NAME.hdr.npy), camera (NAME.camera.json), normal (NAME.normal.npy), "
        "segmentation (NAME.segmentation.npy); default rgb",
    )
    render.add_argument("--hdr", action="store_true", help="also write the linear HDR image as .npy")
    render.add_argument("--depth", action="store_true", help="also write the window depth buffer as .npy")
    render.add_argument(
        "--stats",
        action="store_true",
        help="print the frame statistics (per-pass times: each pass is finished before the next)",
    )
    render.add_argument("--stats-json", action="store_true", help="print the frame statistics as JSON")
    render.add_argument(
        "--frames", type=_positive_int, default=1, help="render N >= 1 frames (timing); the last is saved"
    )
    render.add_argument("-q", "--quiet", action="store_true", help="no 'scene -> output' lines on stderr")
    _scene_options(render)
    _budget_option(render)
    _backend_option(render)

    validate = sub.add_parser("validate", help="check scene files without rendering")
    validate.add_argument("scenes", nargs="+", type=Path)
    validate.add_argument("--allow-outside-paths", action="store_true")
    _budget_option(validate)

    plan = sub.add_parser("plan", help="print the frame plan a scene produces")
    plan.add_argument("scene", type=Path)
    plan.add_argument("--json", action="store_true", help="machine-readable output")
    _scene_options(plan)

    _batch_parser(sub)

    info = sub.add_parser("info", help="print the GL renderer, version and backends")
    _backend_option(info)

    bench = sub.add_parser("bench", help="run the feature-cost benchmark (see bench/README.md)")
    bench.add_argument("--quick", action="store_true", help="reduced matrix, under a minute")
    bench.add_argument("--study", action="append", default=[], metavar="NAME", help="run only these studies")
    bench.add_argument("--out", type=Path, default=Path("bench/out"), help="output folder")
    bench.add_argument("--size", type=_size, metavar="WxH", help="resolution (default 640x480)")
    _backend_option(bench)
    return parser


def _load(path: Path, args):
    from .scene_loader import load_scene

    overrides = list(args.overrides)
    if getattr(args, "size", None):
        overrides += [f"settings.width={args.size[0]}", f"settings.height={args.size[1]}"]
    return load_scene(path, allow_outside_paths=args.allow_outside_paths, overrides=overrides)


def _render_kinds(args) -> tuple:
    """The output kinds of `render` (--outputs, with --hdr as an alias of hdr)."""
    kinds = list(args.outputs)
    if args.hdr and "hdr" not in kinds:
        kinds.append("hdr")
    if args.depth and "depth" in kinds:
        raise UsageError("--depth (window depth) and --outputs depth (metric depth) write the same file: pick one")
    if args.output == STDOUT and (kinds != ["rgb"] or args.depth):
        raise UsageError("-o -: only the PNG image can go to stdout")
    if args.output == STDOUT and sys.stdout.isatty():
        raise UsageError("-o -: stdout is a terminal; redirect it to a file or a pipe")
    return tuple(kinds)


def _ids_normals(renderer, view):
    from .ids_normals import IdsNormalsPass

    extra_pass = IdsNormalsPass(renderer)
    try:
        return extra_pass.run(renderer, view)
    finally:
        extra_pass.release()


def _write_frame(frame, renderer, view, out, kinds, args):
    """Write a frame's outputs (each atomically); `out` is the .png path or STDOUT."""
    import numpy as np

    from .frame_outputs import encode_outputs, npy_bytes, output_names

    encoded = encode_outputs(frame, view, kinds, lambda: _ids_normals(renderer, view))
    if out == STDOUT:
        sys.stdout.buffer.write(encoded["rgb"])
        sys.stdout.buffer.flush()
        return
    names = output_names(out.stem, kinds)
    for kind, data in encoded.items():
        atomic_write_bytes(out.parent / names[kind], data)
    if args.depth:
        atomic_write_bytes(out.with_suffix(".depth.npy"), npy_bytes(np.asarray(frame.depth)))


def cmd_render(args) -> int:
    with interrupts_deferred():  # numpy's and moderngl's C code import Python modules (interrupts.py)
        from .context import create_context
        from .frame_outputs import frame_reads
        from .renderer import Renderer, format_stats

    try:
        kinds = _render_kinds(args)
        outputs = resolve_outputs([str(s) for s in args.scenes], args.output)
    except UsageError as exc:
        print(f"glrender render: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    reads = frame_reads(kinds) + (("depth",) if args.depth else ())
    worst = EXIT_OK
    context = None
    try:
        for scene_path, out in zip(args.scenes, outputs):
            report = sys.stderr if out == STDOUT else sys.stdout
            try:
                scene = _load(scene_path, args)
            except SceneError as exc:
                print("\n".join(exc.problems), file=sys.stderr)
                worst = max(worst, EXIT_BAD_INPUT)
                continue
            if context is None:
                context = create_context(args.backend)
            try:
                options = RenderOptions(shading=args.shading, gbuffer=args.gbuffer, direct_ldr=args.direct_ldr)
                timing = args.stats or args.stats_json
                with Renderer(
                    scene, context=context, timing=timing, options=options, max_memory=args.max_memory
                ) as renderer:
                    for _ in range(args.frames):
                        frame = renderer.render(read=reads)
                    _write_frame(frame, renderer, renderer.view(), out, kinds, args)
            except SceneError as exc:  # beyond the driver's limits or the budget, or an unreadable texture
                prefix = f"{scene_path}: "
                print("\n".join(p if p.startswith(prefix) else prefix + p for p in exc.problems), file=sys.stderr)
                worst = max(worst, EXIT_BAD_INPUT)
                continue
            except GlrenderError:
                raise
            except OSError as exc:
                print(f"{scene_path}: cannot write {exc.filename or out}: {exc.strerror or exc}", file=sys.stderr)
                worst = max(worst, EXIT_BAD_INPUT)
                continue
            except Exception:
                print(f"{scene_path}: internal error while rendering:", file=sys.stderr)
                traceback.print_exc()
                worst = max(worst, EXIT_INTERNAL) if worst != EXIT_BAD_INPUT else worst
                continue
            if not args.quiet:
                print(f"{scene_path} -> {'stdout' if out == STDOUT else out}", file=sys.stderr)
            if args.stats:
                print(format_stats(frame.stats), file=report)
            if args.stats_json:
                print(json.dumps(frame.stats, indent=2, default=str), file=report)
    finally:
        if context is not None:
            context.release()
    return worst


def cmd_validate(args) -> int:
    with interrupts_deferred():  # numpy's C code imports Python modules (interrupts.py)
        from .budget import check_resources
        from .limits import DEFAULT_DRIVER_LIMITS
        from .scene_loader import load_scene

    worst = EXIT_OK
    for path in args.scenes:
        try:
            scene = load_scene(path, allow_outside_paths=args.allow_outside_paths, mesh_headers_only=True)
            problems = check_resources(scene, DEFAULT_DRIVER_LIMITS, args.max_memory)
            if problems:
                raise SceneError(problems)
            print(f"{path}: ok")
        except SceneError as exc:
            print("\n".join(exc.problems), file=sys.stderr)
            worst = EXIT_BAD_INPUT
    return worst


def cmd_plan(args) -> int:
    from .frame_plan import build_plan

    try:
        scene = _load(args.scene, args)
    except SceneError as exc:
        print("\n".join(exc.problems), file=sys.stderr)
        return EXIT_BAD_INPUT
    options = RenderOptions(shading=args.shading, gbuffer=args.gbuffer, direct_ldr=args.direct_ldr)
    plan = build_plan(scene, options=options, hdr_output=False)  # the plan of `render` (rgb output)
    print(json.dumps(plan.to_dict(scene), indent=2) if args.json else plan.describe(scene))
    return EXIT_OK


def cmd_info(args) -> int:
    import moderngl
    import numpy

    from .context import available_backends, create_context
    from .shader_library import shader_root

    context = create_context(args.backend)
    try:
        ctx = context.ctx
        print(f"backend:   {context.backend}")
        print(f"renderer:  {context.renderer}")
        print(f"version:   {context.version}")
        print(f"vendor:    {ctx.info['GL_VENDOR']}")
        print(f"max samples: {ctx.info.get('GL_MAX_SAMPLES', '?')}")
        print(f"threads:   LP_NUM_THREADS={os.environ.get('LP_NUM_THREADS', '(default)')}")
    finally:
        context.release()
    print(f"available: {', '.join(available_backends())}")
    print(f"shaders:   {shader_root()}")
    # moderngl-stubs 5.13 do not declare __version__ (moderngl/__init__.py sets it).
    print(f"moderngl {moderngl.__version__}, numpy {numpy.__version__}")  # type: ignore[attr-defined]
    return EXIT_OK


def cmd_batch(args) -> int:
    from .batch import DEFAULT_THREADS_PER_WORKER, default_workers, run_from_cli

    if args.workers is None:
        args.workers = default_workers()
    if args.threads is None and "LP_NUM_THREADS" not in os.environ:
        args.threads = DEFAULT_THREADS_PER_WORKER
    return run_from_cli(args)


def cmd_bench(args) -> int:
    from .bench.run import run_from_cli

    return run_from_cli(args)


COMMANDS = {
    "render": cmd_render,
    "batch": cmd_batch,
    "validate": cmd_validate,
    "plan": cmd_plan,
    "info": cmd_info,
    "bench": cmd_bench,
}


def _run_command(args) -> int:
    try:
        return COMMANDS[args.command](args)
    except SceneError as exc:
        print("\n".join(exc.problems), file=sys.stderr)
        return EXIT_BAD_INPUT
    except ContextError as exc:
        print(f"glrender: {exc}", file=sys.stderr)
        return EXIT_INTERNAL
    except BrokenPipeError:  # output piped into e.g. `head`: not an error
        # Left open on purpose: it is stdout for the rest of the process, so the interpreter's
        # final flush does not raise again (the SIGPIPE recipe of the Python docs).
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115
        return EXIT_OK


def main(argv=None) -> int:
    """The command line; `argv` None (the program: the console script, ``python -m``) ends the
    process itself once done (interrupts.exit_program), so its exit code is the one returned."""
    if argv is None:
        exit_quietly_on_signals()  # until the command's clean-up can run
    args = build_parser().parse_args(argv)
    try:
        with sigterm_as_interrupt(), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # numpy's overflow warnings: results are checked
            code = _run_command(args)
            if argv is None:
                exit_program(code)
            return code
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: files were cleaned up on the way out
        print("glrender: interrupted", file=sys.stderr)
        if argv is None:
            exit_program(exit_code(exc))
        return exit_code(exc)


if __name__ == "__main__":
    sys.exit(main())
