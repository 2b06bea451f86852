"""VTK side of the peer study: the exported peer scene drawn by VTK 9.7 offscreen on EGL.

    VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow \
        bench/peers/.venv-vtk/bin/python bench/peers/vtk_peer.py EXPORT_DIR [--configs ID,...] [--frames N]

One vtkActor (vtkPolyData with point normals, Phong interpolation) per exported mesh,
world-space scene lights (vtkLight: directional = not positional; spot = positional with a
cone angle; point = positional, cone angle 180), the renderer's automatic headlight off.
Shadowed configurations use vtkShadowMapPass (with its vtkShadowMapBakerPass at 1024^2),
which bakes maps only for lights that LightCreatesShadow() accepts: directional and spot
lights; configurations that need point-light shadows are reported unsupported (asked of
VTK, not assumed). The maps are re-baked every frame, as glrender and Panda3D draw theirs
(VTK by itself bakes only after a light or prop changed; that default is timed too, as
"cached_maps"), and the light cameras are pinned to aspect 1 (VTK 9.7 bakes with the
window's aspect but looks up with 1, stretching shadows sideways on a 4:3 window).
Each frame is Render() plus a readback of the RGB pixels (GetPixelData), as glrender's
frames read the sRGB image back. Prints one JSON object (peer_common.emit).
"""

from __future__ import annotations

import os
import sys
import time

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402
import peer_common as pc  # noqa: E402


def _polydata(vtk, nps, pos, nrm, idx):
    pts = vtk.vtkPoints()
    pts.SetData(nps.numpy_to_vtk(np.ascontiguousarray(pos, dtype=np.float32), deep=True))
    normals = nps.numpy_to_vtk(np.ascontiguousarray(nrm, dtype=np.float32), deep=True)
    normals.SetName("Normals")
    offsets = nps.numpy_to_vtkIdTypeArray(np.arange(0, 3 * len(idx) + 1, 3, dtype=np.int64), deep=True)
    conn = nps.numpy_to_vtkIdTypeArray(np.ascontiguousarray(idx, dtype=np.int64).ravel(), deep=True)
    cells = vtk.vtkCellArray()
    cells.SetData(offsets, conn)
    pd = vtk.vtkPolyData()
    pd.SetPoints(pts)
    pd.SetPolys(cells)
    pd.GetPointData().SetNormals(normals)
    return pd


def _light(vtk, spec):
    light = vtk.vtkLight()
    light.SetLightTypeToSceneLight()
    light.SetColor(*spec["color"])
    light.SetIntensity(spec["intensity"])
    if spec["type"] == "directional":
        d = np.asarray(spec["direction"], dtype=np.float64)
        d /= np.linalg.norm(d)
        light.SetPositional(False)
        light.SetPosition(*(-20.0 * d))  # light travels from Position towards FocalPoint
        light.SetFocalPoint(0.0, 0.0, 0.0)
    else:
        p = np.asarray(spec["position"], dtype=np.float64)
        light.SetPositional(True)
        light.SetPosition(*p)
        light.SetAttenuationValues(*spec["attenuation"])
        if spec["type"] == "spot":
            d = np.asarray(spec["direction"], dtype=np.float64)
            light.SetFocalPoint(*(p + d / np.linalg.norm(d)))
            # VTK's cone is hard-edged (pow(cos, exponent) inside): the middle of glrender's soft edge.
            light.SetConeAngle(0.5 * (spec["inner_angle"] + spec["outer_angle"]))
            light.SetExponent(0.0)
        else:
            light.SetFocalPoint(*(p + np.array([0.0, -1.0, 0.0])))
            light.SetConeAngle(180.0)  # not a spot
    return light


class VtkScene:
    def __init__(self, vtk, nps, meta, arrays, cfg, rebake=True):
        self.vtk = vtk
        self.rebake = rebake
        self.shadow_lights = []
        w, h = meta["size"]
        self.size = (w, h)
        self.win = vtk.vtkRenderWindow()
        self.win.SetOffScreenRendering(1)
        self.win.SetSize(w, h)
        self.win.SetMultiSamples(0)
        # No sRGB encoding: SetUseSRGBColorSpace(True) changes nothing on this EGL offscreen
        # window (checked: same pixels), so VTK's image holds linear values and looks darker.
        self.ren = vtk.vtkRenderer()
        self.win.AddRenderer(self.ren)
        self.ren.SetBackground(*meta["background"])
        self.ren.AutomaticLightCreationOff()
        self.ren.RemoveAllLights()
        amb = meta["ambient"]
        for k, m in enumerate(meta["meshes"]):
            mapper = vtk.vtkPolyDataMapper()
            mapper.SetInputData(_polydata(vtk, nps, arrays[f"pos{k}"], arrays[f"nrm{k}"], arrays[f"idx{k}"]))
            mapper.ScalarVisibilityOff()
            actor = vtk.vtkActor()
            actor.SetMapper(mapper)
            prop = actor.GetProperty()
            prop.SetInterpolationToPhong()
            prop.SetColor(*m["diffuse"])
            prop.SetDiffuse(1.0)
            prop.SetAmbient(1.0)
            prop.SetAmbientColor(*[a * d for a, d in zip(amb, m["diffuse"])])  # glrender: ambient x diffuse
            prop.SetSpecular(1.0)
            prop.SetSpecularColor(*m["specular"])
            prop.SetSpecularPower(m["shininess"])
            self.ren.AddActor(actor)
        self.lights = [_light(vtk, meta["lights"][name]) for name in cfg["lights"]]
        for light in self.lights:
            self.ren.AddLight(light)
        cam = self.ren.GetActiveCamera()
        c = meta["camera"]
        cam.SetPosition(*c["position"])
        cam.SetFocalPoint(*c["target"])
        cam.SetViewUp(*c["up"])
        cam.SetViewAngle(c["fov_y"])  # vertical
        cam.SetClippingRange(c["near"], c["far"])
        self.shadowed = bool(cfg["peer_shadow"])
        self.baker = None
        if self.shadowed:
            shadows = vtk.vtkShadowMapPass()
            self.baker = shadows.GetShadowMapBakerPass()
            self.baker.SetResolution(meta["shadow_map_size"])
            passes = vtk.vtkRenderPassCollection()
            passes.AddItem(self.baker)
            passes.AddItem(shadows)
            seq = vtk.vtkSequencePass()
            seq.SetPasses(passes)
            camera_pass = vtk.vtkCameraPass()
            camera_pass.SetDelegatePass(seq)
            self.ren.SetPass(camera_pass)
            # VTK 9.7 bakes each map with the renderer's aspect (640/480) but looks it up with
            # aspect 1 (vtkShadowMapPass: GetProjectionTransformObject(1, -1, 1)), so on a
            # non-square window every shadow is stretched sideways. The baker makes each light
            # camera active while it draws the map: pin those cameras to aspect 1.
            self.main_camera = self.ren.GetActiveCamera()
            self.ren.AddObserver("ActiveCameraEvent", self._square_light_camera)
            self.shadow_lights = [lt for lt, name in zip(self.lights, cfg["lights"]) if name in cfg["peer_shadow"]]
        self.pixels = vtk.vtkUnsignedCharArray()

    def _square_light_camera(self, renderer, _event):
        cam = renderer.GetActiveCamera()
        if cam is not self.main_camera and not cam.GetUseExplicitAspectRatio():
            cam.SetUseExplicitAspectRatio(True)
            cam.SetExplicitAspectRatio(1.0)

    def casters(self, cfg) -> dict:
        """Which of the configuration's lights VTK's baker turns into shadow casters."""
        if self.baker is None:
            return {}
        return {name: bool(self.baker.LightCreatesShadow(light)) for name, light in zip(cfg["lights"], self.lights)}

    def frame(self):
        if self.rebake:
            # vtkShadowMapBakerPass re-bakes only when a light or prop changed since the last
            # bake; glrender and Panda3D draw their maps every frame, so by default VTK does too.
            for light in self.shadow_lights:
                light.Modified()
        self.win.Render()
        w, h = self.size
        self.win.GetPixelData(0, 0, w - 1, h - 1, 1, self.pixels, 0)
        return self.pixels

    def image(self, nps) -> np.ndarray:
        w, h = self.size
        a = nps.vtk_to_numpy(self.pixels).reshape(h, w, -1)
        return a[::-1, :, :3]  # VTK's rows are bottom first

    def close(self):
        self.win.Finalize()


def main(argv=None) -> int:
    args = pc.parse_args("vtk", argv)
    meta, arrays = pc.load_export(args.export_dir)
    import vtk
    from vtk.util import numpy_support as nps

    out = {"peer": "vtk", "version": vtk.vtkVersion.GetVTKVersion(), "configs": {}}
    for cfg in pc.select_configs(meta, args.configs):
        rec = {"label": cfg["label"]}
        out["configs"][cfg["id"]] = rec
        t0 = time.perf_counter()
        scene = VtkScene(vtk, nps, meta, arrays, cfg)
        casters = scene.casters(cfg)
        want = set(cfg["peer_shadow"])
        missing = sorted(n for n in want if not casters.get(n))
        if missing:
            rec.update(
                supported=False,
                shadow_casters=casters,
                reason=f"vtkShadowMapBakerPass.LightCreatesShadow() is false for {', '.join(missing)}: "
                + meta["vtk_unsupported_reason"],
            )
            scene.close()
            continue
        scene.frame()
        if "window_class" not in out:
            out["window_class"] = scene.win.GetClassName()
            caps = scene.win.ReportCapabilities().splitlines()
            out["gl_renderer"] = next((s.split(":", 1)[1].strip() for s in caps if "renderer string" in s), "?")
            out["gl_version"] = next(
                (s.split(":", 1)[1].strip() for s in caps if "version string" in s and "OpenGL" in s), "?"
            )
        rec["setup_s"] = time.perf_counter() - t0
        samples, _ = pc.time_frames(scene.frame, args.warmup, args.frames)
        rec.update(supported=True, shadow_casters=casters, **pc.summarize(samples))
        rec["shadow_maps"] = "re-baked every frame" if scene.shadowed else None
        if scene.shadowed:
            # VTK's own default for a static scene: bake once, reuse while nothing changes.
            scene.rebake = False
            cached, _ = pc.time_frames(scene.frame, 2, args.frames)
            scene.rebake = True
            rec["cached_maps"] = {k: v for k, v in pc.summarize(cached).items() if k != "samples_ms"}
            scene.frame()
        if args.png_dir is not None:
            path = args.png_dir / f"vtk_{cfg['id']}.png"
            pc.write_png(path, scene.image(nps))
            rec["png"] = str(path)
        scene.close()
    pc.emit(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
