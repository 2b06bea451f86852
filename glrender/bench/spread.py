"""How far a run's timings can be trusted: the spread of every timing and the report's noise warnings.

Every median frame time gets the 95% bootstrap interval of the median (frames
resampled with replacement, a fixed seed so that a report is reproducible) and
the p10-p90 range of its frames. A difference the report states (a Table 3
relative cost, an optimisation's saving, two settings of an accuracy study) is
flagged when its interval includes no difference at all: the spread is then
wider than the difference, and the sign of the difference is not known.
"""

from __future__ import annotations

import numpy as np

from .configs import Config
from .cost_model import relative_costs

RESAMPLES = 400
LEVEL = 0.95
_TAILS = (100 * (1 - LEVEL) / 2, 100 * (1 + LEVEL) / 2)


def boot_medians(samples, n: int = RESAMPLES, seed: int = 0) -> np.ndarray:
    """`n` medians of `samples` resampled with replacement."""
    a = np.asarray(samples, dtype=np.float64)
    rng = np.random.default_rng(seed)
    return np.median(a[rng.integers(0, len(a), size=(n, len(a)))], axis=1)


def median_interval(samples) -> list:
    """The 95% bootstrap interval of the median of `samples`."""
    lo, hi = np.percentile(boot_medians(samples), _TAILS)
    return [float(lo), float(hi)]


def spread_fields(samples_ms) -> dict:
    """The spread of a configuration's frame times: p10, p90, the interval of the median."""
    a = np.asarray(samples_ms, dtype=np.float64)
    if len(a) == 0:
        return {}
    return {
        "ms_p10": float(np.percentile(a, 10)),
        "ms_p90": float(np.percentile(a, 90)),
        "ms_median_ci": median_interval(a),
    }


def load_fields(blocks) -> dict:
    """The 1-minute load average over a configuration's blocks (each [before, after])."""
    values = [v for b in blocks for v in b if v is not None]
    return {"load_min": min(values), "load_max": max(values)} if values else {}


def includes(interval, value) -> bool:
    return interval is not None and interval[0] <= value <= interval[1]


def overlap(a, b) -> bool:
    return a is not None and b is not None and a[0] <= b[1] and b[0] <= a[1]


# --------------------------------------------------------------------------- derived intervals


def table3_intervals(records: list) -> dict:
    """The 95% interval of each of our Table 3 relative costs: relative_costs over bootstrap medians."""
    rows = [r for r in records if r["study"] == "features" and r.get("status") == "ok" and r.get("samples_ms")]
    if not rows:
        return {}
    keys = [Config("", "", r["params"]).key() for r in rows]
    boots = [boot_medians(r["samples_ms"], seed=k) for k, r in enumerate(rows)]
    draws: dict[str, list] = {}
    for i in range(RESAMPLES):
        for name, v in relative_costs({key: b[i] for key, b in zip(keys, boots)}).items():
            if v is not None:
                draws.setdefault(name, []).append(v)
    return {name: [float(x) for x in np.percentile(v, _TAILS)] for name, v in draws.items()}


def saving_interval(on: dict, off: dict):
    """The interval of 1 - t[on] / t[off]: the bootstrap ratio of the medians, widened to every block's ratio."""
    if not on.get("samples_ms") or not off.get("samples_ms"):
        return None
    ratios = boot_medians(on["samples_ms"], seed=1) / boot_medians(off["samples_ms"], seed=2)
    lo, hi = np.percentile(ratios, _TAILS)
    blocks = on.get("paired_block_ratios") or []
    lo, hi = min([lo, *blocks]), max([hi, *blocks])
    return [float(1 - hi), float(1 - lo)]


# --------------------------------------------------------------------------- warnings


def _ms(r):
    ci = r.get("ms_median_ci") or [r.get("ms_median"), r.get("ms_median")]
    return f"{r['ms_median']:.2f} ms [{ci[0]:.2f}-{ci[1]:.2f}]"


def noise_warnings(results: dict) -> list:
    """Every difference the report states whose interval includes no difference, in words."""
    out = []
    cores = (results.get("machine") or {}).get("cpu_count")
    loads = [r["load_max"] for r in results.get("records", []) if r.get("load_max") is not None]
    if cores and loads and max(loads) > cores:
        out.append(
            f"the 1-minute load average reached {max(loads):.1f} on {cores} cores during the run: other work "
            "competed for the CPU, so the timings are slower and noisier than on a quiet machine"
        )
    ours = (results.get("table3") or {}).get("ours") or {}
    for name, interval in ((results.get("table3") or {}).get("ours_ci") or {}).items():
        if ours.get(name) is not None and includes(interval, 0.0):
            out.append(
                f"Table 3 `{name}`: {100 * ours[name]:+.1f}% [{100 * interval[0]:+.1f}%, {100 * interval[1]:+.1f}%]: "
                "the interval includes 0"
            )
    for sav in results.get("savings") or []:
        if includes(sav.get("interval"), 0.0):
            lo, hi = sav["interval"]
            out.append(
                f"saving of {sav['switch']} ({sav['view']}): {100 * sav['saving']:+.1f}% "
                f"[{100 * lo:+.1f}%, {100 * hi:+.1f}%]: the interval includes 0"
            )
    for study, data in (results.get("studies") or {}).items():
        rows = [r for r in data.get("rows", []) if r.get("status") == "ok" and r.get("ms_median") is not None]
        for a, b in zip(rows, rows[1:]):
            if overlap(a.get("ms_median_ci"), b.get("ms_median_ci")):
                out.append(f"{study}: {a['label']} ({_ms(a)}) and {b['label']} ({_ms(b)}) cannot be told apart in time")
    return out


def quick_warning(results: dict) -> str | None:
    if not results.get("quick"):
        return None
    t = results.get("timing") or {}
    return (
        f"Quick mode: {t.get('measure_s')} s and at least {t.get('min_frames')} frames per configuration, no "
        "warm-up: every timing is indicative only, differences of less than about 20-30% are noise, and a "
        "second run can differ by a factor of two on a shared machine. Use a full run for numbers to quote."
    )
