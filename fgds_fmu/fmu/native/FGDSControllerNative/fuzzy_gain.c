/* Table I as a closed-form Sugeno system, see fuzzy_gain.h. */
#include <math.h>

#include "fuzzy_gain.h"

/* Input term centres BN..BP (normalised). */
static const double CENTRES[5] = {-1.0, -0.5, 0.0, 0.5, 1.0};

/* Table I: TABLE_I[row dS1 term][column S1 term] as normalised output centres, VS = 0,
 * S = 1/4, M = 1/2, L = 3/4, VL = 1. The paper leaves (BP, BP) blank; by the table's point
 * symmetry with (BN, BN) = VL it is VL (fuzzy.py TABLE_I). */
static const double TABLE_I[5][5] = {
    {1.0, 0.75, 0.5, 0.0, 0.25},   /* dS1 = BN: VL L  M  VS S  */
    {0.75, 0.5, 0.25, 0.25, 0.75}, /* dS1 = SN: L  M  S  S  L  */
    {0.5, 0.25, 0.0, 0.0, 0.5},    /* dS1 = Z:  M  S  VS VS M  */
    {0.75, 0.25, 0.25, 0.5, 0.75}, /* dS1 = SP: L  S  S  M  L  */
    {0.25, 0.0, 0.5, 0.75, 1.0},   /* dS1 = BP: S  VS M  L  VL */
};

void fuzzy_gain_setup(FuzzyGain *f, const double s1_scale[3], const double ds1_scale[3], const double k_min[3],
                      const double k_max[3], double sigma) {
    int r, c, j;
    f->a = (CENTRES[1] - CENTRES[0]) / (sigma * sigma);
    for (r = 0; r < 5; r++) {
        double x = CENTRES[r] / sigma;
        f->kappa[r] = exp(-0.5 * (x * x));
    }
    for (r = 0; r < 5; r++)
        for (c = 0; c < 5; c++) f->coeff[r][c] = f->kappa[r] * TABLE_I[r][c] * f->kappa[c];
    for (j = 0; j < 3; j++) {
        f->gain_s[j] = f->a / s1_scale[j];
        f->gain_d[j] = f->a / ds1_scale[j];
        f->k_min[j] = k_min[j];
        f->span[j] = k_max[j] - k_min[j];
    }
}

void fuzzy_gain_eval(const FuzzyGain *f, const double s1[3], const double ds1[3], double k1[3]) {
    const double a = f->a, *k = f->kappa;
    int j, r;
    for (j = 0; j < 3; j++) {
        /* a x with x = S1 / s1_scale limited to [-1, 1]: beyond "Big" is still "Big" */
        double us = fmin(fmax(s1[j] * f->gain_s[j], -a), a);
        double ud = fmin(fmax(ds1[j] * f->gain_d[j], -a), a);
        double zs = exp(us), zd = exp(ud), num = 0.0, den_s, den_d;
        for (r = 4; r >= 0; r--) {
            const double *t = f->coeff[r];
            num = num * zd + ((((t[4] * zs + t[3]) * zs + t[2]) * zs + t[1]) * zs + t[0]);
        }
        den_s = (((k[4] * zs + k[3]) * zs + k[2]) * zs + k[1]) * zs + k[0];
        den_d = (((k[4] * zd + k[3]) * zd + k[2]) * zd + k[1]) * zd + k[0];
        k1[j] = f->k_min[j] + f->span[j] * (num / (den_s * den_d));
    }
}
