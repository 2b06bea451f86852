"""The paper's figures the benchmark compares against, and the floors quoted for this project.

"Real-time rendering of small, expensive environments": the headline frame
rate, Appendix A (every TreeScene configuration on both cards) and Table 3 as
published. Data only; nothing here imports the rest of the package.
"""

from __future__ import annotations

PAPER_HEADLINE_FPS = 37.86  # Appendix A, NVIDIA: TreeScene, 5 lights, shadows, bump mapping
TARGET_FPS = 38.0  # ours: the same at 640x480 on 2 CPU cores with llvmpipe
PAPER_GPU = {"nvidia": "GeForce FX 5900", "ati": "Radeon 9800"}

# Appendix A: (vertex data, lights, shadows, texturing) -> (avg, min, max) FPS.
# VBO = Yes -> "static", VBO = No -> "stream" (vertex arrays re-sent every frame);
# Shadows = Yes -> shadow volumes. The last VBO = No table of each card reads
# "Shadows = Yes" a second time; its figures (above the Shadows = Yes table with
# 1 light) can only be Shadows = No, so it is filed as such (noted in the report).
APPENDIX_A = {
    "nvidia": {
        ("static", 5, "volume", "bump"): (37.86, 33, 42),
        ("static", 5, "volume", "texture"): (47.93, 43, 43),
        ("static", 5, "volume", "none"): (56.75, 52, 61),
        ("static", 1, "volume", "bump"): (135.61, 123, 157),
        ("static", 1, "volume", "texture"): (160.3, 147, 184),
        ("static", 1, "volume", "none"): (213.2, 192, 237),
        ("static", 5, "none", "bump"): (62.7, 55, 69),
        ("static", 5, "none", "texture"): (96.64, 88, 105),
        ("static", 5, "none", "none"): (141.89, 140, 144),
        ("static", 1, "none", "bump"): (201.55, 175, 226),
        ("static", 1, "none", "texture"): (260.95, 230, 294),
        ("static", 1, "none", "none"): (441.27, 427, 457),
        ("stream", 5, "volume", "bump"): (29.64, 28, 32),
        ("stream", 1, "volume", "bump"): (102.25, 97, 111),
        ("stream", 5, "none", "bump"): (44.55, 41, 47),
        ("stream", 1, "none", "bump"): (134.59, 124, 144),
    },
    "ati": {
        ("static", 5, "volume", "bump"): (35.13, 30, 41),
        ("static", 5, "volume", "texture"): (45.95, 42, 47),
        ("static", 5, "volume", "none"): (57.5, 53, 61),
        ("static", 1, "volume", "bump"): (138.51, 128, 164),
        ("static", 1, "volume", "texture"): (166.2, 157, 194),
        ("static", 1, "volume", "none"): (216.5, 201, 254),
        ("static", 5, "none", "bump"): (85.4, 77, 89),
        ("static", 5, "none", "texture"): (110.36, 102, 120),
        ("static", 5, "none", "none"): (185.23, 160, 195),
        ("static", 1, "none", "bump"): (240.5, 221, 259),
        ("static", 1, "none", "texture"): (330.67, 312, 340),
        ("static", 1, "none", "none"): (550.0, 460, 563),
        ("stream", 5, "volume", "bump"): (27.59, 25, 31),
        ("stream", 1, "volume", "bump"): (103.5, 97, 105),
        ("stream", 5, "none", "bump"): (42.2, 39, 45),
        ("stream", 1, "none", "bump"): (140.25, 132, 147),
    },
}

# Table 3 as published.
PAPER_TABLE3 = {
    "shadows": ("13%", "* number of lights"),
    "lights": ("10%", "per light"),
    "bump": ("55%", ""),
    "texturing": ("40%", ""),
    "vbo": ("140%", "* lights"),
}

# The floors the issue quotes for this machine (llvmpipe, 2 threads, 640x480).
ISSUE_FLOORS = {
    "blinn_phong_ms": 2.2,
    "ggx_ms": 3.3,
    "depth_only_ms": 0.2,
    "geometry_tris_per_s": 7.5e6,
    "pyrender_ms": 80.0,
}
