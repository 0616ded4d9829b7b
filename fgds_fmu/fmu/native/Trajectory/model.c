/* Trajectory: the C twin of fgds_fmu/trajectory.py (SinusoidTrajectory.sample and
 * PointToPointTrajectory.sample), with the same limit checks at initialization, so that an
 * FMU co-simulation sees the very references the Python loop sees (tests compare them). */
#include <math.h>
#include <stddef.h>

#include "derived.h"
#include "fmu_model.h"

/* dVRK limits, fgds_fmu/model/kinematics.py: soft joint limits (PSM.json) and the
 * trajectory limits 90 deg/s, 90 deg/s^2; 0.2 m/s, 0.2 m/s^2 (mtsIntuitiveResearchKitPSM.cpp). */
static const double Q_MIN[3] = {PSM_Q_MIN_1, PSM_Q_MIN_2, PSM_Q_MIN_3};
static const double Q_MAX[3] = {PSM_Q_MAX_1, PSM_Q_MAX_2, PSM_Q_MAX_3};
static const double V_MAX[3] = {PSM_V_MAX_1, PSM_V_MAX_2, PSM_V_MAX_3};
static const double A_MAX[3] = {PSM_A_MAX_1, PSM_A_MAX_2, PSM_A_MAX_3};
static const double PI = 3.14159265358979323846;
/* Peaks of the normalised quintic 10s^3 - 15s^4 + 6s^5: velocity 15/8, acceleration 10/sqrt(3). */
#define QUINTIC_PEAK_VELOCITY (15.0 / 8.0)
#define QUINTIC_PEAK_ACCELERATION (5.773502691896258)
#define TOL 1e-12

/* The communication time of the instance that holds m (the layer keeps it in ModelState). */
static double instance_time(const ModelData *m) {
    return ((const ModelState *)(const void *)((const char *)m - offsetof(ModelState, data)))->time;
}

static int outside_limits(int i, double q) { return q < Q_MIN[i] - TOL || q > Q_MAX[i] + TOL; }

fmi2Status model_validate(ModelInstance *comp) {
    const ModelData *m = &comp->state.data;
    int i, k;
    if (m->kind == 1) {
        for (i = 0; i < 3; i++) {
            double w = 2 * PI * m->frequency[i], a = m->amplitude[i];
            if (outside_limits(i, m->center[i] - a) || outside_limits(i, m->center[i] + a)) {
                fmu_log(comp, fmi2Error, "fmi2ExitInitializationMode: center[%d] +- amplitude[%d] = %g +- %g leaves "
                        "the joint limits [%g, %g]", i + 1, i + 1, m->center[i], a, Q_MIN[i], Q_MAX[i]);
                return fmi2Error;
            }
            if (a * w > V_MAX[i] * (1 + TOL) || a * w * w > A_MAX[i] * (1 + TOL)) {
                fmu_log(comp, fmi2Error, "fmi2ExitInitializationMode: sinusoid %d peaks at %g /s and %g /s^2, above "
                        "the dVRK limits %g and %g", i + 1, a * w, a * w * w, V_MAX[i], A_MAX[i]);
                return fmi2Error;
            }
        }
    } else {
        for (k = 0; k < m->n_waypoints; k++)
            for (i = 0; i < 3; i++)
                if (!isfinite(m->waypoints[k][i]) || outside_limits(i, m->waypoints[k][i])) {
                    fmu_log(comp, fmi2Error, "fmi2ExitInitializationMode: waypoints[%d,%d] = %g is outside the "
                            "joint limits [%g, %g]", k + 1, i + 1, m->waypoints[k][i], Q_MIN[i], Q_MAX[i]);
                    return fmi2Error;
                }
    }
    return fmi2OK;
}

void model_initialize(ModelData *m) {
    /* Segment timing of PointToPointTrajectory.__post_init__: the shortest duration for
     * which the quintic's peaks stay within v_max and a_max, over the three joints. */
    double t = 0.0;
    int k, i, n = m->n_waypoints < 2 ? 2 : (m->n_waypoints > MAX_WAYPOINTS ? MAX_WAYPOINTS : m->n_waypoints);
    for (k = 0; k + 1 < n; k++) {
        double dur = 1e-3;
        for (i = 0; i < 3; i++) {
            double d = fabs(m->waypoints[k + 1][i] - m->waypoints[k][i]);
            dur = fmax(dur, fmax(QUINTIC_PEAK_VELOCITY * d / V_MAX[i], sqrt(QUINTIC_PEAK_ACCELERATION * d / A_MAX[i])));
        }
        t += m->dwell;
        m->seg_start[k] = t;
        m->seg_duration[k] = dur;
        t += dur;
    }
    m->time = instance_time(m);
}

static void sample_sinusoid(ModelData *m, double t) {
    int i;
    for (i = 0; i < 3; i++) {
        double w = 2 * PI * m->frequency[i], a = m->amplitude[i];
        double s = sin(w * t + m->phase[i]), c = cos(w * t + m->phase[i]);
        m->q_ref[i] = m->center[i] + a * s;
        m->qd_ref[i] = a * w * c;
        m->qdd_ref[i] = -a * w * w * s;
    }
}

static void sample_p2p(ModelData *m, double t) {
    int n = m->n_waypoints, k = -1, i;
    double pos = 0.0, vel = 0.0, acc = 0.0, s = 0.0, dur = 1.0;
    const double *a, *b;
    while (k + 1 < n - 1 && m->seg_start[k + 1] <= t) k++;  /* searchsorted(starts, t, "right") - 1 */
    if (k >= 0) {
        dur = m->seg_duration[k];
        s = (t - m->seg_start[k]) / dur;
    }
    if (k < 0 || s >= 1.0) {  /* before the first move, or resting at the end of segment k */
        const double *p = m->waypoints[k < 0 ? 0 : k + 1];
        for (i = 0; i < 3; i++) {
            m->q_ref[i] = p[i];
            m->qd_ref[i] = 0.0;
            m->qdd_ref[i] = 0.0;
        }
        return;
    }
    pos = s * s * s * (10 - 15 * s + 6 * s * s);
    vel = 30 * s * s * (1 - s) * (1 - s) / dur;
    acc = 60 * s * (1 - s) * (1 - 2 * s) / (dur * dur);
    a = m->waypoints[k];
    b = m->waypoints[k + 1];
    for (i = 0; i < 3; i++) {
        double d = b[i] - a[i];
        m->q_ref[i] = a[i] + d * pos;
        m->qd_ref[i] = d * vel;
        m->qdd_ref[i] = d * acc;
    }
}

void model_calculate_outputs(ModelData *m, double t) {
    int i;
    (void)t; /* outputs follow the state alone */
    if (m->kind == 1)
        sample_sinusoid(m, m->time);
    else
        sample_p2p(m, m->time);
    for (i = 0; i < 3; i++) m->f_e[i] = m->f_e_const[i];
}

fmi2Status model_do_step(ModelInstance *comp, double t, double h) {
    comp->state.data.time = t + h;
    return fmi2OK;
}
