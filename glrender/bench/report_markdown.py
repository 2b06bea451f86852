"""The building blocks of report.md (glrender.bench.report): numbers, tables, headings, notes."""

from __future__ import annotations

import math

NOT_RUN = "_The features study was not run._"


def fmt(v, digits=2, pct=False, suffix=""):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if pct:
        return f"{100.0 * v:.{digits}f}%"
    if isinstance(v, float):
        return f"{v:.{digits}f}{suffix}"
    return f"{v}{suffix}"


def table(headers, rows) -> list:
    out = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    for r in rows:
        out.append("| " + " | ".join(str(c) for c in r) + " |")
    return out


def ok_records(recs):
    return [r for r in recs if r.get("status") == "ok"]


def section(L, title: str):
    L.append(f"## {title}")
    L.append("")


def paragraph(L, text: str):
    L.append(text)
    L.append("")


def measured(L, study, missing: str, failed: str):
    """A study's results, or None after noting in the report why there are none."""
    if study and study.get("status") == "ok":
        return study
    paragraph(L, missing if not study else f"_{failed}: {study.get('reason')}_")
    return None


def feature_label(p):
    return f"{p['texturing']}, {p['lights']} light{'s' if p['lights'] != 1 else ''}, {p['shadows']}, {p['vertex_data']}"


def ms_ci(r, digits=2) -> str:
    """A median frame time with its 95% interval: `12.34 [11.90-12.80]`."""
    if not r or r.get("ms_median") is None:
        return "-"
    ci = r.get("ms_median_ci")
    if not ci:
        return fmt(r["ms_median"], digits)
    return f"{r['ms_median']:.{digits}f} [{ci[0]:.{digits}f}-{ci[1]:.{digits}f}]"


def load_range(r) -> str:
    """The 1-minute load average before and after a configuration's blocks: `0.4-1.9`."""
    if not r or r.get("load_min") is None:
        return "-"
    return f"{r['load_min']:.1f}-{r['load_max']:.1f}"


def image(L, alt: str, file: str | None, note: str = ""):
    """An image of the report folder, with a line of text under it."""
    if file:
        L.append(f"![{alt}]({file})")
        L.append("")
        if note:
            paragraph(L, note)
