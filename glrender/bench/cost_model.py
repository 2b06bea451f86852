"""The linear cost model (paper 6.3.1) fitted to the feature matrix, and Table 3's relative costs."""

from __future__ import annotations

import math

import numpy as np

from .paper import APPENDIX_A


def model_rows(records: list):
    rows = [r for r in records if r["study"] == "features" and r.get("status") == "ok" and r.get("ms_median")]
    return rows


_PAPER_TERMS = [
    "constant",
    "per light",
    "per light with shadow volumes",
    "per light with shadow maps",
    "texturing (fixed)",
    "bump mapping (fixed)",
    "stream vertex data (fixed)",
    "stream vertex data per light",
]
MODEL_TERMS = {"paper": _PAPER_TERMS, "extended": _PAPER_TERMS + ["texturing per light", "bump mapping per light"]}


def design(params: dict, kind: str):
    """The row of the design matrix of a configuration (`MODEL_TERMS[kind]` order)."""
    L = float(params["lights"])
    vol = 1.0 if params["shadows"] == "volume" else 0.0
    smap = 1.0 if params["shadows"] == "map" else 0.0
    tex = 1.0 if params["texturing"] in ("texture", "bump") else 0.0
    bump = 1.0 if params["texturing"] == "bump" else 0.0
    stream = 1.0 if params["vertex_data"] == "stream" else 0.0
    row = [1.0, L, L * vol, L * smap, tex, bump, stream, stream * L]
    if kind == "extended":
        row += [tex * L, bump * L]
    return row


def fit_cost_model(records: list, kind: str = "paper") -> dict:
    """Least squares fit of median ms/frame on the Table 2 variables, with R^2."""
    rows = model_rows(records)
    names = MODEL_TERMS[kind]
    if len(rows) < 3:
        return {"kind": kind, "status": "skipped", "reason": f"only {len(rows)} feature configurations measured"}
    X = np.array([design(r["params"], kind) for r in rows])
    y = np.array([r["ms_median"] for r in rows])
    used = [j for j in range(X.shape[1]) if j == 0 or np.ptp(X[:, j]) > 0]
    dropped = [names[j] for j in range(X.shape[1]) if j not in used]
    Xu = X[:, used]
    coef, _res, rank, _sv = np.linalg.lstsq(Xu, y, rcond=None)
    pred = Xu @ coef
    ss_res = float(np.sum((y - pred) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0
    dof = max(len(y) - len(used), 1)
    sigma2 = ss_res / dof
    try:
        cov = sigma2 * np.linalg.inv(Xu.T @ Xu)
        se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        se = np.full(len(used), np.nan)
    coefficients = {names[j]: {"ms": float(c), "stderr_ms": float(s)} for j, c, s in zip(used, coef, se)}
    residuals = [
        {"name": r["name"], "measured_ms": float(a), "model_ms": float(b), "residual_pct": 100.0 * (a - b) / a}
        for r, a, b in zip(rows, y, pred)
    ]
    return {
        "kind": kind,
        "status": "ok",
        "coefficients": coefficients,
        "r2": r2,
        "n": len(y),
        "rank": int(rank),
        "dropped_terms": dropped,
        "rms_residual_ms": math.sqrt(ss_res / len(y)),
        "max_abs_residual_pct": max(abs(x["residual_pct"]) for x in residuals),
        "residuals": residuals,
    }


def _t(times: dict, vd, n, sh, tex):
    return times.get((vd, n, sh, tex))


def relative_costs(times: dict) -> dict:
    """Table 3 definitions applied to a {(vertex data, lights, shadows, texturing): ms} table.

    shadows: (t[shadowed] / t[unshadowed] - 1) / lights, bump, 5 lights, static
    lights:  (t[5 lights] / t[1 light] - 1) / 4, bump, no shadows, static
    bump:    t[bump] / t[texture] - 1, 5 lights, no shadows, static
    texturing: t[texture] / t[none] - 1, 5 lights, no shadows, static
    vbo:     t[stream] / t[static] - 1, bump, shadows, 5 lights (and 1 light)
    """
    out = {}

    def ratio(a, b):
        return (a / b - 1.0) if (a and b) else None

    for method in ("volume", "map"):
        r = ratio(_t(times, "static", 5, method, "bump"), _t(times, "static", 5, "none", "bump"))
        out[f"shadows_{method}"] = r / 5.0 if r is not None else None
        r1 = ratio(_t(times, "static", 1, method, "bump"), _t(times, "static", 1, "none", "bump"))
        out[f"shadows_{method}_1light"] = r1
    r = ratio(_t(times, "static", 5, "none", "bump"), _t(times, "static", 1, "none", "bump"))
    out["lights"] = r / 4.0 if r is not None else None
    r = ratio(_t(times, "static", 5, "volume", "bump"), _t(times, "static", 1, "volume", "bump"))
    out["lights_shadowed"] = r / 4.0 if r is not None else None
    out["bump"] = ratio(_t(times, "static", 5, "none", "bump"), _t(times, "static", 5, "none", "texture"))
    out["bump_shadowed"] = ratio(_t(times, "static", 5, "volume", "bump"), _t(times, "static", 5, "volume", "texture"))
    out["texturing"] = ratio(_t(times, "static", 5, "none", "texture"), _t(times, "static", 5, "none", "none"))
    out["texturing_shadowed"] = ratio(
        _t(times, "static", 5, "volume", "texture"), _t(times, "static", 5, "volume", "none")
    )
    out["vbo"] = ratio(_t(times, "stream", 5, "volume", "bump"), _t(times, "static", 5, "volume", "bump"))
    out["vbo_1light"] = ratio(_t(times, "stream", 1, "volume", "bump"), _t(times, "static", 1, "volume", "bump"))
    out["vbo_unshadowed"] = ratio(_t(times, "stream", 5, "none", "bump"), _t(times, "static", 5, "none", "bump"))
    out["vbo_unshadowed_1light"] = ratio(_t(times, "stream", 1, "none", "bump"), _t(times, "static", 1, "none", "bump"))
    return out


def paper_times(card="nvidia") -> dict:
    return {k: 1e3 / v[0] for k, v in APPENDIX_A[card].items()}
