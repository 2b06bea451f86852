"""The peer study: glrender beside VTK 9.7 and Panda3D 1.10 on the peer scene, interleaved.

    bash bench/peers/setup.sh                       # once: both peers' venvs (+ Xvfb)
    .venv/bin/python bench/peers/run.py             # 20 frames x 3 blocks per side and configuration

For each configuration (scene.CONFIGS) the study runs K rounds; a round is one block per
side (glrender, VTK, Panda3D), their order rotated from round to round (round r starts with
side r mod 3) so that machine load and any drift hit all sides alike. A block is W untimed
warm-up frames then N timed frames, each frame drawn and its image read back to the CPU.
glrender runs in this process (scene_loader.load_scene(path, data=...), Renderer(scene),
renderer.render(read=("srgb",))); each peer block is a fresh process started with that
peer's own venv python (VTK on EGL; Panda3D on GLX under one Xvfb server that this script
starts and stops). Ratios are glrender FPS / peer FPS from the medians of all timed frames
(K x N per side); the range after each ratio is the lowest and highest per-round ratio.

Writes bench/peers/results.json, bench/peers/REPORT.md and bench/peers/images/<config>.png
(glrender | VTK | Panda3D, downscaled), and prints the table. Raw outputs (the export, the
full-size PNGs, peer logs) go to bench/peers/out/ (ignored by git).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import select
import shutil
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402
import scene as peer_scene  # noqa: E402
from peer_common import summarize  # noqa: E402

SIDES = ("glrender", "vtk", "panda3d")
PEERS = {
    "vtk": {"title": "VTK", "python": HERE / ".venv-vtk" / "bin" / "python", "script": HERE / "vtk_peer.py"},
    "panda3d": {
        "title": "Panda3D",
        "python": HERE / ".venv-panda3d" / "bin" / "python",
        "script": HERE / "panda3d_peer.py",
    },
}
OUT = HERE / "out"


# -- helpers -----------------------------------------------------------------------------
def loadavg() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def cpu_sample() -> tuple:
    """(wall s, machine jiffies total, machine jiffies idle, this process's + its reaped children's CPU s)."""
    try:
        fields = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
        total, idle = sum(fields[:8]), fields[3] + fields[4]
    except (OSError, ValueError, IndexError):
        total = idle = 0
    t = os.times()
    return time.monotonic(), total, idle, t.user + t.system + t.children_user + t.children_system


def cpu_delta(a: tuple, b: tuple) -> dict:
    """Cores busy over a block: the whole machine, this study (this process and the peer it ran),
    and everything else (other users of the machine)."""
    wall, total, idle = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    if wall <= 0 or total <= 0:
        return {}
    ncpu = os.cpu_count() or 1
    busy = (total - idle) / total * ncpu
    own = (b[3] - a[3]) / wall
    return {
        "machine_cores": round(busy, 2),
        "study_cores": round(own, 2),
        "other_cores": round(max(0.0, busy - own), 2),
    }


def git(*args) -> str | None:
    try:
        p = subprocess.run(["git", *args], cwd=REPO, capture_output=True, text=True, timeout=20, check=False)
        return p.stdout.strip() if p.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def glrender_source(rev: str | None) -> dict:
    """Where glrender is imported from, put first on sys.path: this work tree as it is (default),
    or, with --glrender-rev, that commit's glrender/ and shaders/ extracted read-only from git
    (`git archive`: neither the index nor the work tree is touched) into out/glrender-<commit>/."""
    if rev is None:
        changed = git("status", "--porcelain", "--untracked-files=all", "--", "glrender", "shaders") or ""
        src = {
            "tree": "work tree",
            "path": str(REPO),
            "commit": git("rev-parse", "HEAD"),
            "changed_files": [ln.split(maxsplit=1)[-1] for ln in changed.splitlines()],
        }
    else:
        commit = git("rev-parse", "--verify", f"{rev}^{{commit}}")
        if commit is None:
            raise SystemExit(f"--glrender-rev {rev!r}: not a commit")
        dest = OUT / f"glrender-{commit[:12]}"
        if not (dest / "glrender" / "__init__.py").exists():
            dest.mkdir(parents=True, exist_ok=True)
            archive = subprocess.run(
                ["git", "archive", commit, "glrender", "shaders"], cwd=REPO, capture_output=True, check=True, timeout=60
            ).stdout
            subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True, timeout=60)
        src = {"tree": f"git archive {rev}", "path": str(dest), "commit": commit, "changed_files": []}
    sys.path.insert(0, src["path"])
    import glrender

    src["imported_from"] = str(Path(glrender.__file__).resolve().parent)
    if not src["imported_from"].startswith(src["path"]):
        raise SystemExit(f"glrender was imported from {src['imported_from']}, not {src['path']}")
    return src


class Xvfb:
    """One X server for every Panda3D block (Panda3D's pip build renders through GLX only)."""

    def __init__(self):
        self.proc = None
        self.display = None
        self.error = None
        self._fd = None

    def start(self) -> str | None:
        exe = shutil.which("Xvfb")
        if exe is None:
            self.error = "Xvfb not found (bash bench/peers/setup.sh installs it)"
            return None
        r, w = os.pipe()
        try:
            self.proc = subprocess.Popen(
                [exe, "-displayfd", str(w), "-screen", "0", "1280x1024x24", "-nolisten", "tcp", "-noreset"],
                pass_fds=(w,),
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        finally:
            os.close(w)
        # Xvfb writes "N\n" once it accepts connections (in more than one write); the pipe
        # stays open while it runs, since a write to a closed pipe makes Xvfb exit.
        self._fd = r
        buf, deadline = b"", time.monotonic() + 20
        while not buf.endswith(b"\n") and time.monotonic() < deadline:
            ready, _, _ = select.select([r], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                break
            chunk = os.read(r, 64)
            if not chunk:
                break
            buf += chunk
        text = buf.decode().strip()
        if not text or self.proc.poll() is not None:
            self.error = "Xvfb did not report a display within 20 s"
            self.stop()
            return None
        self.display = f":{text}"
        return self.display

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        self.proc = None
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


# -- the glrender side ---------------------------------------------------------------------
class GlrenderSide:
    """glrender draws every shadow map every frame, as the peers are timed (VTK re-baked);
    with a shadow-mapped light a second renderer also times the maps kept across frames
    (RenderOptions.shadow_map_cache, glrender's default), as VTK's "maps baked once"."""

    def __init__(self, cfg_id: str):
        from glrender.options import RenderOptions
        from glrender.renderer import Renderer
        from glrender.scene_loader import load_scene

        t0 = time.perf_counter()
        self.scene = load_scene(peer_scene.SCENE_PATH, data=peer_scene.scene_data(cfg_id))
        can_keep = hasattr(RenderOptions(), "shadow_map_cache")  # not in a --glrender-rev before it
        self.renderer = Renderer(self.scene, options=RenderOptions(shadow_map_cache=False) if can_keep else None)
        self.last = self.renderer.render(read=("srgb",))
        self.setup_s = time.perf_counter() - t0
        self.kept = None
        if can_keep and any(light.shadows == "map" for light in self.scene.lights):
            self.kept = Renderer(self.scene, context=self.renderer.gl)

    @staticmethod
    def timed(render, warmup: int, frames: int) -> tuple:
        for _ in range(warmup):
            last = render(read=("srgb",))
        samples = []
        for _ in range(frames):
            t0 = time.perf_counter()
            last = render(read=("srgb",))
            samples.append((time.perf_counter() - t0) * 1e3)
        return samples, last

    def block(self, warmup: int, frames: int) -> dict:
        samples, self.last = self.timed(self.renderer.render, warmup, frames)
        rec = {"supported": True, **summarize(samples)}
        if self.kept is not None:
            kept, _ = self.timed(self.kept.render, 1, frames)
            rec["cached_maps"] = {k: v for k, v in summarize(kept).items() if k != "samples_ms"}
        return rec

    def describe(self) -> dict:
        stats = self.last.stats
        shadows = {lt.name: lt.shadows for lt in self.scene.lights}
        keep = ("shadows", "shadow_map", "shadow_map_size", "shadow_map_views", "pass")
        lights = {n: {k: v for k, v in d.items() if k in keep} for n, d in stats.get("lights", {}).items()}
        return {
            "passes_run": stats.get("passes_run"),
            "passes": stats.get("passes"),
            "light_shadows": shadows,
            "lights": lights,
        }

    def save_png(self, path: Path):
        from PIL import Image

        path.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(self.last.srgb).save(path)

    def close(self):
        if self.kept is not None:
            self.kept.close()
        self.renderer.close()


# -- a peer block ------------------------------------------------------------------------
def peer_block(peer: str, cfg_id: str, args, export_dir: Path, png_dir: Path | None, display: str | None) -> dict:
    info = PEERS[peer]
    if not info["python"].exists():
        return {
            "supported": False,
            "unavailable": True,
            "reason": f"{info['python']} missing: run `bash bench/peers/setup.sh`",
        }
    cmd = [
        str(info["python"]),
        str(info["script"]),
        str(export_dir),
        "--configs",
        cfg_id,
        "--frames",
        str(args.frames),
        "--warmup",
        str(args.warmup),
    ]
    if png_dir is not None:
        cmd += ["--png-dir", str(png_dir)]
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    if peer == "vtk":
        env["VTK_DEFAULT_OPENGL_WINDOW"] = "vtkEGLRenderWindow"
        env.pop("DISPLAY", None)
    else:
        if display is None:
            return {"supported": False, "unavailable": True, "reason": "no X server for Panda3D (Xvfb failed)"}
        env["DISPLAY"] = display
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=args.peer_timeout, env=env, check=False)
    except subprocess.TimeoutExpired:
        return {"supported": False, "reason": f"{peer} process ran past {args.peer_timeout} s"}
    log = OUT / "logs" / f"{peer}_{cfg_id}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    log.write_text(f"$ {' '.join(cmd)}\n--- exit {p.returncode}\n--- stderr\n{p.stderr}\n--- stdout\n{p.stdout}")
    try:
        result = json.loads(p.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        tail = " | ".join((p.stderr or p.stdout).strip().splitlines()[-3:])
        return {"supported": False, "reason": f"{peer} exited {p.returncode} without a result: {tail}"}
    rec = dict(result["configs"][cfg_id])
    rec["_peer"] = {k: v for k, v in result.items() if k != "configs"}
    return rec


# -- pooling and the report -----------------------------------------------------------------
QUIET_CORES = 0.25  # a block is "quiet" when other work kept less than this many cores busy
MATCH_CORES = 0.3  # two blocks saw the same machine when their other work differs by less than this


def pooled(blocks: list[dict]) -> dict:
    ok = [b for b in blocks if b.get("supported")]
    if not ok or len(ok) != len(blocks):
        bad = next((b for b in blocks if not b.get("supported")), {})
        return {"supported": False, "reason": bad.get("reason", "no block ran")}
    samples = [s for b in ok for s in b["samples_ms"]]
    out = {"supported": True, **{k: v for k, v in summarize(samples).items() if k != "samples_ms"}}
    out["block_medians_ms"] = [round(b["ms_median"], 3) for b in ok]
    out["block_other_cores"] = [b.get("other_cores") for b in ok]
    quiet = [s for b in ok if (b.get("other_cores") or 0.0) < QUIET_CORES for s in b["samples_ms"]]
    if quiet:
        q = summarize(quiet)
        out["quiet"] = {k: v for k, v in q.items() if k != "samples_ms"}
        out["quiet"]["blocks"] = sum(1 for b in ok if (b.get("other_cores") or 0.0) < QUIET_CORES)
    cached = [b["cached_maps"]["ms_median"] for b in ok if b.get("cached_maps")]
    if cached:
        out["cached_maps_ms_median"] = float(np.median(cached))
    return out


def ratios(gl: dict, peer: dict) -> dict | None:
    """glrender FPS / peer FPS from the rounds whose two blocks saw the same machine.

    Each round's ratio is the peer's block median over glrender's (blocks seconds apart). Other
    sessions on this machine come and go, taking about one of its two cores for a while, which
    makes every renderer about 1.7x slower; a round whose glrender and peer blocks saw different
    amounts of that other work (by MATCH_CORES or more) is left out of the ratio, unless no round
    is matched. The pooled-median and fastest-block ratios are kept for reference."""
    if not (gl.get("supported") and peer.get("supported")):
        return None
    rounds = []
    for g, p, og, op in zip(
        gl["block_medians_ms"], peer["block_medians_ms"], gl["block_other_cores"], peer["block_other_cores"]
    ):
        matched = og is not None and op is not None and abs(og - op) < MATCH_CORES
        rounds.append({"ratio": round(p / g, 4), "matched": matched, "other_cores": [og, op]})
    use = [r["ratio"] for r in rounds if r["matched"]] or [r["ratio"] for r in rounds]
    return {
        "ratio": float(np.median(use)),
        "round_min": min(use),
        "round_max": max(use),
        "rounds_used": len(use),
        "rounds_matched": sum(r["matched"] for r in rounds),
        "rounds": rounds,
        "pooled": peer["ms_median"] / gl["ms_median"],
        "fastest_blocks": min(peer["block_medians_ms"]) / min(gl["block_medians_ms"]),
    }


def fmt_ms(s: dict) -> str:
    if not s.get("supported"):
        return "-"
    q = s.get("quiet")
    if q:
        return f"{q['ms_median']:.1f} [{q['ms_p10']:.1f}–{q['ms_p90']:.1f}]"
    return f"{s['ms_median']:.1f} [{s['ms_p10']:.1f}–{s['ms_p90']:.1f}]\\*"


def fmt_ratio(r: dict | None) -> str:
    if r is None:
        return "-"
    n = len(r["rounds"])
    used = f"{r['rounds_matched']}/{n}" if r["rounds_matched"] else f"0/{n}, all used"
    return f"**{r['ratio']:.2f}** ({r['round_min']:.2f}–{r['round_max']:.2f}; {used})"


def build_report(res: dict) -> str:
    m = res["meta"]
    vtk, panda = m["peers"].get("vtk", {}), m["peers"].get("panda3d", {})
    src = m.get("glrender_source", {})
    dirty = ""
    if m["dirty"]:
        files = ", ".join(src.get("changed_files", [])[:12])
        dirty = f" plus uncommitted changes in the work tree ({files})"
    elif src.get("tree", "").startswith("git archive"):
        dirty = f" ({src['tree']}: exactly that commit)"
    lines = [
        "# glrender beside VTK and Panda3D: the peer study",
        "",
        f"Run {m['started']} on {m['machine']['cpu_model']} ({m['machine']['cpu_count']} cores), "
        f"{m['gl']['glrender']}; glrender commit `{m['commit']}`{dirty}.",
        f"Peers: VTK {vtk.get('version', '?')} ({vtk.get('window_class', '?')}, {vtk.get('gl_version', '?')}), "
        f"Panda3D {panda.get('version', '?')} ({panda.get('pipe', '?')} under Xvfb, {panda.get('gl_version', '?')}).",
        "",
        f"Scene: {m['triangles']:,} triangles in {m['meshes']} meshes (a ground plane, 4 spheres, a torus, 5 boxes), "
        f"{m['size'][0]}x{m['size'][1]}, 1x MSAA, every frame read back to the CPU. "
        f"{m['blocks']} rounds x {m['frames']} timed frames per side and configuration "
        f"(+{m['warmup']} warm-up frames per block), sides interleaved and rotated each round. "
        f"Command: `{m['command']}`; wall time {m['wall_s']:.0f} s.",
        "",
        "## glrender FPS / peer FPS (higher is better for glrender)",
        "",
        "Each round runs one block per side, seconds apart; a round's ratio is the peer's block median frame "
        "time over glrender's. Other sessions share this machine and now and then keep one of its two cores "
        "busy, which slows every renderer about 1.7x; a round counts only when its glrender and peer blocks "
        f"saw the same other work (within {MATCH_CORES} cores, measured from /proc/stat). The table gives the "
        "median of those rounds' ratios, in brackets the lowest and highest of them and how many rounds "
        "matched. (results.json also has every round, the ratio of the pooled medians and of the fastest blocks.)",
        "",
        "| configuration | glrender / VTK 9.7 | glrender / Panda3D 1.10 |",
        "|---|---|---|",
    ]
    for c in res["configs"]:
        lines.append(f"| {c['label']} | {fmt_ratio(c['ratio'].get('vtk'))} | {fmt_ratio(c['ratio'].get('panda3d'))} |")
    lines += [
        "",
        "## Frame times, ms: median [p10–p90]",
        "",
        f"Over the quiet blocks (other work below {QUIET_CORES} cores); \\* marks a side that had no quiet block, "
        "where all its blocks are pooled. glrender and VTK draw every map every frame, as Panda3D does; the 'kept' "
        "columns: glrender's default (RenderOptions.shadow_map_cache) and VTK's static-scene default, maps drawn "
        "once and reused while nothing moves (medians of the block medians).",
        "",
        "| configuration | glrender | VTK | Panda3D | glrender, maps kept | VTK, maps baked once | image |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in res["configs"]:
        v = c["sides"].get("vtk", {})
        cached = f"{v['cached_maps_ms_median']:.1f}" if v.get("cached_maps_ms_median") else "-"
        g = c["sides"]["glrender"]
        kept = f"{g['cached_maps_ms_median']:.1f}" if g.get("cached_maps_ms_median") else "-"
        img = f"[{c['id']}](images/{c['id']}.png)" if c.get("image") else "-"
        gl, pa = fmt_ms(c["sides"]["glrender"]), fmt_ms(c["sides"].get("panda3d", {}))
        lines.append(f"| {c['label']} | {gl} | {fmt_ms(v)} | {pa} | {kept} | {cached} | {img} |")
    notes = []
    for c in res["configs"]:
        for side in ("vtk", "panda3d"):
            s = c["sides"].get(side, {})
            if not s.get("supported") and s.get("reason"):
                notes.append(f"- {c['label']}, {PEERS[side]['title']}: not drawn: {s['reason']}")
    if notes:
        lines += ["", "Not drawn:", "", *sorted(set(notes))]
    lines += [
        "",
        "glrender shadow methods per configuration: "
        + "; ".join(
            f"{c['id']}: {', '.join(sorted(set(c['glrender']['light_shadows'].values())))}" for c in res["configs"]
        )
        + ". The peers always use shadow maps (Panda3D: a depth cube map per point light; VTK: none for point lights).",
        "",
        "## Images",
        "",
        "Each image is glrender | VTK | Panda3D (the last frame of the first round, 320x240). VTK's image is "
        "linear (no sRGB encoding on its EGL offscreen window), so it looks darker; glrender and Panda3D encode sRGB.",
        "",
    ]
    for c in res["configs"]:
        if c.get("image"):
            lines.append(f"- {c['label']}: [images/{c['id']}.png](images/{c['id']}.png)")
    lines += [
        "",
        "## Machine load per block",
        "",
        "The 1-minute load average (os.getloadavg) before → after each block, then the cores that other work "
        "kept busy during the block (machine CPU time from /proc/stat less this study's own, in cores of "
        f"{m['machine']['cpu_count']}). Other sessions share this machine; their work is what makes a "
        "block slow.",
        "",
        "<details><summary>per round</summary>",
        "",
        "| configuration | round | order | glrender | VTK | Panda3D |",
        "|---|---|---|---|---|---|",
    ]
    for c in res["configs"]:
        for r, rnd in enumerate(c["rounds"]):
            cells = []
            for side in SIDES:
                la = rnd["load"].get(side)
                if not la:
                    cells.append("-")
                    continue
                other = f", {la['other_cores']:.2f}" if "other_cores" in la else ""
                cells.append(f"{la['before'][0]:.2f} → {la['after'][0]:.2f}{other}")
            lines.append(f"| {c['id']} | {r + 1} | {' '.join(rnd['order'])} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "</details>",
        "",
        "See README.md for what is measured and the caveats; results.json has every frame time.",
        "",
    ]
    return "\n".join(lines)


def contact_sheet(cfg_id: str, raw: Path, dest: Path) -> bool:
    from PIL import Image, ImageDraw

    tiles = []
    for side in SIDES:
        p = raw / f"{side}_{cfg_id}.png"
        if p.exists():
            im = Image.open(p).convert("RGB").resize((320, 240), Image.LANCZOS)
        else:
            im = Image.new("RGB", (320, 240), (40, 40, 40))
            ImageDraw.Draw(im).text((110, 112), "not drawn", fill=(200, 200, 200))
        ImageDraw.Draw(im).text(
            (6, 4), {"glrender": "glrender", "vtk": "VTK", "panda3d": "Panda3D"}[side], fill=(255, 255, 0)
        )
        tiles.append(im)
    sheet = Image.new("RGB", (960, 240))
    for k, im in enumerate(tiles):
        sheet.paste(im, (320 * k, 0))
    dest.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(dest, optimize=True)
    return True


# -- main ------------------------------------------------------------------------------------
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=20, help="timed frames per block (default 20)")
    ap.add_argument("--blocks", type=int, default=3, help="rounds of blocks per configuration (default 3)")
    ap.add_argument("--warmup", type=int, default=5, help="untimed frames at the start of each block (default 5)")
    ap.add_argument(
        "--configs", default="all", help=f"comma-separated ids or 'all' ({', '.join(peer_scene.CONFIG_IDS)})"
    )
    ap.add_argument("--peers", default="vtk,panda3d", help="which peers to run (default vtk,panda3d)")
    ap.add_argument("--peer-timeout", type=int, default=600, help="seconds one peer block may take")
    ap.add_argument("--out", type=Path, default=HERE, help="where results.json, REPORT.md and images/ go")
    ap.add_argument(
        "--glrender-rev",
        default=None,
        help="measure glrender as of this commit (extracted with git archive) instead of the work tree",
    )
    args = ap.parse_args(argv)
    peers = [p for p in args.peers.split(",") if p]
    for p in peers:
        if p not in PEERS:
            ap.error(f"unknown peer {p!r} (known: {', '.join(PEERS)})")
    cfg_ids = peer_scene.CONFIG_IDS if args.configs == "all" else args.configs.split(",")
    for c in cfg_ids:
        peer_scene.config(c)

    source = glrender_source(args.glrender_rev)
    started = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
    t_start = time.perf_counter()
    export_dir = OUT / "export"
    raw = OUT / "png"
    meta_export = peer_scene.export(export_dir)
    xvfb = Xvfb()
    display = xvfb.start() if "panda3d" in peers else None
    sides = ["glrender", *peers]
    configs_out, peer_meta, gl_info = [], {}, {}
    try:
        for cfg_id in cfg_ids:
            cfg = peer_scene.config(cfg_id)
            print(f"[{cfg_id}] {cfg['label']}", file=sys.stderr, flush=True)
            gl = GlrenderSide(cfg_id)
            if not gl_info:
                gl_info["renderer"] = gl.renderer.renderer_string
                try:
                    from glrender.bench.machine import machine_info

                    gl_info["machine"] = machine_info(gl.renderer.gl)
                except Exception as exc:  # informational only
                    gl_info["machine"] = {"error": str(exc)}
            blocks = {s: [] for s in sides}
            rounds = []
            for r in range(args.blocks):
                order = sides[r % len(sides) :] + sides[: r % len(sides)]
                rnd = {"order": order, "load": {}}
                for side in order:
                    before, cpu0 = loadavg(), cpu_sample()
                    t0 = time.perf_counter()
                    if side == "glrender":
                        rec = gl.block(args.warmup, args.frames)
                        if r == 0:
                            gl.save_png(raw / f"glrender_{cfg_id}.png")
                    else:
                        if side == "panda3d" and not xvfb.alive():
                            display = xvfb.start()
                        rec = peer_block(side, cfg_id, args, export_dir, raw if r == 0 else None, display)
                        if "_peer" in rec:
                            peer_meta.setdefault(side, rec["_peer"])
                    rec["block_s"] = round(time.perf_counter() - t0, 2)
                    rnd["load"][side] = {"before": before, "after": loadavg(), **cpu_delta(cpu0, cpu_sample())}
                    rec["other_cores"] = rnd["load"][side].get("other_cores")
                    blocks[side].append(rec)
                    status = f"{rec['ms_median']:.1f} ms" if rec.get("supported") else "not drawn"
                    other = rnd["load"][side].get("other_cores", float("nan"))
                    print(
                        f"  round {r + 1} {side:9s} {status}  load {before[0]:.2f}  other work {other:.2f} cores",
                        file=sys.stderr,
                        flush=True,
                    )
                rounds.append(rnd)
            entry = {
                "id": cfg_id,
                "label": cfg["label"],
                "lights": cfg["lights"],
                "peer_shadow": cfg["peer_shadow"],
                "glrender": gl.describe(),
                "setup_s": {"glrender": round(gl.setup_s, 3)},
                "sides": {s: pooled(blocks[s]) for s in sides},
                "blocks": {s: [{k: v for k, v in b.items() if k != "_peer"} for b in blocks[s]] for s in sides},
                "rounds": rounds,
            }
            for s in peers:
                if blocks[s] and blocks[s][0].get("setup_s") is not None:
                    entry["setup_s"][s] = round(blocks[s][0]["setup_s"], 3)
            entry["ratio"] = {p: ratios(entry["sides"]["glrender"], entry["sides"][p]) for p in peers}
            gl.close()
            entry["image"] = contact_sheet(cfg_id, raw, args.out / "images" / f"{cfg_id}.png")
            configs_out.append(entry)
    finally:
        xvfb.stop()

    machine = gl_info.get("machine", {})
    res = {
        "meta": {
            "started": started,
            "wall_s": time.perf_counter() - t_start,
            "command": " ".join(["python", "bench/peers/run.py", *(argv if argv is not None else sys.argv[1:])]),
            "commit": source["commit"],
            "dirty": bool(source["changed_files"]),
            "glrender_source": source,
            "frames": args.frames,
            "blocks": args.blocks,
            "warmup": args.warmup,
            "size": meta_export["size"],
            "triangles": meta_export["triangles"],
            "meshes": len(meta_export["meshes"]),
            "machine": {
                "cpu_model": machine.get("cpu_model", platform.processor()),
                "cpu_count": os.cpu_count(),
                "platform": platform.platform(),
                "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS"),
            },
            "gl": {"glrender": gl_info.get("renderer"), **{p: peer_meta.get(p, {}).get("gl_renderer") for p in peers}},
            "peers": peer_meta,
            "xvfb": {"display": display, "error": xvfb.error},
        },
        "configs": configs_out,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps(res, indent=1) + "\n")
    report = build_report(res)
    (args.out / "REPORT.md").write_text(report)
    start = report.index("| configuration | glrender / VTK")
    print(report[start : report.index("\n\n", start)])
    print(f"\nwrote {args.out / 'results.json'}, {args.out / 'REPORT.md'} ({res['meta']['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
