"""The perception noise matrix: scene × noise → recall, precision, centroid error, vertices,
runtime × real time, over fresh synthetic seeds (issue #12).

Every (scene, noise, seed) is synthesized with `vvplan synth`'s knobs into a temporary folder,
perceived with the parameters its task file declares (PerceptionParams.from_task: the
"sensors" key the synthesizer writes) and scored with eval.judges.perception_eval at the scene's
request time, within 40 m of the track so far. One JSON line per run goes to --out (git SHA,
versions, seed, noise, params digest, machine); --readme rewrites the table between the
`<!-- noise-matrix:begin -->` / `<!-- noise-matrix:end -->` markers of README.md.

    .venv/bin/python scripts/bench_noise_matrix.py --seeds 1-10 --out /tmp/tune.jsonl   # choose
    .venv/bin/python scripts/bench_noise_matrix.py --seeds 11-30 --out runs.jsonl --readme  # report
    .venv/bin/python scripts/bench_noise_matrix.py --from runs.jsonl --readme            # table only
    vvplan bench --suite noise-matrix -- --from runs.jsonl                               # the same

"GNSS bias" is the physical floor of the centroid error: the norm of the GNSS error averaged
over the log up to the request (a map built from one GNSS can be no better than that average),
median over the seeds.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[2]

SCENES = {"dock": ("robotx2018-dock", 60.0), "field": ("robotx2018-field", 100.0)}
HARSH_CLUTTER = {"spray_fraction": 0.005, "spray_radius_m": 30.0, "spray_height_m": 1.0, "wake_fraction": 0.05}
NOISE: dict[str, dict[str, Any]] = {
    "ours": {"label": "ours: RTK GNSS/INS, 4 × 16-beam 200°, spray ≤ 8 m at the water"},
    "gnss": {"label": "GNSS σ 0.3 m, τ 10 s; 4 lidars", "gnss": (0.3, 10.0)},
    "harsh": {"label": "harshest: GNSS σ 0.3 m τ 10 s, 1 × 16-beam 360°, spray 0.5 % ≤ 30 m "
                       "up to 1 m, wake 5 %", "gnss": (0.3, 10.0), "lidars": "one", "clutter": HARSH_CLUTTER},
    "harsh32": {"label": "as harshest, 1 × 32-beam lidar tilted 3° down", "gnss": (0.3, 10.0),
                "lidars": "one", "beams": 32, "tilt_deg": 3.0, "clutter": HARSH_CLUTTER},
}
BEGIN, END = "<!-- noise-matrix:begin -->", "<!-- noise-matrix:end -->"


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def synth(scene: str, noise: str, seed: int, folder: Path) -> Path:
    """One log of the matrix: `vvplan synth`'s knobs on a sensor suite (eval/synth/suites.py;
    "one" lidar = the VRX suite: its topics, frames, GPS lever arm and sim-time stamps)."""
    from dataclasses import replace

    from eval.synth.generate import synthesize
    from eval.synth.lidar import Clutter, tilted
    from eval.synth.suites import get_suite
    from eval.synth.vessel import GnssNoise

    spec = NOISE[noise]
    kw: dict[str, Any] = {}
    if "gnss" in spec:
        s, tau = spec["gnss"]
        kw["gnss"] = GnssNoise(sigma_h_m=s, sigma_v_m=2 * s, correlation_s=tau)
    if "clutter" in spec:
        kw["clutter"] = Clutter(**spec["clutter"])
    suite = get_suite("vrx" if spec.get("lidars") == "one" else "vvplan")
    if "beams" in spec:
        kw["pattern"] = replace(suite.pattern, n_beams=spec["beams"])
    if spec.get("tilt_deg"):
        kw["mounts"] = tilted(suite.mounts, spec["tilt_deg"])
    log = folder / f"{scene}-{noise}-{seed}.mcap"
    synthesize(SCENES[scene][0], log, seed=seed, suite=suite.name, **kw)
    return log


def gnss_bias_m(log: Path, at_s: float) -> float:
    """|mean GNSS position error| (m) over the log up to at_s (truth trajectory vs the job's
    pose track, lever arm applied)."""
    from eval.formats.truth import load_truth, truth_file_for
    from eval.job import open_job

    truth = truth_file_for(log)
    if truth is None:
        raise FileNotFoundError(f"{log}: no truth file beside it")
    traj = np.asarray(load_truth(truth).trajectory, dtype=np.float64).reshape(-1, 4)
    with open_job(log) as job:
        track, start = job.track, job.start_ns
        err = []
        for t, x, y, _ in traj[(traj[:, 0] >= 0.5) & (traj[:, 0] <= at_s)]:
            m = track.world_from_vessel(start + int(t * 1e9))
            if m is not None:
                err.append((m[0, 3] - x, m[1, 3] - y))
    return float(np.hypot(*np.mean(err, axis=0))) if err else float("nan")


def run_one(scene: str, noise: str, seed: int, folder: Path) -> dict[str, Any]:
    from eval.formats.manifest import git_sha_text, provenance
    from eval.judges.perception_eval import evaluate_log

    log = synth(scene, noise, seed, folder)
    at_s = SCENES[scene][1]
    t0 = time.perf_counter()
    ev = evaluate_log(log, at_s=at_s)
    wall = time.perf_counter() - t0
    m, st = ev.metrics, ev.run.stats
    prov = provenance()
    d_min = 1.5
    by_kind: dict[str, int] = {}
    for o in m.objects:
        if o.considered and o.n_vertices is not None:
            by_kind[o.kind] = max(by_kind.get(o.kind, 0), o.n_vertices)
    row = {
        "bench": "noise_matrix", "scene": scene, "noise": noise, "seed": seed, "t_s": at_s,
        "recall": m.recall, "precision": m.precision,
        "centroid_errors_m": [o.centroid_error_m for o in m.objects if o.considered and o.centroid_error_m is not None],
        "median_centroid_error_m": m.median_centroid_error_m, "containment_rate": m.containment_rate,
        "max_excess_m": m.max_excess_m, "n_truth_considered": m.n_truth_considered,
        "false_positives": len(m.false_positive_ids), "missed": list(m.missed_truth_ids),
        "phantom_on_track": bool(m.min_false_positive_track_distance_m is not None
                                 and m.min_false_positive_track_distance_m < d_min),
        "all_valid": m.all_valid, "max_vertices_by_kind": by_kind,
        "max_simplify_outward_m": m.max_simplify_outward_m,
        "min_pocket_width_free_m": m.min_pocket_width_free_m,
        "x_realtime_perception": st.log_s / st.perception_s if st.perception_s else None,
        "perception_s": st.perception_s, "log_s": st.log_s, "eval_wall_s": wall,
        "peak_grid_bytes": st.peak_grid_bytes, "gnss_bias_m": gnss_bias_m(log, at_s),
        "git_sha": git_sha_text(prov["git"]), **prov,
    }
    for p in folder.glob(f"{scene}-{noise}-{seed}*"):
        p.unlink()
    return row


def table(rows: list[dict[str, Any]]) -> str:
    seeds = sorted({r["seed"] for r in rows})
    head = (f"Seeds {seeds[0]}–{seeds[-1]} ({len(seeds)} per cell), map at the request time (dock 60 s, "
            "field 100 s), objects within 40 m of the track so far. Recall/precision: worst seed "
            "(mean); centroid: median over all objects of all seeds (worst seed's median); GNSS "
            "bias: median |mean GNSS error| up to the request (the floor a single-GNSS map "
            "cannot beat); vertices: most on a dock / on a buoy or can; phantoms: false positives "
            "within d_min 1.5 m of the track; × real time: perception only, median (machine under "
            "load: 2 cores shared by ~6 jobs).\n\n")
    out = [head, "| scene | noise | recall | precision | centroid (m) | GNSS bias (m) | contained "
           "| dock / buoy vertices | phantoms on track | valid | × real time |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for scene in SCENES:
        for noise, spec in NOISE.items():
            cell = [r for r in rows if r["scene"] == scene and r["noise"] == noise]
            if not cell:
                continue
            rec = [r["recall"] for r in cell]
            prec = [r["precision"] for r in cell]
            errs = [e for r in cell for e in r["centroid_errors_m"]]
            worst_med = max((r["median_centroid_error_m"] or 0.0) for r in cell)
            dock_v = max((r["max_vertices_by_kind"].get("dock", 0) for r in cell), default=0)
            small_v = max((v for r in cell for k, v in r["max_vertices_by_kind"].items() if k != "dock"), default=0)
            xrt = [r["x_realtime_perception"] for r in cell if r["x_realtime_perception"]]
            out.append(
                f"| {scene} | {spec['label']} | {min(rec):.2f} ({statistics.mean(rec):.3f}) | "
                f"{min(prec):.2f} ({statistics.mean(prec):.3f}) | {statistics.median(errs):.3f} ({worst_med:.3f}) | "
                f"{statistics.median(r['gnss_bias_m'] for r in cell):.3f} | "
                f"{statistics.mean(r['containment_rate'] for r in cell):.3f} | "
                f"{dock_v if dock_v else '–'} / {small_v} | {sum(r['phantom_on_track'] for r in cell)} | "
                f"{'yes' if all(r['all_valid'] for r in cell) else 'NO'} | {statistics.median(xrt):.0f}× |")
    return "\n".join(out) + "\n"


def write_readme(text: str, readme: Path = REPO / "README.md") -> None:
    doc = readme.read_text()
    if BEGIN not in doc or END not in doc:
        raise SystemExit(f"{readme}: no {BEGIN} … {END} markers; add them where the table goes")
    a, rest = doc.split(BEGIN, 1)
    _, b = rest.split(END, 1)
    readme.write_text(f"{a}{BEGIN}\n{text}{END}{b}")


def main(argv: list[str] | None = None, prog: str | None = None) -> int:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="11-30", help="seed list, e.g. 1-10 or 11-30 or 3,5")
    ap.add_argument("--scenes", default=",".join(SCENES), help="comma list of " + ", ".join(SCENES))
    ap.add_argument("--noise", default=",".join(NOISE), help="comma list of " + ", ".join(NOISE))
    ap.add_argument("--out", type=Path, help="append one JSON line per run here")
    ap.add_argument("--from", dest="from_", type=Path, help="build the table from these JSON lines")
    ap.add_argument("--readme", action="store_true", help="write the table into README.md")
    args = ap.parse_args(argv)
    if args.from_:
        rows = [json.loads(line) for line in args.from_.read_text().splitlines() if line.strip()]
    else:
        rows = []
        with tempfile.TemporaryDirectory(prefix="vvplan-noise-") as tmp:
            for scene in args.scenes.split(","):
                for noise in args.noise.split(","):
                    for seed in _seeds(args.seeds):
                        row = run_one(scene, noise, seed, Path(tmp))
                        rows.append(row)
                        print(f"{scene:5s} {noise:7s} seed {seed:3d}: recall {row['recall']:.3f} precision "
                              f"{row['precision']:.3f} centroid {row['median_centroid_error_m']} bias "
                              f"{row['gnss_bias_m']:.3f} contained {row['containment_rate']:.2f} vertices "
                              f"{row['max_vertices_by_kind']} {row['x_realtime_perception']:.0f}x", flush=True)
                        if args.out:
                            with args.out.open("a") as f:
                                f.write(json.dumps(row) + "\n")
    text = table(rows)
    print(text)
    if args.readme:
        write_readme(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
