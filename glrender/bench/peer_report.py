"""The C++ peers' study (bench/peers, run separately) as the report's summary quotes it.

`read_peer_report` takes the table of glrender's FPS over each peer's from
bench/peers/REPORT.md and the path of one of its images; None outside a
checkout (an installed package has no bench/ folder) or when the table is not there.
"""

from __future__ import annotations

import re
from pathlib import Path

PEERS_DIR = Path(__file__).resolve().parents[2] / "bench" / "peers"
TABLE_HEADING = "## glrender FPS / peer FPS"
# The peer configuration shown in the summary: the one with the most lights that all three draw with shadows.
SHOWN = "all7_maps"
SHOWN_TITLE = "7 lights, directional + spot shadow maps"
_CELL = re.compile(r"\*\*([0-9.]+)\*\*\s*\(([0-9.]+)[-\u2013]([0-9.]+)")


def read_peer_report(peers_dir: Path = PEERS_DIR) -> dict | None:
    """{"rows": [{"config", "ratios": {peer: [ratio, lo, hi]}}], "peers", "run", "image"} or None."""
    report = peers_dir / "REPORT.md"
    if not report.is_file():
        return None
    lines = report.read_text(encoding="utf-8").splitlines()
    start = next((k for k, line in enumerate(lines) if line.startswith(TABLE_HEADING)), None)
    if start is None:
        return None
    end = next((k for k in range(start + 1, len(lines)) if lines[k].startswith("## ")), len(lines))
    table = [line for line in lines[start + 1 : end] if line.startswith("|")]
    if len(table) < 3:
        return None
    peers = [c.strip().replace("glrender / ", "") for c in table[0].strip("|").split("|")[1:]]
    rows = []
    for line in table[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        ratios = {}
        for peer, cell in zip(peers, cells[1:]):
            m = _CELL.search(cell)
            if m:
                ratios[peer] = [float(m.group(1)), float(m.group(2)), float(m.group(3))]
        rows.append({"config": cells[0], "ratios": ratios})
    run = next((line for line in lines if line.startswith("Run ")), "")
    image = peer_image(peers_dir)
    return {
        "source": "bench/peers/REPORT.md",
        "run": run,
        "peers": peers,
        "rows": rows,
        "image": f"bench/peers/images/{SHOWN}.png" if image.is_file() else None,
        "image_title": SHOWN_TITLE,
    }


def peer_image(peers_dir: Path = PEERS_DIR) -> Path:
    """The peers' frames (glrender | VTK | Panda3D) of the configuration the summary shows."""
    return peers_dir / "images" / f"{SHOWN}.png"
