"""Random PSM inertial parameters for the dynamics tests (imported as ``random_inertia``)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from fgds_fmu.model.parameters import TRUE_INERTIA, Body, InertialParams


def random_body(rng: np.random.Generator, body: Body) -> Body:
    """The body with every parameter perturbed: mass x [0.5, 2], centre of mass +-5 cm, and a
    random positive definite inertia (products of inertia included), so no term of the
    derivation is tested only at zero."""
    a = rng.normal(size=(3, 3)) * 0.01
    inertia = np.diag(np.abs(np.diag(body.inertia)) + 1e-4) + a @ a.T
    com = np.array(body.com) + rng.uniform(-0.05, 0.05, 3)
    return Body(mass=body.mass * rng.uniform(0.5, 2.0), com=tuple(com.tolist()),
                inertia=tuple(tuple(r) for r in inertia.tolist()))


def random_inertia(rng: np.random.Generator) -> InertialParams:
    """TRUE_INERTIA with each of the four bodies perturbed (in tree order) and both
    insertion-axis COM offsets moved by up to 2 cm."""
    p = TRUE_INERTIA
    return replace(p, yaw=random_body(rng, p.yaw), pitch=random_body(rng, p.pitch),
                   carriage=random_body(rng, p.carriage),
                   counterweight=random_body(rng, p.counterweight),
                   carriage_com=p.carriage_com + rng.uniform(-0.02, 0.02),
                   counterweight_com=p.counterweight_com + rng.uniform(-0.02, 0.02))
