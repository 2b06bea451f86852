"""Panda3D side of the peer study: the exported peer scene drawn by Panda3D 1.10 offscreen.

Panda3D's pip wheel renders through GLX only, so it needs an X server:

    xvfb-run -a bench/peers/.venv-panda3d/bin/python bench/peers/panda3d_peer.py EXPORT_DIR \
        [--configs ID,...] [--frames N]

One GeomNode (interleaved position + normal, uint32 triangles) per exported mesh, a
Material per mesh, the shader generator (render.setShaderAuto(): per-pixel Blinn-Phong),
an AmbientLight, and DirectionalLight / Spotlight / PointLight with setShadowCaster(True,
1024, 1024) where the configuration shadows a light (2D depth maps; a point light renders
a depth cube map, six faces). The scene is Y-up; Panda3D is Z-up, so every point (x, y, z)
becomes (x, -z, y). Each frame is graphicsEngine.renderFrame() with the window's colour
copied to RAM (RTMCopyRam: a glReadPixels every frame) and into a numpy array, as glrender's
frames read the sRGB image back. Prints one JSON object (peer_common.emit).
"""

from __future__ import annotations

import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402
import peer_common as pc  # noqa: E402


def to_panda(v) -> tuple:
    """Y-up right-handed (x, y, z) -> Panda3D's Z-up right-handed (x, -z, y)."""
    x, y, z = (float(c) for c in v)
    return (x, -z, y)


def _geom_node(core, name, pos, nrm, idx):
    fmt = core.GeomVertexFormat.getV3n3()
    vdata = core.GeomVertexData(name, fmt, core.Geom.UHStatic)
    vdata.uncleanSetNumRows(len(pos))
    inter = np.empty((len(pos), 6), dtype=np.float32)
    inter[:, 0], inter[:, 1], inter[:, 2] = pos[:, 0], -pos[:, 2], pos[:, 1]
    inter[:, 3], inter[:, 4], inter[:, 5] = nrm[:, 0], -nrm[:, 2], nrm[:, 1]
    view = memoryview(vdata.modifyArray(0)).cast("B")
    view[:] = inter.tobytes()
    tris = core.GeomTriangles(core.Geom.UHStatic)
    tris.setIndexType(core.GeomEnums.NT_uint32)
    tarr = tris.modifyVertices()
    tarr.uncleanSetNumRows(3 * len(idx))
    memoryview(tarr).cast("B")[:] = np.ascontiguousarray(idx, dtype=np.uint32).tobytes()
    geom = core.Geom(vdata)
    geom.addPrimitive(tris)
    node = core.GeomNode(name)
    node.addGeom(geom)
    return node


class PandaScene:
    def __init__(self, core, base, meta, arrays, cfg):
        self.core, self.base = core, base
        self.root = base.render.attachNewNode(f"scene_{cfg['id']}")
        self.root.setShaderAuto()
        w, h = meta["size"]
        self.size = (w, h)
        amb = core.AmbientLight("ambient")
        amb.setColor(core.LColor(*meta["ambient"], 1))
        self.root.setLight(self.root.attachNewNode(amb))
        for k, m in enumerate(meta["meshes"]):
            np_ = self.root.attachNewNode(
                _geom_node(core, m["name"], arrays[f"pos{k}"], arrays[f"nrm{k}"], arrays[f"idx{k}"])
            )
            mat = core.Material(m["name"])
            mat.setDiffuse(core.LColor(*m["diffuse"], 1))
            mat.setAmbient(core.LColor(*m["diffuse"], 1))  # x ambient light = glrender's ambient x diffuse
            mat.setSpecular(core.LColor(*m["specular"], 1))
            mat.setShininess(m["shininess"])
            np_.setMaterial(mat)
        lo, hi = (np.asarray(b, dtype=np.float64) for b in meta["bounds"])
        center, radius = (lo + hi) / 2.0, float(np.linalg.norm(hi - lo) / 2.0)
        size = meta["shadow_map_size"]
        self.light_nodes = []
        for name in cfg["lights"]:
            spec = meta["lights"][name]
            shadow = name in cfg["peer_shadow"]
            color = core.LColor(*[c * spec["intensity"] for c in spec["color"]], 1)
            if spec["type"] == "directional":
                light = core.DirectionalLight(name)
                d = np.asarray(spec["direction"], dtype=np.float64)
                d /= np.linalg.norm(d)
                lnp = self.root.attachNewNode(light)
                lnp.setPos(*to_panda(center - d * 2.0 * radius))
                lnp.lookAt(core.LPoint3(*to_panda(center)))
                if shadow:
                    light.setShadowCaster(True, size, size)
                    lens = light.getLens()
                    lens.setFilmSize(2.0 * radius, 2.0 * radius)  # the scene's bounding sphere, as glrender fits it
                    lens.setNearFar(radius, 3.0 * radius)
            elif spec["type"] == "spot":
                light = core.Spotlight(name)
                lens = core.PerspectiveLens()
                # Panda3D's cone is hard-edged (pow(cos, exponent) inside): the middle of glrender's soft edge.
                lens.setFov(spec["inner_angle"] + spec["outer_angle"])
                lens.setNearFar(0.5, 4.0 * radius)
                light.setLens(lens)
                light.setExponent(0.0)
                light.setAttenuation(core.LVecBase3(*spec["attenuation"]))
                lnp = self.root.attachNewNode(light)
                p = np.asarray(spec["position"], dtype=np.float64)
                lnp.setPos(*to_panda(p))
                lnp.lookAt(core.LPoint3(*to_panda(p + np.asarray(spec["direction"], dtype=np.float64))))
                if shadow:
                    light.setShadowCaster(True, size, size)
            else:
                light = core.PointLight(name)
                light.setAttenuation(core.LVecBase3(*spec["attenuation"]))
                lnp = self.root.attachNewNode(light)
                lnp.setPos(*to_panda(spec["position"]))
                if shadow:
                    light.setShadowCaster(True, size, size)  # a depth cube map, size x size per face
                    for i in range(6):
                        light.getLens(i).setNearFar(0.1, 4.0 * radius)
            light.setColor(color)
            self.root.setLight(lnp)
            self.light_nodes.append(lnp)
        cam = meta["camera"]
        lens = base.camLens
        vfov = float(cam["fov_y"])
        hfov = math.degrees(2.0 * math.atan(math.tan(math.radians(vfov) / 2.0) * w / h))
        lens.setFov(hfov, vfov)
        lens.setNearFar(cam["near"], cam["far"])
        base.camera.setPos(*to_panda(cam["position"]))
        base.camera.lookAt(core.LPoint3(*to_panda(cam["target"])), core.LVector3(*to_panda(cam["up"])))

    def frame(self):
        self.base.graphicsEngine.renderFrame()
        return np.frombuffer(memoryview(self.base.readback.getRamImage()), dtype=np.uint8).copy()

    def image(self, last) -> np.ndarray:
        w, h = self.size
        tex = self.base.readback
        comps = tex.getNumComponents()
        a = last.reshape(h, w, comps)[::-1]  # bottom row first
        if comps >= 3:
            a = a[..., [2, 1, 0]]  # Panda3D stores BGR(A) in RAM
        return a

    def close(self):
        for lnp in self.light_nodes:
            light = lnp.node()
            if hasattr(light, "setShadowCaster"):
                light.setShadowCaster(False)
        self.root.removeNode()
        self.base.graphicsEngine.renderFrame()


def make_base(meta):
    from panda3d.core import loadPrcFileData

    w, h = meta["size"]
    loadPrcFileData(
        "peer",
        "\n".join(
            [
                "window-type offscreen",
                f"win-size {w} {h}",
                "sync-video false",
                "audio-library-name null",
                "framebuffer-multisample false",
                "multisamples 0",
                "framebuffer-srgb true",  # linear lighting, sRGB-encoded output, as glrender's srgb image
                "textures-power-2 none",
                "notify-level warning",
                "default-directnotify-level warning",
            ]
        ),
    )
    import panda3d.core as core
    from direct.showbase.ShowBase import ShowBase

    # Panda3D's messages into a LineStream, so that GL errors (a shader that did not compile)
    # can be told apart from a frame that was drawn; they are echoed to stderr as well.
    base_notify = core.LineStream()
    core.Notify.ptr().setOstreamPtr(base_notify, False)
    base = ShowBase(windowType="offscreen")
    base.notify_lines = base_notify
    base.disableMouse()
    base.setBackgroundColor(*meta["background"], 1)
    tex = core.Texture("readback")
    base.win.addRenderTexture(tex, core.GraphicsOutput.RTMCopyRam)
    base.readback = tex
    return core, base


def drain(base) -> list[str]:
    """Panda3D's messages since the last call (also echoed to stderr)."""
    lines = []
    while base.notify_lines.isTextAvailable():
        line = base.notify_lines.getLine()
        lines.append(line)
        print(line, file=sys.stderr)
    return lines


def gl_errors(lines: list[str]) -> list[str]:
    return [ln for ln in lines if "glgsg(error)" in ln or "shader(error)" in ln or "Could not load program" in ln]


def main(argv=None) -> int:
    args = pc.parse_args("panda3d", argv)
    meta, arrays = pc.load_export(args.export_dir)
    core, base = make_base(meta)
    import panda3d

    drain(base)
    pipe = base.pipe.getType().getName()
    if pipe != "glxGraphicsPipe":
        # Panda3D falls back to its EGL pipe without an X display; there the shader generator's
        # programs do not load ("The profile is not supported"), so nothing it draws is comparable.
        reason = f"Panda3D opened {pipe}, not glxGraphicsPipe: it needs an X server (run under xvfb-run -a)"
        pc.emit(
            {
                "peer": "panda3d",
                "version": panda3d.__version__,
                "pipe": pipe,
                "error": reason,
                "configs": {
                    c["id"]: {"label": c["label"], "supported": False, "reason": reason}
                    for c in pc.select_configs(meta, args.configs)
                },
            }
        )
        return 0

    gsg = base.win.getGsg()
    out = {
        "peer": "panda3d",
        "version": panda3d.__version__,
        "gl_renderer": gsg.getDriverRenderer(),
        "gl_version": gsg.getDriverVersion(),
        "pipe": base.pipe.getType().getName(),
        "configs": {},
    }
    for cfg in pc.select_configs(meta, args.configs):
        rec = {"label": cfg["label"]}
        out["configs"][cfg["id"]] = rec
        t0 = time.perf_counter()
        try:
            scene = PandaScene(core, base, meta, arrays, cfg)
            scene.frame()
        except Exception as exc:  # a configuration Panda3D cannot draw
            rec.update(supported=False, reason=f"{type(exc).__name__}: {exc}")
            continue
        errors = gl_errors(drain(base))
        if errors:
            rec.update(supported=False, reason="Panda3D GL error: " + " | ".join(errors[:3]))
            scene.close()
            continue
        rec["setup_s"] = time.perf_counter() - t0
        samples, last = pc.time_frames(scene.frame, args.warmup, args.frames)
        errors = gl_errors(drain(base))
        if errors:
            rec.update(supported=False, reason="Panda3D GL error while timing: " + " | ".join(errors[:3]))
            scene.close()
            continue
        rec.update(supported=True, **pc.summarize(samples))
        rec["framebuffer_srgb"] = bool(base.win.getFbProperties().getSrgbColor())
        if args.png_dir is not None:
            path = args.png_dir / f"panda3d_{cfg['id']}.png"
            pc.write_png(path, scene.image(last))
            rec["png"] = str(path)
        scene.close()
    pc.emit(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
