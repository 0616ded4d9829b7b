/* K1 = fuzzy(S1, dS1), Table I of the paper (Section III.B): the closed-form zero-order
 * Takagi-Sugeno evaluation of fgds_fmu/control/fuzzy.py (FuzzyGain.gains), operation for
 * operation.
 *
 * Per joint, S1 and dS1 are divided by their "Big" scales and limited to [-1, 1]; the input
 * terms BN, SN, Z, SP, BP are Gaussians of common width sigma centred at -1, -1/2, 0, 1/2, 1;
 * the output terms VS, S, M, L, VL are singletons at 0, 1/4, 1/2, 3/4, 1 mapped onto
 * [k_min, k_max]. With equal widths and equally spaced centres c_k, each membership is
 * exp(-x^2/2 sigma^2) kappa_k z^(k-2) with z = exp(x / (2 sigma^2)), and the common factor
 * cancels in the weighted average:
 *
 *     K_norm = sum_rc kappa_r kappa_c T_rc zd^r zs^c / ((sum_r kappa_r zd^r) (sum_c kappa_c zs^c))
 *
 * i.e. two exponentials and Horner polynomials per joint. K1 is a convex combination of
 * the output centres, so it never leaves [k_min, k_max] (what Theorem 1 needs).
 */
#ifndef FUZZY_GAIN_H
#define FUZZY_GAIN_H

/* Constants derived from the parameters (FuzzyGain.__init__); a POD, part of the FMU state. */
typedef struct {
    double a;             /* z = exp(a x): centre spacing 1/2 over sigma^2 */
    double kappa[5];      /* exp(-c_k^2 / (2 sigma^2)) */
    double coeff[5][5];   /* kappa_r T_rc kappa_c, rows dS1 terms, columns S1 terms */
    double gain_s[3];     /* a / s1_scale, 1/rad, 1/rad, 1/m */
    double gain_d[3];     /* a / ds1_scale, s/rad, s/rad, s/m */
    double k_min[3];      /* 1/s */
    double span[3];       /* k_max - k_min, 1/s */
} FuzzyGain;

/* s1_scale (rad, rad, m) and ds1_scale (rad/s, rad/s, m/s): what counts as "Big"; k_min,
 * k_max (1/s): the output range; sigma: width of the input Gaussians (normalised). */
void fuzzy_gain_setup(FuzzyGain *f, const double s1_scale[3], const double ds1_scale[3], const double k_min[3],
                      const double k_max[3], double sigma);

/* K1 (1/s) of each joint for S1 = q - q_d (eq. 8) and dS1 = qd - qd_d (eq. 9). */
void fuzzy_gain_eval(const FuzzyGain *f, const double s1[3], const double ds1[3], double k1[3]);

#endif
