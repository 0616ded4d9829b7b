#!/usr/bin/env python3
"""Generate ``modelica/PSM.mo``: the PSM plant (joints 1-3) as a Modelica package.

The rigid-body equations are derived here symbolically (sympy, Euler-Lagrange) from the
same structure as :mod:`fgds_fmu.model.rigid_body` — the modified-DH frames of PSM.json,
the yaw and pitch bodies, the carriage on the insertion axis and the counterweight
sliding opposite to it — with every inertial parameter kept symbolic, so the Modelica
model exposes them as parameters. Friction, springs, end stops, saturation and the
disturbance are written as in :mod:`fgds_fmu.model.plant`; defaults come from
:mod:`fgds_fmu.model.parameters`.

    python tools/gen_modelica.py            # rewrite modelica/PSM.mo
    python tools/gen_modelica.py --check    # exit 1 if modelica/PSM.mo is stale

``tests/test_modelica.py`` runs the check and simulates the generated model with rumoca.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import sympy as sp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fgds_fmu.model.kinematics import DH_ROWS, EFFORT_MAX, Q_MAX, Q_MIN, TOOL_OFFSET_DEFAULT  # noqa: E402
from fgds_fmu.model.parameters import (  # noqa: E402
    GRAVITY, TRUE_INERTIA, DisturbanceParams, FrictionParams, HardStopParams, SpringParams)
from fgds_fmu.units import EFFORT  # noqa: E402

OUT = ROOT / "modelica" / "PSM.mo"
BODIES = ("yaw", "pitch", "carriage", "counterweight")
INERTIA_KEYS = ("xx", "xy", "xz", "yy", "yz", "zz")


#: Effort units of the three joints as Modelica writes them ("N.m"), from the one units table.
_EFFORT = ", ".join(EFFORT)

def _mdh(alpha, a, theta, d):
    ca, sa, ct, st = sp.cos(alpha), sp.sin(alpha), sp.cos(theta), sp.sin(theta)
    return sp.Matrix([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1]])


def _exact(x: float):
    """±pi/2 as the exact symbol (so cos(pi/2) is 0), other values as Rationals-free floats."""
    for k in (-1, 1):
        if abs(x - k * float(sp.pi) / 2) < 1e-12:
            return k * sp.pi / 2
    return sp.Float(x)


def derive():
    """Symbolic M(q), V(q, q̇), G(q), U(q) in terms of q, q̇ and the body parameters."""
    q = sp.symbols("q1:4")
    qd = sp.symbols("qd1:4")
    g = sp.Symbol("g")
    cw_com, car_com = sp.Symbol("counterweight_com"), sp.Symbol("carriage_com")
    (a1, l1, o1, _), (a2, l2, o2, _), (a3, l3, o3, _) = DH_ROWS
    t1 = _mdh(_exact(a1), l1, q[0] + _exact(o1), 0)
    t2 = t1 * _mdh(_exact(a2), l2, q[1] + _exact(o2), 0)
    t3 = t2 * _mdh(_exact(a3), l3, 0, q[2] + o3)
    t3 = t3 * _mdh(0, 0, 0, car_com)
    t4 = t2 * _mdh(_exact(a3), l3, 0, cw_com - q[2])  # counterweight: q4 = -q3
    frames = {"yaw": t1, "pitch": t2, "carriage": t3, "counterweight": t4}
    # Angular velocity columns: yaw body turns with q1 about z1; the others with q1, q2.
    z1, z2 = t1[:3, 2], t2[:3, 2]
    jw = {"yaw": sp.Matrix.hstack(z1, sp.zeros(3, 2)),
          "pitch": sp.Matrix.hstack(z1, z2, sp.zeros(3, 1))}
    jw["carriage"] = jw["counterweight"] = jw["pitch"]
    m_mat = sp.zeros(3, 3)
    potential = 0
    params = {}
    for name in BODIES:
        # m_* and I_* are the scaled (effective) values; the coms are the parameters.
        m = sp.Symbol(f"m_{name}")
        c = sp.Matrix(sp.symbols(f"{name}_c1:4"))
        ixx, ixy, ixz, iyy, iyz, izz = sp.symbols([f"I_{name}_{k}" for k in INERTIA_KEYS])
        inertia = sp.Matrix([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        params[name] = (m, c, (ixx, ixy, ixz, iyy, iyz, izz))
        t = frames[name]
        rot, org = t[:3, :3], t[:3, 3]
        p = org + rot * c
        jv = p.jacobian(q)
        m_mat += m * jv.T * jv + jw[name].T * rot * inertia * rot.T * jw[name]
        potential += m * g * p[2]
    m_mat = m_mat.applyfunc(sp.expand)
    grav = sp.Matrix([sp.diff(potential, qi) for qi in q])
    # Coriolis/centrifugal vector from the Christoffel symbols of M.
    dm = [m_mat.diff(qk) for qk in q]
    v = sp.zeros(3, 1)
    for i in range(3):
        v[i] = sum(sp.Rational(1, 2) * (dm[k][i, j] + dm[j][i, k] - dm[i][j, k]) * qd[j] * qd[k]
                   for j in range(3) for k in range(3))
    return q, qd, m_mat, v, grav, potential, params


def _mo(expr) -> str:
    """A sympy expression as Modelica text (q1 → q[1], qd1 → qd[1], ** → ^)."""
    text = sp.sstr(expr, full_prec=True).replace("**", "^")
    for i in (1, 2, 3):
        text = text.replace(f"qd{i}", f"qd[{i}]").replace(f"q{i}", f"q[{i}]")
    return text


def _vec(values) -> str:
    return "{" + ", ".join(repr(float(v)) for v in values) + "}"


def generate() -> str:
    q, qd, m_mat, v, grav, potential, params = derive()
    exprs = [m_mat[i, j] for i in range(3) for j in range(i, 3)] + list(v) + list(grav) + [potential]
    subs, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("w"), optimizations="basic")
    n_m = 6
    m_entries = reduced[:n_m]
    v_entries, g_entries, u_entry = reduced[n_m:n_m + 3], reduced[n_m + 3:n_m + 6], reduced[-1]
    fr, sprg, stops, dist = FrictionParams(), SpringParams(), HardStopParams(), DisturbanceParams()
    body_params = []
    for name in BODIES:
        body = getattr(TRUE_INERTIA, name)
        body_params.append(f'  parameter Real {name}_m(unit="kg") = {body.mass!r} "mass of the {name} body";')
        for k, cval in enumerate(body.com):
            body_params.append(f'  parameter Real {name}_c{k + 1}(unit="m") = {float(cval)!r} '
                               f'"centre of mass of the {name} body, {"xyz"[k]} in its frame";')
        inertia = body.inertia
        idx = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
        for key, (r, c) in zip(INERTIA_KEYS, idx):
            body_params.append(f'  parameter Real {name}_I{key}(unit="kg.m2") = {float(inertia[r][c])!r} '
                               f'"inertia of the {name} body about its centre of mass, {key}";')
    lines = []
    lines.append("within ;")
    lines.append('package PSM "da Vinci PSM joints 1-3 (yaw, pitch, insertion): the fgds-fmu plant"')
    lines.append('  model Plant "True PSM plant: rigid body + friction + springs + end stops + saturation"')
    lines.append("    // Generated by tools/gen_modelica.py from fgds_fmu/model; do not edit by hand.")
    lines.append("    // H(q)*der(qd) + V(q,qd) + G(q) + tau_k(q) + tau_stop + tau_f(qd) + J'*F_e + F~(t) = sat(tau)")
    lines.append(f'    input Real tau[3](each start=0.0) "commanded joint effort ({_EFFORT})";')
    lines.append('    input Real F_e[3](each start=0.0, each unit="N") "contact force at the tool tip, RCM frame";')
    lines.append('    output Real q[3](start=q0, each fixed=true) "joint position (rad, rad, m)";')
    lines.append('    output Real qd[3](start=qd0, each fixed=true) "joint velocity (rad/s, rad/s, m/s)";')
    lines.append('    output Real x_tip[3](each unit="m") "tool-tip position, RCM frame";')
    lines.append('    output Real E_mech(unit="J") "kinetic + gravity + spring + end-stop energy";')
    lines.append('    output Real tau_friction[3] "friction effort";')
    lines.append('    output Real tau_applied[3] "effort after actuator saturation";')
    lines.append('    parameter Real q0[3] = {0.0, 0.0, 0.12} "initial position";')
    lines.append('    parameter Real qd0[3] = {0.0, 0.0, 0.0} "initial velocity";')
    lines.append('    parameter Real mass_scale = 1.0 "all masses and inertias x this";')
    lines.append('    parameter Real counterweight_scale = 1.0 "counterweight mass and inertia x this";')
    lines.append('    parameter Real friction_scale = 1.0;')
    lines.append('    parameter Real coulomb_scale = 1.0;')
    lines.append('    parameter Real viscous_scale = 1.0;')
    lines.append('    parameter Real cable_friction_scale = 1.0;')
    lines.append('    parameter Real spring_scale = 1.0;')
    lines.append('    parameter Boolean hard_stops = true;')
    lines.append('    parameter Real disturbance_amplitude = 0.0 "x disturbance_a; 0 = off";')
    lines.append('    parameter Real disturbance_frequency_scale = 1.0;')
    lines.append('    parameter Boolean effort_limits = true;')
    lines.append(f'    parameter Real effort_max[3] = {_vec(EFFORT_MAX)} "ftmax, PSM.json ({_EFFORT})";')
    lines.append(f'    parameter Real gravity(unit="m/s2") = {GRAVITY!r};')
    lines.append(f'    parameter Real tool_offset(unit="m") = {TOOL_OFFSET_DEFAULT!r};')
    lines.append(f'    parameter Real carriage_com(unit="m") = {TRUE_INERTIA.carriage_com!r};')
    lines.append(f'    parameter Real counterweight_com(unit="m") = {TRUE_INERTIA.counterweight_com!r};')
    lines += ["  " + s for s in body_params]
    lines.append(f'    parameter Real coulomb[3] = {_vec(fr.coulomb)} "WPI 2019 Fc";')
    lines.append(f'    parameter Real viscous[3] = {_vec(fr.viscous)} "WPI 2019 Fv";')
    lines.append(f'    parameter Real v_smooth[3] = {_vec(fr.v_smooth)} "tanh smoothing velocity";')
    lines.append(f'    parameter Real stribeck_force(unit="N") = {fr.stribeck_force!r};')
    lines.append(f'    parameter Real stribeck_velocity(unit="m/s") = {fr.stribeck_velocity!r};')
    lines.append(f'    parameter Real cable_viscous(unit="N.s/m") = {fr.cable_viscous!r};')
    lines.append(f'    parameter Real spring_k[3] = {_vec(sprg.stiffness)} "Fontanelli 2017 K";')
    lines.append(f'    parameter Real spring_o[3] = {_vec(sprg.offset)} "Fontanelli 2017 O";')
    lines.append(f'    parameter Real q_min[3] = {_vec(Q_MIN)};')
    lines.append(f'    parameter Real q_max[3] = {_vec(Q_MAX)};')
    lines.append(f'    parameter Real stop_margin[3] = {_vec(stops.margin)};')
    lines.append(f'    parameter Real stop_k[3] = {_vec(stops.stiffness)};')
    lines.append(f'    parameter Real stop_d[3] = {_vec(stops.damping)};')
    lines.append(f'    parameter Real disturbance_a[3] = {_vec(dist.amplitude)};')
    lines.append(f'    parameter Real disturbance_f[3] = {_vec(dist.frequency)} "Hz";')
    lines.append(f'    parameter Real disturbance_phi[3] = {_vec(dist.phase)} "rad";')
    lines.append("  protected")
    # Effective body parameters (scaled), then the symbols the generated equations use.
    lines.append("    Real g = gravity;")
    for name in BODIES:
        scale = "mass_scale*counterweight_scale" if name == "counterweight" else "mass_scale"
        lines.append(f"    Real m_{name} = {scale}*{name}_m;")
        for key in INERTIA_KEYS:
            lines.append(f"    Real I_{name}_{key} = {scale}*{name}_I{key};")
    lines.append("    Real H[3,3], V[3], G[3], U, rhs[3], tau_k[3], tau_stop[3], tau_dist[3], pen[3], J[3,3], r_tip;")
    for s, _ in subs:
        lines.append(f"    Real {s};")
    lines.append("  equation")
    for s, e in subs:
        lines.append(f"    {s} = {_mo(e)};")
    k = 0
    for i in range(3):
        for j in range(i, 3):
            lines.append(f"    H[{i + 1},{j + 1}] = {_mo(m_entries[k])};")
            if i != j:
                lines.append(f"    H[{j + 1},{i + 1}] = H[{i + 1},{j + 1}];")
            k += 1
    for i in range(3):
        lines.append(f"    V[{i + 1}] = {_mo(v_entries[i])};")
        lines.append(f"    G[{i + 1}] = {_mo(g_entries[i])};")
    lines.append(f"    U = {_mo(u_entry)};")
    lines.append("""    for i in 1:3 loop
      tau_applied[i] = if effort_limits then min(max(tau[i], -effort_max[i]), effort_max[i]) else tau[i];
      tau_k[i] = spring_scale*(spring_k[i]*q[i] + spring_o[i]);
      pen[i] = if q[i] < q_min[i] - stop_margin[i] then q[i] - (q_min[i] - stop_margin[i])
               elseif q[i] > q_max[i] + stop_margin[i] then q[i] - (q_max[i] + stop_margin[i]) else 0.0;
      tau_stop[i] = if hard_stops and (q[i] < q_min[i] - stop_margin[i] or q[i] > q_max[i] + stop_margin[i])
                    then stop_k[i]*pen[i] + stop_d[i]*qd[i] else 0.0;
      tau_dist[i] = disturbance_amplitude*disturbance_a[i]
                    *sin(2*3.141592653589793*disturbance_f[i]*disturbance_frequency_scale*time + disturbance_phi[i]);
    end for;
    tau_friction[1] = friction_scale*(coulomb_scale*coulomb[1]*tanh(qd[1]/v_smooth[1]) + viscous_scale*viscous[1]*qd[1]);
    tau_friction[2] = friction_scale*(coulomb_scale*coulomb[2]*tanh(qd[2]/v_smooth[2]) + viscous_scale*viscous[2]*qd[2]);
    tau_friction[3] = friction_scale*(coulomb_scale*coulomb[3]*tanh(qd[3]/v_smooth[3]) + viscous_scale*viscous[3]*qd[3]
                      + cable_friction_scale*(stribeck_force*exp(-(qd[3]/stribeck_velocity)^2)*tanh(qd[3]/v_smooth[3])
                      + cable_viscous*qd[3]));
    // Tool tip p = z3*(q3 - 0.4318 + tool_offset) and its Jacobian (for F_e).
    r_tip = q[3] - 0.4318 + tool_offset;
    x_tip = {sin(q[1])*cos(q[2]), -sin(q[2]), -cos(q[1])*cos(q[2])}*r_tip;
    J = {{cos(q[1])*cos(q[2])*r_tip, -sin(q[1])*sin(q[2])*r_tip, sin(q[1])*cos(q[2])},
         {0.0, -cos(q[2])*r_tip, -sin(q[2])},
         {sin(q[1])*cos(q[2])*r_tip, cos(q[1])*sin(q[2])*r_tip, -cos(q[1])*cos(q[2])}};
    rhs = tau_applied - V - G - tau_k - tau_stop - tau_friction - transpose(J)*F_e - tau_dist;
    der(q) = qd;
    H*der(qd) = rhs;
    E_mech = 0.5*qd*(H*qd) + U + sum(spring_scale*(0.5*spring_k[i]*q[i]^2 + spring_o[i]*q[i]) for i in 1:3)
             + (if hard_stops then sum(0.5*stop_k[i]*pen[i]^2 for i in 1:3) else 0.0);""")
    lines.append("  end Plant;")
    lines.append("""
  package Examples "Closed models (no inputs) for tools that simulate only those"
    model ScriptedTorque "The plant under an effort given as a function of time"
      parameter Real tau_bias[3] = {0.25, -0.20, -0.10} "N.m, N.m, N";
      parameter Real tau_amp[3] = {0.30, 0.25, 1.50} "N.m, N.m, N";
      parameter Real tau_freq[3] = {0.7, 0.9, 1.1} "Hz";
      Plant plant(q0={0.1, -0.1, 0.12}, qd0={0.0, 0.0, 0.0});
    equation
      for i in 1:3 loop
        plant.tau[i] = tau_bias[i] + tau_amp[i]*sin(2*3.141592653589793*tau_freq[i]*time);
        plant.F_e[i] = 0.0;
      end for;
    end ScriptedTorque;
  end Examples;
end PSM;
""")
    text = "\n".join(line for line in lines if line != "") + "\n"
    return text


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="compare with the committed file, write nothing")
    args = ap.parse_args()
    text = generate()
    if args.check:
        if not OUT.exists() or OUT.read_text() != text:
            print(f"{OUT.relative_to(ROOT)} is stale: run python tools/gen_modelica.py", file=sys.stderr)
            return 1
        print(f"{OUT.relative_to(ROOT)} is up to date")
        return 0
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text(text)
    print(f"wrote {OUT.relative_to(ROOT)} ({len(text.splitlines())} lines)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
