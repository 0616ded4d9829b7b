"""The uncertainty box of a Monte Carlo sweep: a [min, max] range per uncertainty factor.

A factor that the box does not name stays at its nominal value. Every factor has a
physical range (beyond it the model no longer describes a PSM) and the trajectory factors
are checked against the dVRK joint limits at the box's worst corner, so every sample drawn
from a valid box gives a valid run: limits are enforced here, never at run time.

Two equivalent ways to give a box:

* a spec ``mass_scale=0.7:1.3,friction_scale=0.5:2,initial_offset=3`` (``NAME=MIN:MAX`` or
  ``NAME=VALUE`` for a fixed value);
* a TOML file with one top-level key per factor: ``mass_scale = [0.7, 1.3]`` or
  ``disturbance_amplitude = 0.5``.
"""
from __future__ import annotations

import hashlib
import math
import sys
from dataclasses import dataclass

# Nothing heavy at import time (``fgds sweep --help`` lists the factors and the default box):
# the model and the trajectory (numpy, pinocchio) are imported by the functions that check
# a box, and PLANT_FACTORS, BASE_TRAJECTORY and DEFAULT_BOX are made on first use
# (module ``__getattr__`` below).


@dataclass(frozen=True)
class Factor:
    """One uncertainty factor: its nominal value and the physically meaningful range."""

    name: str
    unit: str
    nominal: float
    lo: float
    hi: float
    doc: str


#: Every factor a box may name. The order is part of the sampling contract (see
#: :mod:`.sampling`): append new factors at the end, never reorder.
FACTORS: tuple[Factor, ...] = (
    Factor("mass_scale", "1", 1.0, 0.1, 5.0, "all link masses and inertias of the true plant ×"),
    Factor("counterweight_scale", "1", 1.0, 0.0, 5.0, "counterweight mass × (on top of mass_scale)"),
    Factor("friction_scale", "1", 1.0, 0.0, 10.0, "every friction term ×"),
    Factor("coulomb_scale", "1", 1.0, 0.0, 10.0, "Coulomb friction, all joints ×"),
    Factor("viscous_scale", "1", 1.0, 0.0, 10.0, "viscous friction, all joints ×"),
    Factor("cable_friction_scale", "1", 1.0, 0.0, 10.0, "insertion cable Stribeck + viscous friction ×"),
    Factor("spring_scale", "1", 1.0, 0.0, 5.0, "pitch/yaw springs and offsets ×"),
    Factor("disturbance_amplitude", "1", 0.0, 0.0, 10.0,
           "external disturbance × (0.1 N·m, 0.1 N·m, 0.5 N); 0 = off"),
    Factor("disturbance_frequency_scale", "1", 1.0, 0.0, 10.0, "disturbance frequencies (1.3, 1.7, 2.1 Hz) ×"),
    Factor("initial_offset", "mrad|mm", 0.0, -50.0, 50.0,
           "initial plant position minus the reference, on every joint (mrad, mrad, mm)"),
    Factor("trajectory_amplitude_scale", "1", 1.0, 0.0, 2.0,
           "sinusoid amplitudes (0.4 rad, 0.3 rad, 0.06 m) ×"),
    Factor("trajectory_frequency_scale", "1", 1.0, 0.0, 5.0, "sinusoid frequencies (0.2, 0.25, 0.2 Hz) ×"),
)
FACTOR_BY_NAME = {f.name: f for f in FACTORS}
#: initial_offset is in mrad (joints 1, 2) and mm (joint 3): × this to get rad, rad, m.
OFFSET_TO_SI = 1e-3


def _plant_factors() -> tuple[str, ...]:
    """PLANT_FACTORS: the factors that are PlantParams fields (same names)."""
    from ..model import PlantParams

    return tuple(f.name for f in FACTORS if f.name in PlantParams.__dataclass_fields__)


def _base_trajectory():
    """BASE_TRAJECTORY: the reference every sampled trajectory scales, the paper scenario's sinusoid."""
    from ..trajectory import SinusoidTrajectory

    return SinusoidTrajectory()


def sampled_trajectory(amplitude_scale: float, frequency_scale: float):
    """The base sinusoid (a :class:`~fgds_fmu.trajectory.SinusoidTrajectory`) with amplitudes
    and frequencies scaled (raises ValueError beyond the dVRK limits)."""
    from ..trajectory import SinusoidTrajectory

    b = _lazy("BASE_TRAJECTORY")
    return SinusoidTrajectory(center=b.center, phase=b.phase,
                              amplitude=tuple(a * amplitude_scale for a in b.amplitude),
                              frequency=tuple(f * frequency_scale for f in b.frequency))


@dataclass(frozen=True)
class Box:
    """Ranges (min, max) of the factors that vary or are fixed off-nominal, in :data:`FACTORS`
    order. Build with :func:`make_box`, :func:`parse_box` or :func:`load_box`, which validate."""

    ranges: tuple[tuple[str, float, float], ...]

    def bounds(self, name: str) -> tuple[float, float]:
        """(min, max) of a factor; (nominal, nominal) when the box does not name it."""
        for n, lo, hi in self.ranges:
            if n == name:
                return lo, hi
        f = FACTOR_BY_NAME[name]
        return f.nominal, f.nominal

    def spec(self) -> str:
        """The canonical ``--box`` spec (full float precision): parse_box(spec()) == self."""
        return ",".join(f"{n}={lo!r}:{hi!r}" for n, lo, hi in self.ranges) or "nominal"

    def digest(self) -> str:
        """16 hex digits identifying the sampled distribution (a results file's box)."""
        return hashlib.sha256(self.spec().encode()).hexdigest()[:16]

    def varying(self) -> tuple[str, ...]:
        """Names of the factors with min < max."""
        return tuple(n for n, lo, hi in self.ranges if lo < hi)


def _check_range(name: str, lo: float, hi: float) -> None:
    f = FACTOR_BY_NAME.get(name)
    if f is None:
        raise ValueError(f"unknown uncertainty factor {name!r}; known: {', '.join(FACTOR_BY_NAME)}")
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"box factor {name}: bounds must be finite, got {lo!r}:{hi!r}")
    if lo > hi:
        raise ValueError(f"box factor {name}: min {lo:g} > max {hi:g}")
    if lo < f.lo or hi > f.hi:
        raise ValueError(f"box factor {name}: {lo:g}:{hi:g} is outside its physical range {f.lo:g}:{f.hi:g} ({f.doc})")


def _check_reachable(box: Box) -> None:
    """Every sample must give a trajectory and initial position inside the dVRK limits.

    Position extremes, peak velocity a·ω and acceleration a·ω² grow with both scales, so
    the (max, max) corner bounds every sample; the initial position c + a·sin φ + offset is
    affine in amplitude and offset, so its four corners bound it."""
    a_lo, a_hi = box.bounds("trajectory_amplitude_scale")
    f_lo, f_hi = box.bounds("trajectory_frequency_scale")
    try:
        sampled_trajectory(a_hi, f_hi)
    except ValueError as exc:
        raise ValueError(f"box: trajectory_amplitude_scale up to {a_hi:g} with trajectory_frequency_scale "
                         f"up to {f_hi:g} leaves the dVRK limits: {exc}") from None
    o_lo, o_hi = box.bounds("initial_offset")
    limits = _lazy("BASE_TRAJECTORY").limits
    for a in (a_lo, a_hi):
        q_ref0 = sampled_trajectory(a, f_hi).sample(0.0)[0]
        for o in (o_lo, o_hi):
            try:
                limits.check_position(q_ref0 + o * OFFSET_TO_SI, "initial position")
            except ValueError as exc:
                raise ValueError(f"box: initial_offset {o:g} with trajectory_amplitude_scale {a:g}: {exc}") from None


def _canonical(ranges: dict[str, tuple[float, float]]) -> Box:
    """The box of ``ranges`` in FACTORS order, factors fixed at nominal dropped; unchecked."""
    kept = []
    for f in FACTORS:
        if f.name in ranges:
            lo, hi = (float(v) for v in ranges[f.name])
            if not lo == hi == f.nominal:
                kept.append((f.name, lo, hi))
    return Box(tuple(kept))


def make_box(ranges: dict[str, tuple[float, float]]) -> Box:
    """A validated box from {factor: (min, max)}; factors fixed at nominal are dropped, so
    that boxes that sample the same distribution have the same :meth:`Box.digest`."""
    for name, (lo, hi) in ranges.items():
        _check_range(name, float(lo), float(hi))
    box = _canonical(ranges)
    _check_reachable(box)
    return box


def _number(name: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"box factor {name}: {text.strip()!r} is not a number") from None


def parse_box(spec: str) -> Box:
    """A box from ``NAME=MIN:MAX`` or ``NAME=VALUE`` items separated by commas."""
    ranges: dict[str, tuple[float, float]] = {}
    items = [s.strip() for s in spec.split(",")]
    if not any(items):
        raise ValueError("empty box spec; expected NAME=MIN:MAX[,NAME=MIN:MAX...]")
    for item in items:
        name, eq, value = item.partition("=")
        name = name.strip()
        if not eq or not name:
            raise ValueError(f"box item {item!r}: expected NAME=MIN:MAX or NAME=VALUE")
        if name in ranges:
            raise ValueError(f"box factor {name} given twice")
        lo, colon, hi = value.partition(":")
        ranges[name] = (_number(name, lo), _number(name, hi if colon else lo))
    return make_box(ranges)


def load_box(path) -> Box:
    """A box from a TOML file: ``factor = [min, max]`` or ``factor = value`` per line."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # Python 3.10
        import tomli as tomllib

    with open(path, "rb") as fh:
        try:
            doc = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{path}: not valid TOML: {exc}") from None
    if not doc:
        raise ValueError(f"{path}: no factors; expected lines like mass_scale = [0.7, 1.3]")
    ranges = {}
    for name, value in doc.items():
        vals = value if isinstance(value, list) else [value]
        if not (1 <= len(vals) <= 2) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                 for v in vals):
            raise ValueError(f"{path}: factor {name}: expected a number or [min, max], got {value!r}")
        ranges[name] = (vals[0], vals[-1])
    try:
        return make_box(ranges)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


#: The box for the paper's robustness claim: the plant's uncertain terms over a factor of
#: two either way (mass ±30 %, the Table II grid's range), the full disturbance over a
#: 4× frequency band, a start up to 5 mrad/mm off the reference and the paper-like
#: sinusoid at 60-100 % amplitude and ±20 % frequency (inside the dVRK limits everywhere).
#: DEFAULT_BOX = make_box(DEFAULT_RANGES), validated on first use.
DEFAULT_RANGES = {
    "mass_scale": (0.7, 1.3),
    "friction_scale": (0.5, 2.0),
    "cable_friction_scale": (0.5, 2.0),
    "disturbance_amplitude": (0.0, 1.0),
    "disturbance_frequency_scale": (0.5, 2.0),
    "initial_offset": (0.0, 5.0),
    "trajectory_amplitude_scale": (0.6, 1.0),
    "trajectory_frequency_scale": (0.8, 1.2),
}


def default_spec() -> str:
    """DEFAULT_BOX.spec() without building (and so importing) what validates it."""
    return _canonical(DEFAULT_RANGES).spec()


_LAZY = {"PLANT_FACTORS": _plant_factors, "BASE_TRAJECTORY": _base_trajectory,
         "DEFAULT_BOX": lambda: make_box(DEFAULT_RANGES)}


def _lazy(name: str):
    """The lazily made module constant ``name`` (made once)."""
    g = globals()
    if name not in g:
        g[name] = _LAZY[name]()
    return g[name]


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return _lazy(name)


# BASE_TRAJECTORY, DEFAULT_BOX and PLANT_FACTORS are built on first use (__getattr__).
__all__ = ["BASE_TRAJECTORY", "Box", "DEFAULT_BOX", "DEFAULT_RANGES", "FACTORS", "FACTOR_BY_NAME", "Factor",
           "OFFSET_TO_SI", "PLANT_FACTORS", "default_spec", "load_box", "make_box", "parse_box",
           "sampled_trajectory"]
