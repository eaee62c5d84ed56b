"""Collate ``benchmarks/results/*.json`` (and the augmentation studies'
``benchmarks/results/experiment_*/results.json``) into ``BENCHMARKS.md``.

Each benchmark script writes its own JSON (numbers measured in one run, with the machine it ran
on); this script only formats them, so the table can never disagree with the measurements.
Usage: ``python benchmarks/report.py`` (after running the benchmarks you changed).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Callable

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
sys.path.insert(0, str(HERE.parent))

from poseaug_stream.utils.atomic import atomic_write_text  # noqa: E402

Row = tuple[str, str, str]  # (what, measured, against / note)


def _protocol(r: dict) -> list[Row]:
    p, c = r["python"], r["c"]
    return [
        ("Python streaming decode, 6-sensor IMU frames (baseline)", f"{p['streaming_decode_frames_per_s']:,} frames/s", "1.0x"),
        ("Python vectorised decode of a capture", f"{p['vectorised_decode_frames_per_s']:,} frames/s",
         f"{p['vectorised_vs_streaming_speedup']}x streaming; goal >= 100k frames/s {'met' if r['goal']['met'] else 'NOT met'}"),
        ("Python vectorised encode", f"{p['vectorised_encode_frames_per_s']:,} frames/s", f"per-frame encode {p['per_frame_encode_frames_per_s']:,} frames/s"),
        ("C encode (host build)", f"{c['encode_frames_per_s']:,} frames/s", f"{c['wire_bytes_per_frame']} wire bytes/frame"),
        ("C incremental decode (host build)", f"{c['decode_frames_per_s']:,} frames/s", ""),
    ]


def _physics(r: dict) -> list[Row]:
    rows = [
        ("Stage 2 reference: all unknowns (q_ddot, lambda, tau), generic QP each frame (baseline)",
         f"{r['reference_fps']:.0f} frames/s", f"CPU-time {r['reference_cpu_fps']:.0f} frames/s"),
        ("Stage 2 ours: tau and q_ddot eliminated, one ProxQP per sequence", f"{r['ours_fps']:.0f} frames/s",
         f"{r['ratio']:.1f}x reference (CPU-time {r['ours_cpu_fps']:.0f} frames/s, {r['cpu_ratio']:.1f}x); "
         f"goal >= {r['goal']['frames_per_s_per_core_min']:.0f} frames/s per core {'met' if r['goal']['met'] else 'NOT met'}"),
        ("ours vs reference solutions", f"{r['max_joint_position_diff_m']:.1e} m, {r['max_force_diff_n']:.1e} N", "max abs difference"),
    ]
    if "load_average_before" in r:
        rows.append(("load average during the run", ", ".join(f"{x:.1f}" for x in r["load_average_before"]), "1-min, 5-min, 15-min load before the run"))
    a = r.get("acceptance")
    if a:
        rows.append(("jitter (100 m/s^3) original / VAE only / optimised",
                     f"{a['jitter_original']:.2f} / {a['jitter_vae_only']:.2f} / {a['jitter_optimised']:.2f}",
                     f"{a['clips']} VAE-augmented Bandai test clips, {a['frames']} frames, {a['fallback_frames']} fallbacks"))
    return rows


def _physics_qp(r: dict) -> list[Row]:
    """Rows of benchmarks/results/bench_physics_qp.json (the per-frame QP solvers of stage 2)."""
    rows = []
    base = r["baseline_solver"]
    for m in r["motions"]:
        for name, s in m["solvers"].items():
            what = f"{m['motion']} ({m['frames']} frames), solver {name}"
            if name == r["default_solver"]:
                what += " (default)"
            if name == base:
                what += " (baseline: stage 2's solver before DAQP)"
            lo, hi = s["cpu_ratio_vs_proxqp_range"]
            rows.append((what, f"{s['cpu_frames_per_s']:.0f} frames/s per core (CPU time); wall {s['frames_per_s']:.0f}",
                         f"{s['cpu_ratio_vs_proxqp']:.2f}x {base} (median of {r['repeats']}, {lo:.2f}-{hi:.2f}); "
                         f"{s['mean_iterations']:.1f} iterations/frame, {s['fallback_frames']} fallbacks; vs {base}: "
                         f"{s['max_joint_position_diff_m']:.1e} m, {s['max_force_diff_n']:.1e} N; vs exact: "
                         f"{s['max_joint_position_diff_vs_exact_m']:.1e} m, {s['max_force_diff_vs_exact_n']:.1e} N"
                         + (f"; {s['cpu_ratio_vs_today']:.2f}x today's stage 2, {s['max_joint_position_diff_vs_today_m']:.1e} m, "
                            f"{s['max_force_diff_vs_today_n']:.1e} N from its results" if "cpu_ratio_vs_today" in s else "")))
        t = m.get("today")
        if t:
            rows.append((f"{m['motion']}: today's stage 2 ({r.get('today_ref')}: "
                         f"{r.get('today_note', 'ProxQP, former assembly')}; baseline)",
                         f"{t['cpu_frames_per_s']:.0f} frames/s per core (CPU time); wall {t['frames_per_s']:.0f}",
                         f"child process, same rotation; vs exact: {t['max_joint_position_diff_vs_exact_m']:.1e} m, "
                         f"{t['max_force_diff_vs_exact_n']:.1e} N"))
        d = m["solvers"][r["default_solver"]]["profile_cpu_us_per_frame"]
        rows.append((f"{m['motion']}: where a frame's time goes with {r['default_solver']}",
                     ", ".join(f"{k} {v:.0f}" for k, v in sorted(d.items(), key=lambda kv: -kv[1])) + " us",
                     "CPU microseconds per frame (dynamics: Pinocchio and the joints' terms; assembly: "
                     + r.get("assembly_note", "objective, Schur complement, rows")
                     + "; solve: the QP solver; loop: targets, integration; reference: the kinematic targets)"))
    g = r["goal"]
    rows.append(("goal: stage 2 >= %.0f frames/s per core" % g["frames_per_s_per_core_min"],
                 f"{g['worst_cpu_frames_per_s']:.0f} frames/s ({g['solver']}, slowest motion)",
                 f"{'met' if g['met'] else 'NOT met'}; lowest ratio {g['worst_cpu_ratio_vs_proxqp']:.2f}x "
                 f"{'today' if r.get('today_ref') else base}; {g['note']}"))
    la, lb = r.get("load_average_before"), r.get("load_average_after")
    if la:
        rows.append(("load average during the run", ", ".join(f"{x:.1f}" for x in la),
                     "1-min, 5-min, 15-min before; after: " + ", ".join(f"{x:.1f}" for x in (lb or []))))
    if r.get("solvers_missing"):
        rows.append(("solvers not measured", ", ".join(r["solvers_missing"]), "package not installed"))
    return rows


def _augment(r: dict) -> list[Row]:
    rows: list[Row] = []
    if "unbatched" in r:
        rows.append(("Stage 1 unbatched: one clip and one copy at a time", f"{r['unbatched']['frames_per_s']:,.0f} frames/s",
                     "today's code, 1.0x for the batched row's ratio"))
    base = r.get("baseline_batched")
    if base:
        rows.append((f"Stage 1 batched, generation code of {r['baseline_ref'][:7]} (baseline, same run)",
                     f"{base['frames_per_s']:,.0f} frames/s", f"{base['frames_per_cpu_s']:,.0f} frames per CPU-second"))
    cur = r["batched"]
    note = f"{r['clips']} clips x{r['times']}, N={r['candidates']} candidates, 1 torch thread"
    if "speedup" in r:
        note = f"{r['speedup']:.1f}x unbatched; " + note
    if base:
        note = (f"{r['speedup_vs_baseline']:.2f}x baseline wall, {r['speedup_vs_baseline_cpu_time']:.2f}x CPU time; "
                f"{cur['frames_per_cpu_s']:,.0f} frames per CPU-second; " + note)
    rows.append(("Stage 1 batched across clips and copies", f"{cur['frames_per_s']:,.0f} frames/s", note))
    same = r.get("same_outputs")
    if same:
        rows.append(("today's copies vs the baseline's, same seed", f"{same['max_abs_rotation_diff']:.1e}",
                     "max abs difference of the local rotations" + (" (bitwise equal)" if same["bitwise_equal"] else "")))
    for b in r.get("batch_sizes", []):
        rows.append((f"batch of {b['clips']} clips ({b['output_frames']:,} output frames)",
                     f"{b['baseline']['frames_per_s']:,.0f} -> {b['current']['frames_per_s']:,.0f} frames/s",
                     f"{b['speedup']:.2f}x wall, {b['speedup_cpu_time']:.2f}x CPU time; "
                     f"{b['baseline']['frames_per_cpu_s']:,.0f} -> {b['current']['frames_per_cpu_s']:,.0f} per CPU-second"))
    for name in ("baseline", "current"):
        prof = r.get("profile", {}).get(name)
        if not prof:
            continue
        wall = prof["wall_ms_profiled"]
        parts = sorted(prof["parts"].items(), key=lambda kv: -(kv[1]["matmul_ms"] + kv[1]["other_ms"]))
        split = ", ".join(f"{k} {100 * (v['matmul_ms'] + v['other_ms']) / wall:.0f}%"
                          + (f" ({100 * v['matmul_ms'] / wall:.0f}% matmul)" if v["matmul_ms"] else "")
                          for k, v in parts[:6])
        rows.append((f"where the time goes, {'baseline' if name == 'baseline' else 'today'} (torch.profiler)",
                     f"matmul {100 * prof['matmul_share']:.0f}%, Python {100 * prof['python_overhead_ms'] / wall:.0f}%",
                     f"share of the profiled wall time ('Python' includes the profiler's own cost): {split}"))
    goal = r.get("goal")
    if goal:
        measured = "met" if goal["met"] else "NOT met"
        if "met_on_cpu_time" in goal:
            measured += (f" on wall time; {'met' if goal['met_on_cpu_time'] else 'NOT met'} per CPU-second "
                         f"({goal['frames_per_cpu_s']:,.0f})")
        rows.append(("goal >= 5,000 frames/s batched, one thread", measured, goal["note"]))
    if r.get("load_average_before"):
        rows.append(("load average during the run", ", ".join(f"{x:.1f}" for x in r["load_average_before"]),
                     "1-, 5-, 15-min before; after: " + ", ".join(f"{x:.1f}" for x in r.get("load_average_after") or [])))
    return rows


def _onnx(r: dict) -> list[Row]:
    runs = r.get("runs") or []
    spread = ""
    if runs and isinstance(runs[0], dict) and "p99_ms" in runs[0]:
        p99s = [x["p99_ms"] for x in runs]
        spread = f"; p99 over {len(runs)} runs {min(p99s):.2f}-{max(p99s):.2f} ms"
    return [
        ("torch per-frame step, online TransPose (baseline)", f"p50 {r['torch_p50_ms']:.2f} ms, p99 {r['torch_p99_ms']:.2f} ms", "1.0x"),
        ("ONNX Runtime per-frame step, 1 intra-op thread, sequential", f"p50 {r['p50_ms']:.2f} ms, p99 {r['p99_ms']:.2f} ms",
         f"{r['speedup_p50']:.1f}x torch at p50; goal p99 <= 1 ms {'met' if r['p99_ms'] <= 1.0 else 'NOT met'}{spread}"),
        ("ONNX vs torch parity", f"{r['parity_rot_max_abs']:.1e} (rotations)", f"{r['frames']} frames; model {r['model_bytes'] / 1e6:.2f} MB"),
    ]


def _stream(r: dict) -> list[Row]:
    rows = []
    for key, label in (("acceptance_default", "60 Hz replay, 60 s, default scheduler"),
                       ("acceptance_realtime", "60 Hz replay, 60 s, --realtime (SCHED_FIFO)"),
                       ("c_writer", "60 Hz replay, C virtual_device writer, --realtime")):
        a = r.get(key)
        if a:
            rows.append((label + " (byte arrival to pose out)",
                         f"p50 {a['latency_p50_ms']:.2f} ms, p99 {a['latency_p99_ms']:.2f} ms",
                         f"{a['frames']} frames, {a['dropped']} dropped, {a['crc_errors']} CRC errors; "
                         f"goal p99 <= {r['goal_p99_ms']:g} ms {'met' if a['p99_within_goal'] else 'NOT met'}"))
    s = r.get("soak")
    if s:
        acc = s.get("accounting", {})
        mem = s.get("memory", {})
        mem_txt = "; ".join(f"{k} {v}" for k, v in mem.items() if isinstance(v, (int, float)))
        rows.append(("soak: 10 min at 10x with drops, corruption, 2 unplugs", "no crash" if not s["crashed"] else "CRASHED",
                     f"sent {acc.get('sent')} = received {acc.get('received')} + dropped {acc.get('dropped')} "
                     f"(exact: {acc.get('exact')}); {mem_txt}; estimator {s['estimator']}"))
    return rows


def _stream_latency(r: dict) -> list[Row]:
    """Rows of benchmarks/results/stream_latency.json (issue 19: the per-stage breakdown, recorder
    and VMC on, sinks on the loop's thread against the sinks' writer thread, same run)."""
    labels = {"sinks_inline": "sinks on the loop's thread (before)", "sinks_thread": "sinks on the writer thread (now)",
              "sinks_thread_realtime": "sinks on the writer thread, --realtime (SCHED_FIFO)",
              "sinks_thread_int8": "sinks on the writer thread, int8-LSTM model (transpose_online_captured_int8)"}
    goal = r["goal_ms"]
    rows = []
    for name, v in r["summary"].items():
        t = v["total"]
        load = v.get("load_1min") or []
        load_txt = f"load {load[0]:.1f}-{load[1]:.1f}" if load else "load not recorded"
        stages = ", ".join(f"{k} {v[k]['p50_ms']:.2f}/{v[k]['p99_ms']:.2f}" for k in ("decode", "queue", "calibrate",
                                                                                      "infer", "sinks"))
        sent = v.get("sinks_written")
        sent_txt = f"; written by the sinks p50 {sent['p50_ms']:.2f} / p99 {sent['p99_ms']:.2f} ms" if sent else ""
        rows.append((f"60 Hz, recorder + VMC on, {labels.get(name, name)}: byte arrival to pose out",
                     f"p50 {t['p50_ms']:.2f} ms, p99 {t['p99_ms']:.2f} ms, max {t['max_ms']:.2f} ms",
                     f"{load_txt}; stages p50/p99 ms: {stages}{sent_txt}; goal p50 <= {goal['p50']:g} ms, p99 <= "
                     f"{goal['p99']:g} ms {'met' if v['goal_met'] else 'NOT met'}"))
    ratio = r.get("thread_vs_inline")
    if ratio:
        inline, sent = r["summary"]["sinks_inline"]["total"], r["summary"]["sinks_thread"].get("sinks_written")
        sent_txt = (f"; the pose as written by the sinks (VMC datagram sent): p50 {sent['p50_ms'] / inline['p50_ms']:.2f}x,"
                    f" p99 {sent['p99_ms'] / inline['p99_ms']:.2f}x the loop's-thread total") if sent else ""
        rows.append(("writer thread / loop's thread, byte arrival to pose out (same run)",
                     f"p50 {ratio['p50_ms']:.2f}x, p99 {ratio['p99_ms']:.2f}x",
                     f"medians of {len(r['runs']) // max(1, len(r['summary']))} interleaved runs per variant, "
                     f"{r['session']['frames']}-frame sessions ({r['runs'][0]['latency_ms']['total']['count']} "
                     f"after the calibration){sent_txt}"))
    if "sinks_thread_int8" in r["summary"] and "sinks_thread" in r["summary"]:
        a, b = r["summary"]["sinks_thread"], r["summary"]["sinks_thread_int8"]
        rows.append(("int8-LSTM model / default model, sinks on the writer thread (same run)",
                     f"total p50 {b['total']['p50_ms'] / a['total']['p50_ms']:.2f}x, p99 "
                     f"{b['total']['p99_ms'] / a['total']['p99_ms']:.2f}x; infer p50 "
                     f"{b['infer']['p50_ms'] / a['infer']['p50_ms']:.2f}x",
                     "its accuracy against the default model's: models/transpose_online_captured_int8.md"))
    return rows


def _idle(r: dict) -> list[Row]:
    """Rows of benchmarks/results/idle.json (issue 19: what the wait between live frames costs)."""
    load = r.get("load_avg_before") or []
    rows = []
    for c in r["cells"]:
        if c["gap_ms"] == 0:
            continue
        rows.append((f"{c['size']}: matrix-vector burst after {c['gap_ms']:g} ms "
                     f"{ {'sleep': 'sleeping', 'spin': 'spinning'}.get(c['wait'], c['wait'])}",
                     f"{c['ratio_to_back_to_back']:.2f}x back to back", f"p50 {c['burst_p50_ms']:.3f} ms; "
                     f"load {load[0]:.1f} before" if load else f"p50 {c['burst_p50_ms']:.3f} ms"))
    return rows


def _replay(r: dict) -> list[Row]:
    """Rows of benchmarks/results/replay.json (issue 19: offline replay throughput at --speed 0)."""
    med, ratio = r["median_frames_per_s"], r["ratio_to_model_only"]
    load = r.get("load_1min") or []
    load_txt = f"load {load[0]:.1f}-{load[1]:.1f}" if load else "load not recorded"
    labels = {"model_only": "ONNX model alone, 1 thread, frame by frame (ceiling)",
              "pipeline": "Pipeline on a ReplaySource at speed 0, in process, frame by frame (model_batch 1)",
              "model_chunks": f"ONNX chunk companion alone, chunks of {r.get('model_batch')} frames",
              "pipeline_chunked": f"Pipeline on a ReplaySource at speed 0, in process, model_batch "
                                  f"{r.get('model_batch')} (what --speed 0 runs)",
              "cli_quiet": "`poseaug stream --replay --speed 0 --quiet`",
              "cli_status": "`poseaug stream --replay --speed 0` (status line)",
              "cli_record": "`poseaug stream --replay --speed 0 --quiet --record`",
              "model_1thread": "model alone, 1 intra-op thread (again, in the options rotation)", "model_2threads_spin": "model alone, 2 threads spinning",
              "model_2threads_nospin": "model alone, 2 threads not spinning"}
    rows = []
    for name, fps in med.items():
        note = f"{ratio[name]:.2f}x the model alone; {load_txt}"
        if name == "cli_quiet":
            note += f"; goal >= {r['goal_frames_per_s']:,.0f} frames/s {'met' if r['goal_met'] else 'NOT met'}"
        rows.append((labels.get(name, name), f"{fps:,.0f} frames/s", note))
    return rows


def _qemu_device(r: dict) -> list[Row]:
    i, s, q = r["image"], r["stream"], r["qemu"]
    acc = s.get("accounting") or {}
    rs = r.get("resend") or {}
    rows = [
        (f"firmware image, {q['cpu']} ({q['machine']}), -Os, no heap, no floating point",
         f"flash {i['flash_bytes']:,} B, RAM {i['data_bytes'] + i['bss_bytes']:,} B (bss incl. 4 KB stack)",
         f"motion table {i['motion_table_bytes']:,} B; code {i['code_bytes']:,} B = protocol library "
         f"{i['protocol_library_bytes']:,} B + application {i['application_bytes']:,} B"),
        (f"emulated UART to pose out ({s['estimator']}, {s['rate_hz']:.0f} Hz, {s['seconds']:g} s)",
         f"p50 {s['latency_p50_ms']:.2f} ms, p99 {s['latency_p99_ms']:.2f} ms, max {s['latency_max_ms']:.2f} ms",
         f"{s['frames']} frames, {s['dropped']} dropped, {s['crc_errors']} CRC errors; load {s['load_average_1m_before']:.1f} "
         f"before"),
        ("firmware's IMU-frames-sent counter vs frames the host decoded",
         f"{acc.get('firmware_imu_sent')} = {acc.get('host_imu_received')}" if acc else "n/a",
         f"at its status frame seq {acc.get('status_seq')}; exact: {acc.get('exact')}"),
        ("emulated board's clock and delivery", f"{s['device_clock_per_host_s']:.5f} device s per host s",
         f"arrival jitter p50 {s['delivery_jitter_p50_ms']:.2f} ms, p99 {s['delivery_jitter_p99_ms']:.2f} ms"),
        ("QEMU host CPU (one core = 100 %)", f"{s['qemu_cpu_share_streaming'] * 100:.1f} % streaming",
         f"{s['qemu_cpu_share_idle'] * 100:.1f} % idle (1 kHz SysTick wake-ups)"),
    ]
    if rs:
        rows.append((f"start with the first {rs['commands_lost']} commands lost on the way in",
                     f"first sample after {rs['first_sample_after_s']} s",
                     f"{rs['command_resends']} resends, {rs['command_timeouts']} timeouts (resend after 200 ms)"))
    return rows


def _study(r: dict) -> list[Row]:
    """An augmentation study (``poseaug experiment run``): test errors per variant, NoAug absolute,
    the others relative to it with the same seed (mean +- std over seeds)."""
    summary, rows = r["summary"]["test"], []
    base = r["baseline"]
    for v in r["variants"]:
        s = summary.get(v["key"])
        if not s:
            continue
        seeds = f"{s['n']} seed{'s' if s['n'] != 1 else ''}"
        if v["key"] == base:
            a = s["abs"]
            rows.append((f"{v['label']} (baseline)", f"pos {a['pos_cm']['mean']:.2f} cm, ang {a['ang_deg']['mean']:.2f} deg",
                         f"absolute; {seeds}"))
        else:
            rel = s["rel"]
            pm = lambda m: f"{rel[m]['mean']:+.1f} ± {rel[m]['std']:.1f} %" if m in rel else "–"  # noqa: E731
            against = next((x["label"] for x in r["variants"] if x["key"] == v.get("compare_to")), "NoAug")
            rows.append((v["label"], f"pos {pm('pos_cm')}, ang {pm('ang_deg')}", f"vs {against}, same seed; {seeds}"))
    return rows


def _suite(r: dict) -> list[Row]:
    """A study over several basic sets (``poseaug experiment run`` of a suite config): each set's
    rows as :func:`_study`'s, then the reference on its own test split and the costs."""
    rows: list[Row] = []
    for s in r["sets"]:
        if s["status"] != "ran":
            rows.append((s["name"], "not run yet", ""))
            continue
        one = {"summary": {"test": s["summary"]}, "variants": s["variants"], "baseline": s["baseline"]}
        rows += [(f"{s['name']}: {a}", b, c) for a, b, c in _study(one)]
    ref = r.get("reference") or {}
    base = (ref.get("summary") or {}).get("noaug", {}).get("abs", {})
    if base:
        rows.append((f"reference: NoAug on the {ref.get('name', 'reference')} corpus, its own test split",
                     f"pos {base['pos_cm']['mean']:.2f} cm, ang {base['ang_deg']['mean']:.2f} deg", "absolute"))
    else:
        rows.append(("reference", str(ref.get("status", "not run")), str(ref.get("reason") or "")))
    c = r["costs"]
    rows.append(("costs", f"{c['total_cpu_s'] / 3600:.2f} CPU h", f"{c['total_wall_s'] / 3600:.2f} h of units' wall (overlapping)"))
    return rows


def _controls(r: dict) -> list[Row]:
    """Controlled experiments of a study (``benchmarks/prior_controls.py``): each control's change
    against its own NoAug and against the anchor's change with the same seed."""
    rows: list[Row] = []
    for c in r["controls"]:
        if c["status"] != "ran":
            rows.append((c["name"], "not run yet", c["changed"]))
            continue
        b, a = c["vs_baseline"], c["vs_anchor"]
        pm = lambda d, m, u: f"{d[m]['mean']:+.1f} ± {d[m]['std']:.1f}{u}" if d.get(m) else "–"  # noqa: E731
        vs = f"; vs anchor pos {pm(a, 'pos_cm', ' pt')}, ang {pm(a, 'ang_deg', ' pt')}" if a else "; the anchor"
        rows.append((c["name"], f"pos {pm(b, 'pos_cm', ' %')}, ang {pm(b, 'ang_deg', ' %')}",
                     f"vs its NoAug, same seed{vs}; {c['changed']}"))
    return rows


FORMAT_ROWS: dict[str, Callable[[dict], list[Row]]] = {
    "poseaug_stream.experiment_suite_results": _suite,
    "poseaug_stream.study_controls": _controls,
}


def _scaleout(r: dict) -> list[Row]:
    """Rows of benchmarks/results/scaleout.json (issue 19: stage 1 + stage 2 through Ray, 1 worker vs 2)."""
    c, s = r["corpus"], r["settings"]
    load = r.get("load_average_1m_range") or []
    load_txt = f"1-min load {load[0]:.1f}-{load[1]:.1f} on {r['machine']['usable_cores']} cores" if load else "load not recorded"
    rows = [("corpus subset", f"{c['clips']} clips, {c['frames']:,} frames, {c['minutes']:.1f} min",
             f"{c['dataset']} {c['split']} split, evenly spaced; x{s['times']} copies = {c['output_frames']:,} output "
             f"frames, N={s['candidates']}, max_rows {s['max_rows']} per shard, physics {s['physics_qp_solver']}, Ray workers at nice {s.get('ray_worker_niceness', '?')}")]
    for w in ("1", "2"):
        walls = ", ".join(f"{x['wall_s']:.1f}" for x in r["runs"] if str(x["workers"]) == w)
        rows.append((f"stage 1 + stage 2 through Ray, {w} worker{'s' if w != '1' else ''} (1 torch thread each)",
                     f"{r['median_wall_s'][w]:.1f} s median wall",
                     f"runs {walls} s (interleaved); {c['output_frames'] / r['median_wall_s'][w]:,.0f} output frames/s"))
    goal = r["goal"]
    rows.append(("2 workers / 1 worker", f"{r['ratio']:.2f}x",
                 f"pairs {', '.join(f'{x:.2f}' for x in r['pair_ratios'])}; goal >= {goal['ratio_at_least']:g}x "
                 f"{'met' if goal['met'] else 'NOT met'}; {goal.get('note', load_txt)}"))
    d = r["max_abs_diff_1_vs_2_workers"]
    rows.append(("copies of 1 vs 2 workers", f"{d:.1e}", "max abs difference over every array of every file"
                 + (" (bitwise the same files)" if d == 0 else "")))
    return rows


def _fuzz_protocol(r: dict) -> list[Row]:
    t, load = r["totals"], r["load"]
    return [
        ("inputs (seeded)", f"{r['inputs']:,} in {r['streams']:,} streams of {r['inputs_per_stream']}",
         f"{r['valid_crc_mutations']:,} valid-CRC field mutations over {len(r['targets'])} targets (seed {r['seed']})"),
        ("streaming vs vectorised decoder mismatches", str(r["decoder_mismatches"]),
         "frames and counters compared on every stream, random chunking and block sizes"),
        ("uncaught exceptions", str(r["uncaught_exceptions"]), ""),
        ("Pipeline (replay source) streams with unaccounted frames", str(r["pipeline_unaccounted_streams"]),
         f"of {r['pipeline_streams']} streams run through the whole loop"),
        ("frames seen", f"{t['frames_seen']:,}",
         f"delivered {t['frames']:,}, malformed {t['malformed']:,}, CRC {t['crc_errors']:,}, COBS {t['cobs_errors']:,}, "
         f"length {t['length_errors']:,}, version {t['version_errors']:,}, duplicates {t['duplicates']:,}"),
        ("wall time", f"{r['wall_s']:.0f} s ({r['inputs_per_s']:,.0f} inputs/s)",
         f"{load['described']} (quiet: {load['quiet']})"),
    ]


def _training_record(model: str) -> dict | None:
    """The shipped model's training record (``models/<stem>_training.json``, or ``_config.json``
    for the first model), for its budget."""
    stem = Path(model).stem
    for suffix in ("_training.json", "_config.json"):
        path = HERE.parent / "models" / f"{stem}{suffix}"
        if path.is_file():
            return json.loads(path.read_text())
    return None


def _model_cards(r: dict) -> list[Row]:
    rows = []
    for model, results in sorted(r["models"].items()):
        for x in results:
            rows.append((f"{model}: {x['test_set']} test split, IMU noise {x['imu_noise']}",
                         f"SIP {x['sip_deg']:.2f} deg, angular {x['ang_deg']:.2f} deg, positional {x['pos_cm']:.2f} cm",
                         f"{x['sequences']} clips, {x['frames']:,} frames; jitter {x['jitter']:.2f} (truth {x['jitter_gt']:.2f})"))
        record = _training_record(model)
        if record and "cpu_time_s" in record:
            rows.append((f"{model}: training budget", f"{record['cpu_time_s'] / 60:.0f} CPU-min, {record['epochs_run']} epochs",
                         f"wall {record['wall_time_s'] / 60:.0f} min on a shared 2-core machine, 1 torch thread"))
    return rows


def _motion_prior(r: dict) -> list[Row]:
    t, p, d2 = r["test_at_chosen"], r["paper_amass"], r.get("ds2_test_at_chosen")
    rows = [("latent_scale chosen on the ds1 val split", f"{r['chosen_latent_scale_on_val']:g}", "benchmarks/prior_card.py choose()"),
            ("ds1 test (unseen contents), 4x: e_pos / d_pos", f"{t['e_pos_cm']:.2f} / {t['d_pos_cm']:.2f} cm",
             f"paper AMASS {p['e_pos_cm']} / {p['d_pos_cm']} cm; goal <= {r['goal']['e_pos_cm_max']} / >= "
             f"{r['goal']['d_pos_cm_min']} cm {'met' if r['goal_met_on_test'] else 'NOT met'}")]
    if d2:
        rows.append(("ds2 test split (held-out, non-reserved), 4x: e_pos / d_pos",
                     f"{d2['e_pos_cm']:.2f} / {d2['d_pos_cm']:.2f} cm", f"{d2['clips']} clips"))
    training = HERE.parent / "models" / "motion_prior_bandai_ds2_training.json"
    if training.is_file():
        log = json.loads(training.read_text())["log"]
        rows.append(("training budget", f"{sum(e['cpu_time_s'] for e in log) / 60:.0f} CPU-min, {len(log)} epochs",
                     f"wall {sum(e['epoch_time_s'] for e in log) / 60:.0f} min on a shared 2-core machine, 1 torch thread"))
    return rows


def _startup(r: dict) -> list[Row]:
    now, base, ratio, goal, met = r["now"], r["with_torch"], r["ratios_vs_with_torch"], r["goals"], r["goals_met"]
    what = {"first_pose_s": ("process start to the first pose of the default ONNX model", "{:.2f} s"),
            "stream_rss_mb": ("peak RSS of `poseaug stream --replay` (default model, 3 s)", "{:.0f} MB"),
            "help_s": ("`poseaug --help`, process start to exit", "{:.2f} s")}
    return [(label, fmt.format(now[k]) + f" (with torch imported first: {fmt.format(base[k])})",
             f"{ratio[k]:.2f}x the torch baseline; goal < {fmt.format(goal[k])} {'met' if met[k] else 'NOT met'}; "
             f"median of {r['repeats']} processes, load {r['machine']['load_average_1m']:.1f} before")
            for k, (label, fmt) in what.items()]


def _generic(r: dict) -> list[Row]:
    rows = []
    for k, v in sorted(r.items()):
        if k in ("machine", "benchmark", "command"):
            continue
        if isinstance(v, (int, float, str, bool)):
            rows.append((k, str(v), ""))
    return rows


FORMATTERS: dict[str, tuple[str, Callable[[dict], list[Row]], str]] = {
    "protocol.json": ("Wire protocol", _protocol, "python benchmarks/bench_protocol.py"),
    "physics.json": ("PoseAugment stage 2 (physics QP)", _physics, "python benchmarks/bench_physics.py"),
    "bench_physics_qp.json": ("PoseAugment stage 2: per-frame QP solvers (same run, ratios against ProxQP)",
                              _physics_qp, "python benchmarks/bench_physics.py --solvers-only"),
    "onnx.json": ("TransPose ONNX streaming inference", _onnx, "python benchmarks/bench_onnx.py"),
    "stream.json": ("Live streaming (mock device on a pty, shipped ONNX model)", _stream, "python benchmarks/bench_stream.py; python benchmarks/soak_stream.py"),
    "stream_latency.json": ("Live latency per stage (issue 19: 60 Hz, default scheduler, recorder and VMC on)",
                            _stream_latency, "python benchmarks/bench_stream.py --latency"),
    "idle.json": ("What the wait between live frames costs (this machine, plain numpy; issue 19)", _idle,
                  "python benchmarks/bench_idle.py"),
    "replay.json": ("Offline replay throughput (--speed 0, shipped ONNX model)", _replay,
                    "python benchmarks/bench_replay.py"),
    "augment.json": ("PoseAugment stage 1 (VAE generation)", _augment, "python benchmarks/bench_augment.py"),
    "fuzz_protocol.json": ("Wire protocol fuzz run (hostile device)", _fuzz_protocol, "python benchmarks/fuzz_protocol.py"),
    "model_cards.json": ("Shipped pose models, re-scored from the shipped ONNX (model cards)", _model_cards,
                         "python benchmarks/model_cards.py"),
    "motion_prior.json": ("Shipped motion prior: fidelity/diversity on data it never saw (model card)", _motion_prior,
                          "python benchmarks/prior_card.py"),
    "scaleout.json": ("Augmentation scale-out: stage 1 + stage 2 through Ray, 1 worker vs 2 (issue 19)", _scaleout,
                      "python benchmarks/bench_scaleout.py --data BANDAI_DS2_DATASET"),
    "startup.json": ("Start-up of the live side (no torch on the live path)", _startup,
                     "python benchmarks/bench_startup.py"),
    "qemu_device.json": ("Device library on an emulated Cortex-M3 (QEMU mps2-an385, pty UART, shipped ONNX model)",
                         _qemu_device, "python benchmarks/bench_qemu_device.py"),
}


def _machine(m: dict | str) -> str:
    if isinstance(m, str):  # scripts that record only the CPU model
        return m
    keys = ("cpu_model", "cpu", "cores", "usable_cores", "load_average", "python", "numpy", "torch", "torch_threads", "pinocchio", "proxsuite", "platform")
    return ", ".join(f"{k}={m[k]}" for k in keys if k in m)


def build() -> str:
    out = ["# Benchmarks", "",
           "Generated by `python benchmarks/report.py` from `benchmarks/results/*.json`; every ratio is",
           "measured against a baseline in the same run, on the machine named under each table.", ""]
    studies = sorted(RESULTS.glob("experiment_*/results.json"))
    for path in sorted(RESULTS.glob("*.json")) + studies:
        if path.name.endswith("_acceptance.json"):
            continue
        if path in studies:
            title = f"Augmentation study: {path.parent.name} (details: benchmarks/results/{path.parent.name}/results.md)"
            fmt, cmd = _study, "poseaug experiment run ..."
        else:
            title, fmt, cmd = FORMATTERS.get(path.name, (path.stem, _generic, f"see benchmarks/ ({path.name})"))
        try:
            r = json.loads(path.read_text())
            fmt = FORMAT_ROWS.get(r.get("format"), fmt) if isinstance(r, dict) else fmt
            rows = fmt(r)
        except (KeyError, ValueError, TypeError) as exc:
            rows = [("unreadable result", str(exc), "")]
            r = {}
        out += [f"## {title}", "", f"Command: `{r.get('command') or cmd}`", "", "| what | measured | against / note |", "|---|---|---|"]
        out += [f"| {a} | {b} | {c} |" for a, b, c in rows]
        out += ["", f"Machine: {_machine(r.get('machine', {}))}", ""]
    return "\n".join(out)


if __name__ == "__main__":
    atomic_write_text(HERE.parent / "BENCHMARKS.md", build())
    print(f"wrote {HERE.parent / 'BENCHMARKS.md'}")
