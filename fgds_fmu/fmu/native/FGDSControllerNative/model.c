/* FGDSControllerNative: the FGDS law, term by term as FGDSController.step of
 * fgds_fmu/control/dynamic_surface.py. Per control period T, measured x1 = q, x2 = qd:
 *
 *     S1 = x1 - x_d1                                      (8)
 *     dS1 = x2 - x_d2                                     (9)
 *     K1 = fuzzy(S1, dS1) (Table I),  K2 = epsilon K1     III.B
 *     xbar2 = -K1 S1 + x_d2                               (10)
 *     tau2 x2f' + x2f = xbar2,  x2f(0) = xbar2(0)         (11)
 *     S2 = x2 - x2f                                       (12)
 *     tau = J^T F_e + G + V + H (-K2 S2 + (xbar2 - x2f)/tau2)   (15)
 *
 * and (11) advanced by its exact zero-order-hold solution over one period. The outputs are
 * state: computed at each sample instant of the sample clock (psm_controller.h) from the
 * inputs set at t, and held until the next sample.
 */
#include <math.h>
#include <string.h>

#include "derived.h"
#include "fmu_model.h"
#include "psm_controller.h"

/* Theorem 1 (eq. 22): K1 >= 2 + K1*, K2 >= 5/4 + K2*, 1/tau2 >= 5/4 + lambda2, all margins
 * > 0; and the sampled surface dynamics S <- (1 - K T) S need K T well below 1
 * (dynamic_surface.py K1_BOUND, K2_BOUND, INV_TAU2_BOUND, MAX_GAIN_TIMES_PERIOD). */
static const double K1_BOUND = FGDS_K1_BOUND;
static const double K2_BOUND = FGDS_K2_BOUND;
static const double INV_TAU2_BOUND = FGDS_INV_TAU2_BOUND; /* 1/s */
static const double MAX_GAIN_TIMES_PERIOD = FGDS_MAX_GAIN_TIMES_PERIOD;

static double min3(const double x[3]) { return fmin(fmin(x[0], x[1]), x[2]); }

static double max3(const double x[3]) { return fmax(fmax(x[0], x[1]), x[2]); }

/* ---- Hooks of the shared FMI layer ---------------------------------------------------- */

fmi2Status model_validate(ModelInstance *comp) {
    const ModelData *m = &comp->state.data;
    double k1_lo, k1_hi, gain_times_period;
    int j;
    /* check_theorem1 of dynamic_surface.py, in its order: positivity, the three bounds of
     * eq. (22), the sampled-loop limit; then what FuzzyGain refuses. K1 stays within
     * [k1_min, k1_max] (fuzzy_gain.h), so bounds on k1_min hold at every step. */
    if (psm_check_positive(comp, "k1_min", m->k1_min, 3) || psm_check_positive(comp, "k1_max", m->k1_max, 3) ||
        psm_check_positive(comp, "period", &m->period, 1) || psm_check_positive(comp, "tau2", &m->tau2, 1) ||
        psm_check_positive(comp, "epsilon", &m->epsilon, 1))
        return fmi2Error;
    k1_lo = min3(m->k1_min);
    k1_hi = max3(m->k1_max);
    if (!(k1_lo - K1_BOUND > 0.0)) {
        fmu_log(comp, fmi2Error,
                "fmi2ExitInitializationMode: Theorem 1 (eq. 22): K1 >= 2 + K1* with K1* > 0 needs k1_min > 2 "
                "(min k1_min = %g 1/s)",
                k1_lo);
        return fmi2Error;
    }
    if (!(m->epsilon * k1_lo - K2_BOUND > 0.0)) {
        fmu_log(comp, fmi2Error,
                "fmi2ExitInitializationMode: Theorem 1 (eq. 22): K2 = epsilon*K1 >= 5/4 + K2* with K2* > 0 needs "
                "epsilon*k1_min > 1.25 (epsilon = %g, min k1_min = %g 1/s)",
                m->epsilon, k1_lo);
        return fmi2Error;
    }
    if (!(1.0 / m->tau2 - INV_TAU2_BOUND > 0.0)) {
        fmu_log(comp, fmi2Error,
                "fmi2ExitInitializationMode: Theorem 1 (eq. 22): 1/tau2 >= 5/4 + lambda2 with lambda2 > 0 needs "
                "tau2 < 0.8 s (tau2 = %g s)",
                m->tau2);
        return fmi2Error;
    }
    gain_times_period = fmax(k1_hi, m->epsilon * k1_hi) * m->period;
    if (gain_times_period > MAX_GAIN_TIMES_PERIOD) {
        fmu_log(comp, fmi2Error,
                "fmi2ExitInitializationMode: gains too high for the control period: max(K1, K2)*T = %.3g > 0.2 "
                "(lower k1_max or epsilon, or shorten the period)",
                gain_times_period);
        return fmi2Error;
    }
    if (psm_check_positive(comp, "s1_scale", m->s1_scale, 3) || psm_check_positive(comp, "ds1_scale", m->ds1_scale, 3))
        return fmi2Error;
    for (j = 0; j < 3; j++) {
        if (m->k1_max[j] > m->k1_min[j]) continue;
        fmu_log(comp, fmi2Error, "fmi2ExitInitializationMode: parameter k1_max[%d] = %g must exceed k1_min[%d] = %g",
                j + 1, m->k1_max[j], j + 1, m->k1_min[j]);
        return fmi2Error;
    }
    return fmi2OK;
}

void model_initialize(ModelData *m) {
    psm_nominal_model(&m->nominal);
    fuzzy_gain_setup(&m->fuzzy, m->s1_scale, m->ds1_scale, m->k1_min, m->k1_max, m->sigma);
    m->decay = exp(-m->period / m->tau2);
    m->inv_tau2 = 1.0 / m->tau2;
    /* FGDSController.reset: the first sample sets the filter to xbar2; the sample clock
     * starts at t_0 = startTime */
    memset(m->x2f, 0, sizeof m->x2f);
    m->initialised = fmi2False;
    m->next_sample = 0;
}

void model_calculate_outputs(ModelData *m, double t) {
    (void)t; /* outputs follow the state alone */
    (void)m; /* the outputs are held values that only model_do_step changes */
}

fmi2Status model_do_step(ModelInstance *comp, double t, double h) {
    ModelData *m = &comp->state.data;
    const long long n = psm_samples_in_step(comp->state.start_time, m->period, m->next_sample, t, h);
    double s1[3], ds1[3], k1[3], k2[3], s2[3], a[3], xbar2[3], x2f[3], tau[3];
    fmi2Boolean initialised = m->initialised;
    long long k;
    int j;
    if (n == 0) return fmi2OK; /* no sample instant in [t, t + h): the outputs hold */
    /* n samples on the inputs held at t (zero-order hold): S1, dS1, K1 and xbar2 are the same
     * at each; the filter (11) advances once per sample. Worked on copies, committed at the
     * end, so a refused step leaves the state at t. */
    for (j = 0; j < 3; j++) {
        s1[j] = m->q[j] - m->q_ref[j];    /* (8) */
        ds1[j] = m->qd[j] - m->qd_ref[j]; /* (9) */
    }
    fuzzy_gain_eval(&m->fuzzy, s1, ds1, k1); /* Table I */
    for (j = 0; j < 3; j++) {
        xbar2[j] = -k1[j] * s1[j] + m->qd_ref[j]; /* (10) */
        k2[j] = m->epsilon * k1[j];
        x2f[j] = m->x2f[j];
    }
    for (k = 0; k < n; k++) {
        for (j = 0; j < 3; j++) {
            double xf = initialised ? x2f[j] : xbar2[j];           /* (11): x2f(0) = xbar2(0) */
            s2[j] = m->qd[j] - xf;                                   /* (12) */
            a[j] = -k2[j] * s2[j] + (xbar2[j] - xf) * m->inv_tau2; /* bracket of (15), rad/s2 | m/s2 */
            x2f[j] = xbar2[j] + (xf - xbar2[j]) * m->decay;        /* (11) over T, xbar2 held */
        }
        initialised = fmi2True;
    }
    /* (15) of the last sample, the one the outputs hold (the earlier ones' efforts would be
     * overwritten unseen) */
    psm_computed_torque(&m->nominal, m->tool_offset, m->q, m->qd, a, m->f_e, tau);
    if (psm_check_effort(comp, t, tau) != fmi2OK) return fmi2Error;
    memcpy(m->x2f, x2f, sizeof m->x2f);
    m->initialised = fmi2True;
    m->next_sample += n;
    memcpy(m->tau, tau, sizeof m->tau);
    memcpy(m->k1, k1, sizeof m->k1);
    memcpy(m->k2, k2, sizeof m->k2);
    memcpy(m->s1, s1, sizeof m->s1);
    memcpy(m->s2, s2, sizeof m->s2);
    return fmi2OK;
}
