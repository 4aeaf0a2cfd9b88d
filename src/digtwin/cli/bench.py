"""The command line: bench."""

from __future__ import annotations

import sys
from pathlib import Path


from ._common import (_emit)


_QUICK = {"sim": {"repeats": 3, "scipy_seconds": 4.0}, "plan": {"repeats": 3, "random_count": 4},
          "identify": {"repeats": 2}, "learn": {"repeats": 3}, "sweep": {"points": 256, "repeats": 2}}


def _cmd_bench(args):
    from ..bench import BENCHMARKS
    from ..io import write_json
    names = list(BENCHMARKS) if args.name == "all" else [args.name]
    results = {}
    for name in names:
        # --quick: fewer repeats (and a shorter SciPy run, fewer random tasks, fewer sweep points)
        kwargs = _QUICK[name] if args.quick else {}
        results[name] = BENCHMARKS[name](progress=lambda m: sys.stderr.write(f"bench {name}: {_shown(m)}\n"),
                                         **kwargs)
        path = write_json(Path(args.out) / f"{name}.json", results[name])
        results[name]["file"] = str(path)
    lines = []
    for name, r in results.items():
        if name == "sim":
            c, sc = r["compiled"], r["scipy"]
            lines += [f"sim: 40 s dig-like run at {r['run']['controller_rate_Hz']:.0f} Hz, {r['run']['integrator']}",
                      f"  compiled: {c['wall_s_median'] * 1e3:.1f} ms -> {c['realtime_factor_median']:.0f}x real time "
                      f"(best {c['realtime_factor_best']:.0f}x; kernel alone {c['kernel_realtime_factor_median']:.0f}x)",
                      f"  scipy reference: {sc['realtime_factor']:.2f}x real time over {sc['simulated_s']:.0f} s; "
                      f"compiled / scipy = {r['ratio_compiled_over_scipy']:.0f}",
                      f"  max piston difference compiled vs scipy: {r['max_piston_difference_m'] * 1e3:.2e} mm",
                      f"  compile: {r['compile']['first_run_empty_cache_s']:.1f} s from an empty cache, "
                      f"{r['compile']['first_run_with_cache_s']:.2f} s with the cache",
                      f"  memory: {r['memory']['peak_traced_MB']:.1f} MB peak",
                      f"  wrote {r['file']}"]
        if name == "plan":
            lines += ["plan: the dig task, default limits",
                      f"  thesis {r['thesis']['duration_s']:.2f} s, optimal {r['optimal']['duration_s']:.2f} s "
                      f"({100 * r['optimal_shorter_than_thesis']:.1f} % shorter)",
                      f"  TOPP-RA (velocity + acceleration only) {r['toppra']['duration_s']:.2f} s; optimal is "
                      f"{100 * r['optimal_longer_than_toppra']:.2f} % longer while holding the jerk limit, "
                      f"{100 * r['optimal_nojerk_longer_than_toppra']:.1f} % with a jerk limit that cannot bind",
                      f"  jerk-limited reference (CasADi + IPOPT, verified) {r['jerk_reference']['duration_s']:.3f} s; "
                      f"optimal is {r['optimal_over_jerk_reference']:.4f}x it",
                      f"  {len(r['third_order']['tasks'])} smooth random tasks: optimal / jerk-limited reference median "
                      f"{r['third_order']['median_over_reference']:.4f}, worst {r['third_order']['worst_over_reference']:.4f} "
                      f"(targets 1.005, 1.02); jerk not binding: optimal / TOPP-RA median "
                      f"{r['third_order']['nojerk_median_over_toppra']:.4f}, worst "
                      f"{r['third_order']['nojerk_worst_over_toppra']:.4f} (target 1.01)",
                      *[f"  {name}: {c['duration_s']:.2f} s ({c['corners_rounded']} corners rounded, "
                        f"{c['corners_stopped']} stopped at, within {c['max_deviation_m'] * 1e3:.3g} mm); TOPP-RA "
                        f"stopping at the corners {c['toppra_stopping_s']:.2f} s, on the rounded path "
                        f"{c['toppra_rounded_s']:.2f} s"
                        + (f"; jerk-limited reference stopping {c['jerk_reference_stopping_s']:.2f} s"
                           if c.get("jerk_reference_stopping_s") else "")
                        + f"; planned in {c['compute_s'] * 1e3:.0f} ms (TOPP-RA stopping "
                        f"{c['toppra_stopping_compute_s'] * 1e3:.0f} ms)"
                        for name, c in r["corners"].items()],
                      f"  compute: optimal {r['optimal']['compute_s_median'] * 1e3:.1f} ms, thesis "
                      f"{r['thesis']['compute_s_median'] * 1e3:.1f} ms, TOPP-RA "
                      f"{r['toppra']['compute_s_median'] * 1e3:.1f} ms (optimal / TOPP-RA "
                      f"{r['compute_ratio_optimal_over_toppra']:.2f}; target 0.5)",
                      f"  50 setpoints on an ellipse: {r['ellipse_50_setpoints']['duration_s']:.3f} s (TOPP-RA "
                      f"{r['ellipse_50_setpoints']['toppra_duration_s']:.3f} s), planned in "
                      f"{r['ellipse_50_setpoints']['compute_s_median'] * 1e3:.1f} ms (target 50 ms; TOPP-RA "
                      f"{r['ellipse_50_setpoints']['toppra_compute_s_median'] * 1e3:.0f} ms)",
                      f"  wrote {r['file']}"]
        if name == "identify":
            lines += ["identify: closed-loop FRF of the tilt actuator, 60 s at 1 kHz, 20 dB",
                      f"  estimate + fit: {r['estimate_and_fit_s_median'] * 1e3:.1f} ms; the virtual experiment "
                      f"(two 60 s closed-loop runs): {r['experiment_s_median']:.2f} s "
                      f"({r['experiment_realtime_factor']:.0f}x real time)",
                      f"  breakaway tests (16 ramps, {r['breakaway']['record_s']:.0f} s, LuGre plant): "
                      f"{r['breakaway']['experiment_s_median']:.2f} s "
                      f"({r['breakaway']['experiment_realtime_factor']:.0f}x real time); estimate "
                      f"{r['breakaway']['estimate_s_median'] * 1e3:.1f} ms",
                      f"  wrote {r['file']}"]
        if name == "sweep":
            lines += [f"sweep: {r['points']} dig cycles ({r['cycle_s']:.2f} s each) sharing one plan, {r['cores']} cores",
                      f"  sweep --workers 2: {r['sweep_2_workers_cycles_per_hour']:,.0f} cycles/hour "
                      f"(1 worker: {r['sweep_1_workers_cycles_per_hour']:,.0f}; scaling 1 -> 2 workers "
                      f"{r['scaling_1_to_2_workers']:.2f}x)",
                      f"  serial per-run path (simulate, full records): {r['serial_cycles_per_hour']:,.0f} cycles/hour; "
                      f"the sweep is {r['sweep_2_workers_over_serial']:.1f}x that",
                      f"  batch kernel alone, one core: {r['kernel_cycles_per_hour_per_core']:,.0f} cycles/hour "
                      f"({r['kernel_per_cycle_one_core_s'] * 1e3:.1f} ms per cycle)",
                      f"  this machine's own ceiling, the kernel alone in 1 and 2 worker processes at once: "
                      f"{r['kernel_1_process_cycles_per_hour']:,.0f} and {r['kernel_2_processes_cycles_per_hour']:,.0f} "
                      f"cycles/hour ({r['machine_scaling_1_to_2_processes']:.2f}x); the sweep's scaling is "
                      f"{100 * r['scaling_over_machine']:.0f} % of it",
                      f"  wrote {r['file']}"]
        if name == "learn":
            lines += [f"learn: the dig cycle ({r['cycle_s']:.2f} s, {r['samples']} samples per axis)",
                      f"  ILC update {r['ilc_update_s_median'] * 1e3:.1f} ms against the cycle's simulation "
                      f"{r['simulation_s_median'] * 1e3:.1f} ms: {r['ilc_update_per_simulation']:.2f} of it",
                      f"  online adaptation adds {100 * r['adaptation_overhead_per_simulation']:.0f} % to the simulation "
                      f"({r['adaptive_simulation_s_median'] * 1e3:.1f} ms); ILC design "
                      f"{r['design_s_median'] * 1e3:.1f} ms, once per session",
                      f"  wrote {r['file']}"]
    _emit(args, results, "\n".join(lines))


def _shown(message) -> str:
    """A benchmark's progress as a line: its text, or a fraction done as a percentage."""
    if isinstance(message, (int, float)) and not isinstance(message, bool):
        return f"{100.0 * message:.0f} % done"
    return str(message)
