"""The fuzzy gain K1(S1, Ṡ1) of the FGDS controller: Table I of the paper, vectorised
over the joints.

Inputs, per joint: the surface S1 = q − q_d (eq. 8) and its derivative Ṡ1 = q̇ − q̇_d
(eq. 9), each divided by a per-joint normalisation scale (rad, rad/s for joints 1-2; m, m/s
for joint 3) and limited to the universe of discourse [−1, 1] (a fuzzy input saturates at
its outermost term: an error beyond "Big" is still "Big").

Input terms BN, SN, Z, SP, BP: Gaussian membership functions centred at −1, −½, 0, ½, 1
with a common width σ (default 0.2123 = crossing at membership ½ midway between centres).
Output terms VS, S, M, L, VL: singletons at 0, ¼, ½, ¾, 1 of the normalised output, mapped
linearly onto [K1_min, K1_max] per joint.

Inference: product t-norm; defuzzification: zero-order Takagi-Sugeno, i.e. the weighted
average of the output singletons, K = Σ wᵢⱼ·cᵢⱼ / Σ wᵢⱼ. Why: (1) K is a convex combination
of the output centres, so it can never leave [K1_min, K1_max] — which is what keeps
Theorem 1's bounds at every step; (2) the surface is smooth (C∞) in S1 and Ṡ1, so K1 does
not chatter; (3) it is closed-form and cheap at 1 kHz. A centroid over Gaussian output sets
gives a similar surface (it is what scikit-fuzzy's benchmark system in
``tools/bench_controller.py`` does) but needs a numerical integral per step.

The table (rows Ṡ1, columns S1) has one blank cell, (Ṡ1 = BP, S1 = BP); by the table's
point symmetry with (BN, BN) = VL it is taken as VL (docs/design.md §1). The table is
point-symmetric except the two cells (Z, SN) = S and (Z, SP) = VS.
"""
from __future__ import annotations

import math

import numpy as np

from .base import as_positive_vector

INPUT_TERMS = ("BN", "SN", "Z", "SP", "BP")
OUTPUT_TERMS = ("VS", "S", "M", "L", "VL")

#: Table I: TABLE_I[row Ṡ1][column S1]; the blank (BP, BP) cell resolved to VL.
TABLE_I = (
    ("VL", "L", "M", "VS", "S"),  # Ṡ1 = BN
    ("L", "M", "S", "S", "L"),  # Ṡ1 = SN
    ("M", "S", "VS", "VS", "M"),  # Ṡ1 = Z
    ("L", "S", "S", "M", "L"),  # Ṡ1 = SP
    ("S", "VS", "M", "L", "VL"),  # Ṡ1 = BP (last cell blank in the paper)
)

INPUT_CENTRES = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
OUTPUT_CENTRES = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
#: σ for which neighbouring Gaussians cross at ½: 0.25 / sqrt(2·ln 2).
SIGMA_DEFAULT = 0.25 / np.sqrt(2.0 * np.log(2.0))
SIGMA_MIN = 0.1


def table_matrix() -> np.ndarray:
    """Table I as normalised output centres, shape (5 Ṡ1 terms, 5 S1 terms)."""
    index = {t: i for i, t in enumerate(OUTPUT_TERMS)}
    return np.array([[OUTPUT_CENTRES[index[c]] for c in row] for row in TABLE_I])


class FuzzyGain:
    """K1 = fuzzy(S1, Ṡ1) for all joints at once.

    Parameters (scalars or one value per joint):
        s1_scale: S1 value (rad, rad, m) that counts as "Big" (normalised 1).
        ds1_scale: Ṡ1 value (rad/s, rad/s, m/s) that counts as "Big".
        k_min, k_max: output range of K1 (1/s), k_max > k_min > 0.
        sigma: width of the input Gaussians in normalised units.

    Evaluation. With equal widths σ and centres c_k = (k − 2)·Δ (Δ = ½), the membership
    exp(−(x − c_k)²/2σ²) = exp(−x²/2σ²) · κ_k · z^(k−2) with z = exp(x·Δ/σ²) and
    κ_k = exp(−c_k²/2σ²). The factor exp(−x²/2σ²) cancels in the weighted average, so

        K_norm = Σ_rc κ_r·κ_c·T_rc·z_d^r·z_s^c / ((Σ_r κ_r·z_d^r)·(Σ_c κ_c·z_s^c))

    exactly: two exponentials and three quartic polynomials (Horner) per joint instead of
    ten exponentials and 25 rule products. All terms are positive, so there is no
    cancellation; |x| ≤ 1 and σ ≥ 0.1 keep every product below e²⁰⁰. :meth:`rule_weights` is the explicit
    25-rule form, and the tests check that both agree.
    """

    def __init__(self, s1_scale, ds1_scale, k_min, k_max, sigma: float = SIGMA_DEFAULT):
        self.s1_scale = as_positive_vector(s1_scale, "s1_scale")
        self.ds1_scale = as_positive_vector(ds1_scale, "ds1_scale")
        self.k_min = as_positive_vector(k_min, "k_min")
        self.k_max = as_positive_vector(k_max, "k_max")
        if (self.k_max <= self.k_min).any():
            raise ValueError(
                f"k_max must exceed k_min for every joint, got k_min={self.k_min.tolist()} "
                f"k_max={self.k_max.tolist()}")
        # σ ≥ 0.1 keeps the largest product of the closed form, z⁴·z⁴ = exp(4·Δ/σ²) for
        # saturated inputs, below exp(200), far from float64's exp(709).
        if not (np.isfinite(sigma) and SIGMA_MIN <= sigma <= 2.0):
            raise ValueError(f"sigma must be in [{SIGMA_MIN}, 2] (normalised units), got {sigma!r}")
        self.sigma = float(sigma)
        self.table = table_matrix()
        step = INPUT_CENTRES[1] - INPUT_CENTRES[0]
        self._a = float(step / self.sigma**2)  # z = exp(a·x)
        kappa = np.exp(-0.5 * (INPUT_CENTRES / self.sigma) ** 2)
        coeff = kappa[:, None] * self.table * kappa[None, :]
        # Python floats: at n = 3 scalar arithmetic beats numpy's per-call overhead.
        self._kappa = kappa.tolist()
        self._coeff = coeff.tolist()
        self._gain_s = (self._a / self.s1_scale).tolist()
        self._gain_d = (self._a / self.ds1_scale).tolist()
        self._k_min = self.k_min.tolist()
        self._span = (self.k_max - self.k_min).tolist()

    def gains(self, s1, ds1) -> list[float]:
        """K1 (1/s) per joint as floats, always within [k_min, k_max] (the hot path)."""
        a, exp = self._a, math.exp
        k0, k1, k2, k3, k4 = self._kappa
        c = self._coeff
        out = []
        for j in range(len(self._k_min)):
            us = s1[j] * self._gain_s[j]
            us = a if us > a else (-a if us < -a else us)  # x limited to [-1, 1]
            ud = ds1[j] * self._gain_d[j]
            ud = a if ud > a else (-a if ud < -a else ud)
            zs, zd = exp(us), exp(ud)
            num = 0.0
            for r in (4, 3, 2, 1, 0):
                t = c[r]
                num = num * zd + ((((t[4] * zs + t[3]) * zs + t[2]) * zs + t[1]) * zs + t[0])
            den_s = (((k4 * zs + k3) * zs + k2) * zs + k1) * zs + k0
            den_d = (((k4 * zd + k3) * zd + k2) * zd + k1) * zd + k0
            out.append(self._k_min[j] + self._span[j] * (num / (den_s * den_d)))
        return out

    def __call__(self, s1, ds1) -> np.ndarray:
        """K1 (1/s) per joint, always within [k_min, k_max]."""
        return np.array(self.gains(np.asarray(s1, float).tolist(), np.asarray(ds1, float).tolist()))

    def normalised(self, s1, ds1) -> np.ndarray:
        """The defuzzified output in [0, 1] per joint (0 = VS, 1 = VL)."""
        return (self(s1, ds1) - self.k_min) / (self.k_max - self.k_min)

    def memberships(self, s1, ds1) -> np.ndarray:
        """Gaussian memberships, shape (2 inputs [S1, Ṡ1], joints, 5 terms)."""
        x = np.array([np.asarray(s1, float) / self.s1_scale, np.asarray(ds1, float) / self.ds1_scale])
        x = np.clip(x, -1.0, 1.0)[:, :, None]
        return np.exp(-0.5 * ((x - INPUT_CENTRES) / self.sigma) ** 2)

    def rule_weights(self, s1, ds1) -> np.ndarray:
        """Normalised firing strength of each of the 25 rules (product t-norm), shape
        (joints, 5 Ṡ1 terms, 5 S1 terms); Σ weights·table is the normalised output."""
        mu = self.memberships(s1, ds1)
        w = mu[1][:, :, None] * mu[0][:, None, :]
        return w / w.sum(axis=(1, 2), keepdims=True)
