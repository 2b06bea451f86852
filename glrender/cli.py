"""Command line: `glrender render | validate | plan | info | bench`.

Exit codes: 0 success, 1 internal error (including no GL context),
2 bad input (a scene that breaks the format, bad arguments).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import traceback
import warnings
from pathlib import Path

from .errors import ContextError, GlrenderError, SceneError
from .options import SHADING_PATHS, RenderOptions

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT = 0, 1, 2


def _size(text: str):
    try:
        w, h = (int(v) for v in text.lower().split("x"))
        if w < 1 or h < 1:
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, e.g. 640x480, got {text!r}") from None
    return w, h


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
        "stencil; deferred: a G-buffer and a screen pass per light; auto (default): the plan's choice",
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="glrender", description=__doc__.split("\n")[0])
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
        type=Path,
        help="output PNG (one scene) or folder (several scenes); default: next to each scene, same name with .png",
    )
    render.add_argument("--hdr", action="store_true", help="also write the linear HDR image as .npy")
    render.add_argument("--depth", action="store_true", help="also write the depth buffer as .npy")
    render.add_argument(
        "--stats",
        action="store_true",
        help="print the frame statistics (per-pass times: each pass is finished before the next)",
    )
    render.add_argument("--stats-json", action="store_true", help="print the frame statistics as JSON")
    render.add_argument("--frames", type=int, default=1, help="render N frames (timing); the last is saved")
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


def atomic_write(path: Path, write):
    """Write through a temporary file in the same folder, then rename: never half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a normal file is 0666 - umask
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _output_for(scene_path: Path, args) -> Path:
    if args.output is None:
        return scene_path.with_suffix(".png")
    if len(args.scenes) == 1 and args.output.suffix.lower() == ".png":
        return args.output
    return args.output / (scene_path.stem + ".png")


def cmd_render(args) -> int:
    import numpy as np
    from PIL import Image

    from .context import create_context
    from .renderer import Renderer, format_stats

    def png_writer(pixels):
        return lambda tmp: Image.fromarray(pixels).save(tmp, format="PNG")

    def npy_writer(array):
        def write(tmp):
            with open(tmp, "wb") as fh:
                np.save(fh, array)

        return write

    worst = EXIT_OK
    context = None
    try:
        for scene_path in args.scenes:
            try:
                scene = _load(scene_path, args)
            except SceneError as exc:
                print("\n".join(exc.problems), file=sys.stderr)
                worst = max(worst, EXIT_BAD_INPUT)
                continue
            if context is None:
                context = create_context(args.backend)
            out = _output_for(scene_path, args)
            try:
                options = RenderOptions(shading=args.shading)
                with Renderer(
                    scene,
                    context=context,
                    timing=args.stats or args.stats_json,
                    options=options,
                    max_memory=args.max_memory,
                ) as renderer:
                    for _ in range(max(args.frames, 1)):
                        frame = renderer.render()
                atomic_write(out, png_writer(frame.srgb))
                if args.hdr:
                    atomic_write(out.with_suffix(".hdr.npy"), npy_writer(frame.hdr))
                if args.depth:
                    atomic_write(out.with_suffix(".depth.npy"), npy_writer(frame.depth))
            except SceneError as exc:  # beyond the driver's limits or the budget, or an unreadable texture
                prefix = f"{scene_path}: "
                print("\n".join(p if p.startswith(prefix) else prefix + p for p in exc.problems), file=sys.stderr)
                worst = max(worst, EXIT_BAD_INPUT)
                continue
            except GlrenderError:
                raise
            except Exception:
                print(f"{scene_path}: internal error while rendering:", file=sys.stderr)
                traceback.print_exc()
                worst = max(worst, EXIT_INTERNAL) if worst != EXIT_BAD_INPUT else worst
                continue
            print(f"{scene_path} -> {out}")
            if args.stats:
                print(format_stats(frame.stats))
            if args.stats_json:
                print(json.dumps(frame.stats, indent=2, default=str))
    finally:
        if context is not None:
            context.release()
    return worst


def cmd_validate(args) -> int:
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
    plan = build_plan(scene, options=RenderOptions(shading=args.shading))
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


def cmd_bench(args) -> int:
    from .bench.run import run_from_cli

    return run_from_cli(args)


COMMANDS = {"render": cmd_render, "validate": cmd_validate, "plan": cmd_plan, "info": cmd_info, "bench": cmd_bench}


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # numpy's overflow warnings: results are checked
            return COMMANDS[args.command](args)
    except SceneError as exc:
        print("\n".join(exc.problems), file=sys.stderr)
        return EXIT_BAD_INPUT
    except ContextError as exc:
        print(f"glrender: {exc}", file=sys.stderr)
        return EXIT_INTERNAL
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # output piped into e.g. `head`: not an error
        # Left open on purpose: it is stdout for the rest of the process, so the interpreter's
        # final flush does not raise again (the SIGPIPE recipe of the Python docs).
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
