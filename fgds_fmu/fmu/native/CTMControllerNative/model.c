/* CTMControllerNative: the computed-torque law of fgds_fmu/control/computed_torque.py,
 *
 *     tau = H(q) (qdd_d + Kd e' + Kp e) + V(q, qd) + G(q) + J(q)^T F_e,   e = q_d - q,
 *
 * on the nominal model. Memoryless: the output is computed at each sample instant of the
 * sample clock (psm_controller.h) from the inputs set at t, and held until the next sample.
 */
#include <string.h>

#include "fmu_model.h"
#include "psm_controller.h"

/* ---- Hooks of the shared FMI layer ---------------------------------------------------- */

fmi2Status model_validate(ModelInstance *comp) {
    const ModelData *m = &comp->state.data;
    /* ComputedTorqueController.__init__: every gain and the period > 0 */
    if (psm_check_positive(comp, "kp", m->kp, 3) || psm_check_positive(comp, "kd", m->kd, 3) ||
        psm_check_positive(comp, "period", &m->period, 1))
        return fmi2Error;
    return fmi2OK;
}

void model_initialize(ModelData *m) {
    psm_nominal_model(&m->nominal);
    m->next_sample = 0; /* the sample clock starts at t_0 = startTime */
}

void model_calculate_outputs(ModelData *m, double t) {
    (void)t; /* outputs follow the state alone */
    (void)m; /* the outputs are held values that only model_do_step changes */
}

fmi2Status model_do_step(ModelInstance *comp, double t, double h) {
    ModelData *m = &comp->state.data;
    const long long n = psm_samples_in_step(comp->state.start_time, m->period, m->next_sample, t, h);
    double a[3], tau[3];
    int j;
    if (n == 0) return fmi2OK; /* no sample instant in [t, t + h): the output holds */
    /* Memoryless: the n samples on the inputs held at t all give this effort. */
    for (j = 0; j < 3; j++) /* rad/s2 | m/s2 */
        a[j] = m->qdd_ref[j] + m->kd[j] * (m->qd_ref[j] - m->qd[j]) + m->kp[j] * (m->q_ref[j] - m->q[j]);
    psm_computed_torque(&m->nominal, m->tool_offset, m->q, m->qd, a, m->f_e, tau);
    if (psm_check_effort(comp, t, tau) != fmi2OK) return fmi2Error;
    memcpy(m->tau, tau, sizeof m->tau);
    m->next_sample += n;
    return fmi2OK;
}
