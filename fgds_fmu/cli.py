"""The ``fgds`` command line. Every subcommand is a few lines over library functions.

Errors in arguments or input print one line (``fgds <command>: error: ...``) and exit 2;
a run that fails on bad data exits 1 with one line; nothing prints a traceback.
"""
from __future__ import annotations

import argparse
import json
import sys


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error instead of usage + error."""

    def error(self, message):  # noqa: D401 - argparse hook
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (v > 0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return v


def _fmt_row(label: str, xyz: dict) -> str:
    return f"{label:<22}" + "".join(f"{xyz[a]:>11.5f}" for a in "xyz")


def cmd_simulate(args) -> int:
    from .control import make_controller
    from .model import PSMPlant, PlantParams
    from .sim import simulate
    from .trajectory import make_trajectory

    plant = PSMPlant(PlantParams(mass_scale=args.mass_scale, friction_scale=args.friction_scale,
                                 disturbance_amplitude=args.disturbance))
    ctl = make_controller(args.controller, period=args.period)
    result = simulate(ctl, plant, make_trajectory(args.trajectory), args.duration, args.period)
    rms = result.rms_tip_error()
    print(f"{args.controller}: {len(result.data)} steps of {args.period * 1e3:g} ms; "
          f"RMS tip error X/Y/Z = {rms[0]:.5f} {rms[1]:.5f} {rms[2]:.5f} m; "
          f"peak |tau| = " + " ".join(f"{v:.3f}" for v in result.peak_effort()))
    if args.out:
        result.write_csv(args.out)
        print(f"wrote {args.out}")
    if args.plot:
        from .plotting import plot_run

        plot_run(result, args.plot)
        print(f"wrote {args.plot}")
    return 0


def cmd_table2(args) -> int:
    from .scenario import Scenario, table2

    res = table2(Scenario(duration=args.duration))
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"RMS Cartesian tool-tip error (m), default scenario: {args.duration:g} s, 1 kHz")
    print(f"{'':<22}{'X':>11}{'Y':>11}{'Z':>11}")
    print(_fmt_row("paper Case I  (CTM)", res["paper"]["ctm"]))
    print(_fmt_row("paper Case II (FGDC)", res["paper"]["fgds"]))
    print(_fmt_row("this run CTM", res["ctm"]))
    print(_fmt_row("this run FGDS", res["fgds"]))
    r = res["ratio_ctm_over_fgds"]
    print(f"{'CTM / FGDS':<22}" + "".join(f"{r[a]:>10.1f}x" for a in "xyz")
          + f"   (paper: {0.0160 / 0.0041:.1f}x {0.0022 / 0.0002:.0f}x {0.0342 / 0.0044:.1f}x)")
    peak = res["peak_effort"]["fgds"]
    print("FGDS peak |tau|: " + ", ".join(f"{p:.3f}/{m:.3f}" for p, m in zip(peak, res["effort_max"]))
          + " (N·m, N·m, N; of the limit)")
    k1 = res["fgds_k1_range"]
    print("FGDS K1 range [1/s]: " + ", ".join(f"{a:.2f}..{b:.2f}" for a, b in zip(k1["min"], k1["max"]))
          + f"; Theorem 1 min margin zeta = {res['fgds_theorem1_min_margin']:.3f} 1/s (> 0)")
    return 0


def cmd_build_fmus(args) -> int:
    from .cosim.release import build_all

    for path in build_all(args.out_dir):
        print(f"built {path}")
    return 0


def cmd_cosim(args) -> int:
    from pathlib import Path

    from .cosim.closed_loop import FMU_DIR, as_sim_result, parameter_value, psm_system, record_closed_loop
    from .model.kinematics import TOOL_OFFSET_DEFAULT
    from .trajectory import SinusoidTrajectory

    if args.ssp and (args.controller or args.plant):
        raise ValueError("give either --ssp or --controller/--plant, not both")
    if args.ssp:
        from .cosim import CoSimulation

        sim = CoSimulation.from_ssp(args.ssp, record="none")
        source = args.ssp
    else:
        if not (args.controller and args.plant):
            raise ValueError("give --ssp FILE, or --controller FMU and --plant FMU")
        q0 = SinusoidTrajectory().sample(0.0)[0]
        sim = psm_system(Path(args.controller), Path(args.plant), Path(args.trajectory or FMU_DIR / "Trajectory.fmu"),
                         plant_params={f"q0[{i + 1}]": float(v) for i, v in enumerate(q0)},
                         controller_params={"period": args.step})
        source = f"{args.controller} + {args.plant}"
    loop = {"trajectory", "controller", "plant"} <= set(sim.components)
    if loop and args.ssp:
        record_closed_loop(sim)
    elif args.ssp:
        sim.record_connected()
    raw = sim.run(stop_time=args.stop_time, step=args.step)
    tau2 = parameter_value(sim, "controller", "tau2") if loop and "tau2" in sim.components["controller"].variables \
        else None
    result = as_sim_result(raw, Path(sim.components["controller"].path).stem, TOOL_OFFSET_DEFAULT, tau2) \
        if loop else raw
    line = f"co-simulated {source}: {len(raw.data)} steps of {args.step * 1e3:g} ms, order {' -> '.join(raw.meta['order'])}"
    if loop:
        rms = result.rms_tip_error()
        line += f"; RMS tip error X/Y/Z = {rms[0]:.5f} {rms[1]:.5f} {rms[2]:.5f} m"
    print(line)
    if args.out:
        result.write_csv(args.out)
        print(f"wrote {args.out}")
    if args.plot:
        if not loop:
            raise ValueError("--plot needs a trajectory/controller/plant system")
        from .plotting import plot_run

        plot_run(result, args.plot)
        print(f"wrote {args.plot}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="fgds", description="Fuzzy Gain Dynamic Surface control of the da Vinci PSM (joints 1-3).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("simulate", help="closed-loop run of one controller (pure Python)",
                       description="Run one controller against the true PSM plant and report the tracking.")
    s.add_argument("--controller", choices=("fgds", "ctm", "pid"), default="fgds")
    s.add_argument("--duration", type=_positive_float, default=10.0, help="s (default 10)")
    s.add_argument("--period", type=_positive_float, default=1e-3, help="control period, s (default 0.001)")
    s.add_argument("--trajectory", choices=("sine", "p2p"), default="sine")
    s.add_argument("--mass-scale", type=_positive_float, default=1.0, help="plant masses × this")
    s.add_argument("--friction-scale", type=float, default=1.0, help="plant friction × this (>= 0)")
    s.add_argument("--disturbance", type=float, default=0.0, help="external disturbance amplitude × this")
    s.add_argument("--out", help="write the run as CSV (header: name [unit])")
    s.add_argument("--plot", help="write a figure (PNG/PDF/SVG) like the paper's Figs. 3-9")
    s.set_defaults(func=cmd_simulate)

    t = sub.add_parser("table2", help="the paper's Table II: CTM vs FGDS RMS tip errors",
                       description="Run Case I (CTM) and Case II (FGDS) on the default scenario.")
    t.add_argument("--duration", type=_positive_float, default=10.0, help="s (default 10)")
    t.add_argument("--json", action="store_true", help="print JSON instead of a table")
    t.set_defaults(func=cmd_table2)

    c = sub.add_parser("cosim", help="co-simulate the FMUs (an SSP, or controller + plant FMUs) with our master",
                       description="Fixed-step Gauss-Seidel co-simulation on fmpy. Results as CSV with units.")
    c.add_argument("--ssp", help="an SSP 1.0 file, e.g. fmus/PSM_FGDS.ssp")
    c.add_argument("--controller", help="a controller FMU (with --plant)")
    c.add_argument("--plant", help="a plant FMU (with --controller)")
    c.add_argument("--trajectory", help="a trajectory FMU (default fmus/Trajectory.fmu)")
    c.add_argument("--stop-time", type=_positive_float, default=10.0, help="s (default 10)")
    c.add_argument("--step", type=_positive_float, default=1e-3, help="communication step, s (default 0.001)")
    c.add_argument("--out", help="write the recorded variables as CSV (header: name [unit])")
    c.add_argument("--plot", help="write a figure of the closed loop")
    c.set_defaults(func=cmd_cosim)

    b = sub.add_parser("build-fmus", help="rebuild every FMU and SSP from the sources",
                       description="Build PSMPlant, Trajectory, the controller FMUs and the SSP files.")
    b.add_argument("--out-dir", default=None, help="default: fmus/ of this checkout")
    b.set_defaults(func=cmd_build_fmus)

    from .hil.cli import add_commands as add_hil_commands
    from .sweep.cli import add_commands as add_sweep_commands

    add_sweep_commands(sub)
    add_hil_commands(sub)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError, RuntimeError) as exc:  # CoSimError is a RuntimeError
        print(f"fgds {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"fgds {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
