"""Run the all-native closed loop (Trajectory, FGDSControllerNative, PSMPlant) in the small
C host ``tools/native_loop.c``: the real-time factor of the FMUs themselves, with no Python
per step. Used by ``tools/bench_cosim.py``; also runs on its own:

    python tools/native_loop.py [--stop-time 10] [--step 1e-3]
"""
from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

import fmpy
from fmpy import extract, read_model_description

HERE = Path(__file__).resolve().parent
FMUS = HERE.parent / "fmus"
FMI_HEADERS = Path(fmpy.__file__).resolve().parent / "c-code"
SIGNALS = ("q_ref", "qd_ref", "qdd_ref", "F_e")


def _joint(name):
    return [f"{name}[{i}]" for i in (1, 2, 3)]


def build_host(out_dir: Path) -> Path:
    exe = out_dir / "native_loop"
    cmd = ["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{FMI_HEADERS}",
           str(HERE / "native_loop.c"), "-o", str(exe), "-ldl"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return exe


def run(stop_time: float = 10.0, step: float = 1e-3, controller: str = "FGDSControllerNative.fmu",
        fmu_dir: Path = FMUS, breakdown: bool = False, plant_params: dict[str, float] | None = None):
    """µs per macro-step and the final plant position of the C-host run (FMUs from
    ``fmu_dir``, Real ``plant_params`` set before initialization); with ``breakdown``, also
    the µs of each doStep (controller, plant, trajectory), timed one by one, as a third
    element."""
    from fgds_fmu.trajectory import SinusoidTrajectory

    with tempfile.TemporaryDirectory(prefix="fgds_native_loop_") as tmp_name:
        tmp = Path(tmp_name)
        lines, vrs = [], {}
        for name, fmu in (("traj", "Trajectory.fmu"), ("ctl", controller), ("plant", "PSMPlant.fmu")):
            md = read_model_description(str(fmu_dir / fmu))
            unzip = Path(extract(str(fmu_dir / fmu), unzipdir=tmp / name))
            so = unzip / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
            lines.append(f"{so} {md.guid} {(unzip / 'resources').as_uri()}")
            vrs[name] = {v.name: v.valueReference for v in md.modelVariables}

        def row(tag, comp, names):
            return f"{tag} {len(names)} " + " ".join(str(vrs[comp][n]) for n in names)

        signals = [n for s in SIGNALS for n in _joint(s)]
        q0 = SinusoidTrajectory().sample(0.0)[0]
        lines += [row("traj_out", "traj", signals), row("ctl_in", "ctl", signals + _joint("q") + _joint("qd")),
                  row("ctl_tau", "ctl", _joint("tau")), row("plant_tau", "plant", _joint("tau")),
                  row("plant_fe", "plant", _joint("F_e")), row("plant_q0", "plant", _joint("q0")),
                  "q0 " + " ".join(repr(float(v)) for v in q0),
                  row("plant_out", "plant", _joint("q") + _joint("qd"))]
        extra = plant_params or {}
        lines.append(f"plant_real {len(extra)} " + " ".join(f"{vrs['plant'][k]} {float(v)!r}" for k, v in extra.items()))
        config = tmp / "loop.cfg"
        config.write_text("\n".join(lines) + "\n")
        exe = build_host(tmp)
        n = int(round(stop_time / step))
        argv = [str(exe), str(config), str(n), repr(step)] + (["breakdown"] if breakdown else [])
        out = subprocess.run(argv, check=True, capture_output=True, text=True).stdout
    values = dict(line.split(" ", 1) for line in out.strip().splitlines())
    us, q_end = float(values["us_per_step"]), [float(v) for v in values["q_end"].split()]
    if breakdown:
        return us, q_end, [float(v) for v in values["us_do_step"].split()]
    return us, q_end


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stop-time", type=float, default=10.0)
    ap.add_argument("--step", type=float, default=1e-3)
    args = ap.parse_args()
    us, q_end = run(args.stop_time, args.step)
    print(f"native closed loop in a C host: {us:.2f} µs per macro-step = {args.step * 1e6 / us:.0f}x real time; "
          f"q(end) = {q_end}")


if __name__ == "__main__":
    main()
