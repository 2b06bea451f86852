"""The benchmark harness behind `glrender bench` (see bench/README.md).

Modules, each importing only those above it:

- `paper`: the paper's figures (Appendix A, Table 3) and the quoted floors;
- `records`: short error texts, JSON-safe values;
- `configs`: the harness options, the TreeScene variants, every configuration
  (scene parameters and the `RenderOptions` fields they change);
- `cost_model`: the linear cost model and Table 3's relative costs;
- `spread`: the interval of every median frame time, the load, the noise warnings;
- `machine`: the GL, CPU and package description of a run;
- `pictures`: contact sheets of the accuracy studies, the headline and peers' frames;
- `measure`: `Bench` (context, AssetCache, GLWorkMeter, timing blocks,
  paired comparisons), frame-time summaries, per-pass profiles;
- `floors`: the machine's floors and a configuration's sum of them;
- `references`: the CPU references and the error metrics;
- `peers`: pyrender side by side (`_pyrender_peer.py` runs in pyrender's venv);
- `peer_report`: the C++ peers' ratios as bench/peers/REPORT.md gives them;
- `plots`: the PNGs;
- `report_markdown`, `report_paper`, `report_studies`, `report_summary`, `report`:
  report.md (its numbers and tables; the sections beside the paper; the machine's
  and the harness's own sections; the summary and the noise; the whole report);
- `outputs`: writing a run's files;
- `run`: every study in order, `main`, `run_from_cli`.
"""
