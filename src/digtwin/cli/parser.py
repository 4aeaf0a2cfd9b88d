"""The command line: The argument parser: every command, its options and their help."""

from __future__ import annotations

import argparse

from ..io import ROS2_RATE


from ._common import (_Parser, _SEED, _cycle_options, _float_type, _int_type, _rig_options, _task_options)
from .geometry import _cmd_backward, _cmd_demo, _cmd_forward, _cmd_rig_show, _cmd_statics, _cmd_workspace
from .simulation import _cmd_export_fmu, _cmd_linear, _cmd_simulate
from .planning import _cmd_gui, _cmd_plan
from .dig import _cmd_dig, _cmd_robustness
from .identify import _cmd_identify
from .bench import _cmd_bench
from .sweep import _cmd_sweep
from .verify import _cmd_verify


def _planner_option(p):
    p.add_argument("--planner", choices=("optimal", "thesis"), default="optimal",
                   help="optimal: minimum time under the limits; thesis: the seed's generator")


def _planner_and_controller(p):
    """--planner and --controller of the dig cycle (dig, robustness)."""
    _planner_option(p)
    p.add_argument("--controller", choices=("feedforward", "p", "pressure-feedback", "adaptive", "ilc"),
                   default="feedforward", help="feedforward (the model's flow law inverted, with the P loop), p (the "
                   "seed's), pressure-feedback, adaptive (feedforward with online flow-gain and leak estimates), ilc "
                   "(adaptive, then learning across --cycles)")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__
    p = _Parser(prog="digtwin", description="Digital twin and motion planner for electro-hydraulic "
                                             "excavator arms (after Kerkhof 2007). SI units; lengths "
                                             "may be given as '20 mm'.")
    p.add_argument("--version", action="version", version=f"digtwin {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    rig = sub.add_parser("rig", help="the rig's parameters")
    rsub = rig.add_subparsers(dest="rig_command", required=True, parser_class=_Parser)
    show = rsub.add_parser("show", help="parameter table with units and provenance")
    _rig_options(show)
    show.set_defaults(func=_cmd_rig_show)

    kin = sub.add_parser("kinematics", help="forward and backward kinematics")
    ksub = kin.add_subparsers(dest="kin_command", required=True, parser_class=_Parser)
    fw = ksub.add_parser("forward", help="piston positions -> end-effector L")
    fw.add_argument("--xp", required=True, help="horizontal piston position [m], e.g. 0.02 or '20 mm' or a comma list")
    fw.add_argument("--xm", required=True, help="tilt piston position [m]")
    _rig_options(fw)
    fw.set_defaults(func=_cmd_forward)
    bw = ksub.add_parser("backward", help="end-effector L -> piston positions")
    bw.add_argument("--x", required=True, help="end-effector x [m]")
    bw.add_argument("--y", required=True, help="end-effector y [m]")
    _rig_options(bw)
    bw.set_defaults(func=_cmd_backward)

    st = sub.add_parser("statics", help="static piston forces and dynamic masses at a pose")
    st.add_argument("--xp", required=True, help="horizontal piston position [m]")
    st.add_argument("--xm", required=True, help="tilt piston position [m]")
    st.add_argument("--load", help="load mass in the bucket [kg] (default: the rig's)")
    _rig_options(st)
    st.set_defaults(func=_cmd_statics)

    ws = sub.add_parser("workspace", help="draw the workspace and the rig (PNG and SVG)")
    ws.add_argument("--out", default="out/workspace", help="output folder")
    _rig_options(ws)
    ws.set_defaults(func=_cmd_workspace)

    sim = sub.add_parser("simulate", help="closed-loop simulation of a piston reference")
    sim.add_argument("reference", nargs="?", help="CSV, .mat or Parquet with columns t [s], xp [m], xm [m] "
                                                  "(optional vp, vm, ap, am; CSV units in [brackets]); "
                                                  "a .mat 'ref' matrix [t xp xm] works too")
    sim.add_argument("--step", action="store_true", help="a step of the piston references instead")
    sim.add_argument("--start", metavar="XP,XM", help="step: initial pistons [m] (default the start pose)")
    sim.add_argument("--to", metavar="XP,XM", help="step: final pistons [m]")
    sim.add_argument("--t-step", default=None, help="step: time of the step [s] (default 0.5)")
    sim.add_argument("--duration", default=None, help="step: length of the run [s] (default 3)")
    sim.add_argument("--integrator", choices=("compiled", "scipy"), default="compiled",
                     help="compiled: the numba kernel (fast); scipy: solve_ivp Radau at rtol 1e-9 (the reference)")
    sim.add_argument("--formulation", choices=("two-chamber", "thesis"), default="two-chamber",
                     help="two-chamber: both chamber pressures, cavitation; thesis: the seed's load pressure (2.19)")
    sim.add_argument("--controller", choices=("p", "feedforward", "pressure-feedback", "adaptive"), default="p",
                     help="p: the seed's position loop; feedforward: the model's flow law inverted plus the P loop; "
                          "pressure-feedback: P plus load-pressure feedback designed on the linear model; adaptive: "
                          "feedforward with online flow-gain and leak estimates (default p)")
    sim.add_argument("--sample-time", help="controller sample time [s] (0 = continuous; default the rig's)")
    sim.add_argument("--out", help="folder for simulation.csv/.parquet/.mat, summary.json and figures")
    _rig_options(sim)
    sim.set_defaults(func=_cmd_simulate)

    lin = sub.add_parser("linear", help="transfer functions (2.26), (2.32) and a Bode figure")
    lin.add_argument("--actuator", choices=("horizontal", "tilt"), required=True, help="which actuator")
    lin.add_argument("--xp", help="horizontal piston [m] (default mid-stroke)")
    lin.add_argument("--xm", help="tilt piston [m] (default mid-stroke)")
    lin.add_argument("--out", help="folder for the Bode figure and the coefficients")
    _rig_options(lin)
    lin.set_defaults(func=_cmd_linear)

    pl = sub.add_parser("plan", help="plan a trajectory for a task file (default: the dig task)")
    _task_options(pl, "task TOML file (default: the shipped dig task)",
                  "folder for trajectory.csv/.json/.mat, plan.json and figures", None)
    pl.add_argument("--format", default=None,
                    help="trajectory files to write with --out, a comma list of csv, json, mat, ros2 (a ROS 2 "
                         "trajectory_msgs/JointTrajectory in YAML) (default csv,json,mat)")
    pl.add_argument("--ros2-rate", type=_float_type(*ROS2_RATE, "a rate", "Hz"), default=None,
                    help="ros2: points per second of the JointTrajectory (default 100)")
    pl.set_defaults(func=_cmd_plan)

    rb = sub.add_parser("robustness", help="Monte Carlo: the task on rigs drawn from the parameters' "
                        "uncertainty, the error distribution and what drives it")
    rb.add_argument("--task", help="task TOML file (default: the shipped dig task)")
    rb.add_argument("--runs", type=_int_type(2, 1000000, "a number of runs"), default=100,
                    help="number of sampled rigs (default 100)")
    rb.add_argument("--seed", type=_SEED, default=0, help="seed of the sampling (default 0)")
    rb.add_argument("--spread", metavar="FILE", help="uncertainty TOML ([spread] name = rel_sd); default "
                    "the shipped one (data/uncertainty.toml)")
    _planner_and_controller(rb)
    _cycle_options(rb)
    rb.add_argument("--soil", choices=("none", "fee"), default="none",
                    help="none: digging in air; fee: the Fundamental Earthmoving Equation with the task's [soil]")
    rb.add_argument("--out", help="folder for runs.csv, robustness.json and the figure")
    _rig_options(rb)
    rb.set_defaults(func=_cmd_robustness)

    gu = sub.add_parser("gui", help="the trajectory toolbox in a window: edit setpoints, plan, simulate, save")
    _task_options(gu, "task TOML file to start from (default: the shipped dig task)",
                  "folder the Save button writes to", "out/gui")
    gu.set_defaults(func=_cmd_gui)

    dg = sub.add_parser("dig", help="the autonomous dig cycle end to end: plan, simulate, report")
    dg.add_argument("--out", default="out/dig", help="output folder")
    dg.add_argument("--task", help="task TOML file (default: the shipped dig task)")
    _planner_and_controller(dg)
    _cycle_options(dg)
    dg.add_argument("--learned", metavar="FILE", help="ilc: start from the learned feedforward in FILE (if it "
                    "exists) and write what was learned back to it")
    dg.add_argument("--formulation", choices=("two-chamber", "thesis"), default="two-chamber",
                    help="two-chamber: both chamber pressures, cavitation; thesis: the seed's load pressure (2.19)")
    dg.add_argument("--soil", choices=("none", "fee"), default="none",
                    help="soil-tool interaction: none, or the Fundamental Earthmoving Equation with "
                         "the task's [soil] (default soil if the task has none)")
    _rig_options(dg)
    dg.set_defaults(func=_cmd_dig)

    ide = sub.add_parser("identify", help="identification: closed-loop FRF and fit, friction (constant "
                         "speed or breakaway), flow gain")
    ide.add_argument("experiment", choices=("frf", "friction", "breakaway", "flow", "all"),
                     help="one experiment, or all of them (both actuators unless --actuator)")
    ide.add_argument("--actuator", choices=("horizontal", "tilt"),
                     help="which actuator (identify all: both when left out)")
    ide.add_argument("--simulate", action="store_true", help="run the virtual experiment on the model")
    ide.add_argument("--from-csv", "--from", dest="from_csv", metavar="FILE",
                     help="a measured record: CSV (a header 'name [unit]', any unit digtwin knows: t [ms], "
                          "x [mm], dp [bar]...), MATLAB .mat or Parquet. Columns: frf t, w, u, y (e, x_other "
                          "optional); friction t, x, v_ref, dp (x_other); breakaway t, x, i, dp (x_other); "
                          "flow t, x, dp. For 'all' a folder of {experiment}_{actuator}.csv")
    ide.add_argument("--delay", metavar="SECONDS|estimate",
                     help="FRF: a pure delay in the loop (computation, logger), declared ('2 ms') or "
                          "'estimate'd by the fit")
    ide.add_argument("--fit-valve", action="store_true",
                     help="FRF: fit the servovalve's natural frequency instead of taking the rig file's")
    ide.add_argument("--hold", metavar="SECONDS",
                     help="FRF: the controller's hold time (default: the record's own sample time)")
    ide.add_argument("--at", metavar="XP,XM",
                     help="FRF: the pose the record was taken at [m] (default: from its y and x_other); with "
                          "--simulate the pose the virtual FRF is run at (default: the centre position, 4.2.1)")
    ide.add_argument("--snr", type=_float_type(0.0, 200.0, "a signal-to-noise ratio", "dB", open_lo=True), default=None,
                     help="simulated sensor noise: signal-to-noise ratio, dB > 0 (default per experiment: "
                          "FRF 40, friction, breakaway and flow 40)")
    ide.add_argument("--seed", type=_SEED, default=None, help="seed of the simulated noise (default 0)")
    ide.add_argument("--out", help="folder for the record, the results and the figures")
    ide.add_argument("--write-rig", metavar="FILE", help="write the estimates into a rig TOML override file")
    ide.add_argument("--write-spread", metavar="FILE", help="write the estimates' 95 %% intervals as relative "
                     "standard deviations into an uncertainty file for 'digtwin robustness'")
    _rig_options(ide)
    ide.set_defaults(func=_cmd_identify)

    bench = sub.add_parser("bench", help="benchmarks (ratios against a baseline in the same run)")
    bench.add_argument("name", choices=("sim", "plan", "identify", "learn", "sweep", "all"), metavar="BENCHMARK",
                       help="sim, plan, identify, learn, sweep or all. sim: the closed loop against SciPy; plan: the planners against TOPP-RA; identify: "
                            "FRF and friction estimation; learn: ILC and adaptation per cycle; sweep: dig cycles per hour "
                            "through sweep on Dask; all")
    bench.add_argument("--out", default="out/bench", help="folder for the JSON results")
    bench.add_argument("--quick", action="store_true", help="fewer repeats (and a shorter SciPy run, 4 random tasks, 256 sweep points)")
    bench.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    bench.set_defaults(func=_cmd_bench)

    ex = sub.add_parser("export", help="the rig for other tools: an FMI 2.0 co-simulation FMU")
    exs = ex.add_subparsers(dest="export_command", required=True, parser_class=_Parser)
    fm = exs.add_parser("fmu", help="an FMI 2.0 co-simulation FMU of the rig (for Simulink, Dymola, "
                        "OpenModelica, FMPy...): inputs the valve currents or the piston references")
    fm.add_argument("--inputs", choices=("currents", "references"), default="currents",
                    help="currents: the two valve currents [A] drive the plant; references: piston references [m] "
                         "with the rig's P controller inside")
    fm.add_argument("--out", default="out/fmu", help="output folder (rig.fmu, rig.toml, ...)")
    _rig_options(fm)
    fm.set_defaults(func=_cmd_export_fmu)

    sw = sub.add_parser("sweep", help="a design sweep: the task planned and run at every point of a grid or a "
                        "Latin hypercube over rig parameters and task limits; Parquet rows, figures, a report; "
                        "resumable; serial or on Dask")
    sw.add_argument("--set", metavar="KEY=START:STOP:N", action="append",
                    help="a grid axis: N values from START to STOP (units as 'rig show' lists them, or with a "
                         "unit: 'supply.pressure=50 bar:90 bar:5'); KEY=VALUE without a range is a fixed override; "
                         "repeatable; task limits as limits.horizontal.velocity etc.")
    sw.add_argument("--lhs", type=_int_type(1, 10 ** 6, "a number of points"),
                    help="a Latin hypercube of N points over the --range options instead of a grid")
    sw.add_argument("--range", metavar="KEY=LO:HI", action="append", help="with --lhs: a parameter's range")
    sw.add_argument("--seed", type=_SEED, default=None, help="seed of the Latin hypercube (default 0)")
    sw.add_argument("--task", metavar="FILE", help="task TOML file (default: the shipped dig task)")
    _planner_option(sw)
    sw.add_argument("--controller", choices=("feedforward", "p", "pressure-feedback"), default="feedforward",
                    help="designed on each point's own rig")
    sw.add_argument("--workers", type=_int_type(1, 1024, "a number of worker processes"),
                    help="run on a Dask LocalCluster of N worker processes")
    sw.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on an existing Dask cluster")
    sw.add_argument("--chunk", type=_int_type(1, 100000, "a number of points"), default=16,
                    help="points per task sent to a worker (amortises the scheduler's overhead)")
    sw.add_argument("--out", default="out/sweep", help="output folder (sweep.parquet, figures, report.html); "
                    "the same sweep into the same folder computes only the missing rows")
    sw.add_argument("--rig", metavar="FILE", help="rig TOML file read on top of the default rig")
    sw.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    sw.set_defaults(func=_cmd_sweep)

    demo = sub.add_parser("demo", help="the rig at a glance: its summary and the workspace figure "
                          "(make demo runs 'digtwin dig')")
    demo.add_argument("--out", default="out/rig", help="output folder")
    _rig_options(demo)
    demo.set_defaults(func=_cmd_demo)

    ve = sub.add_parser("verify", help="whether an output folder holds the complete set its manifest lists "
                        "(exit 0), or not (exit 1, and why)")
    ve.add_argument("folder", metavar="FOLDER", help="an output folder (--out of an earlier command)")
    ve.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    ve.set_defaults(func=_cmd_verify)
    return p
