/* Shared part of the native controller FMUs, see psm_controller.h. */
#include <math.h>

#include "derived.h"
#include "psm_controller.h"
#include "psm_kinematics.h"

void psm_nominal_model(PsmRigidBody *rb) {
    /* NOMINAL_INERTIA and GRAVITY of fgds_fmu/model/parameters.py, through derived.h:
     * bodies yaw, pitch, carriage, counterweight: mass kg, centre of mass m in the joint
     * frame, inertia about it kg.m2 (xx, yy, zz, xy, xz, yz). */
    static const BodyParams NOMINAL[4] = {
        {NOMINAL_YAW_MASS, {NOMINAL_YAW_COM_1, NOMINAL_YAW_COM_2, NOMINAL_YAW_COM_3},
         {NOMINAL_YAW_IXX, NOMINAL_YAW_IYY, NOMINAL_YAW_IZZ, NOMINAL_YAW_IXY, NOMINAL_YAW_IXZ, NOMINAL_YAW_IYZ}},
        {NOMINAL_PITCH_MASS, {NOMINAL_PITCH_COM_1, NOMINAL_PITCH_COM_2, NOMINAL_PITCH_COM_3},
         {NOMINAL_PITCH_IXX, NOMINAL_PITCH_IYY, NOMINAL_PITCH_IZZ, NOMINAL_PITCH_IXY, NOMINAL_PITCH_IXZ, NOMINAL_PITCH_IYZ}},
        {NOMINAL_CARRIAGE_MASS, {NOMINAL_CARRIAGE_COM_1, NOMINAL_CARRIAGE_COM_2, NOMINAL_CARRIAGE_COM_3},
         {NOMINAL_CARRIAGE_IXX, NOMINAL_CARRIAGE_IYY, NOMINAL_CARRIAGE_IZZ, NOMINAL_CARRIAGE_IXY, NOMINAL_CARRIAGE_IXZ, NOMINAL_CARRIAGE_IYZ}},
        {NOMINAL_COUNTERWEIGHT_MASS, {NOMINAL_COUNTERWEIGHT_COM_1, NOMINAL_COUNTERWEIGHT_COM_2, NOMINAL_COUNTERWEIGHT_COM_3},
         {NOMINAL_COUNTERWEIGHT_IXX, NOMINAL_COUNTERWEIGHT_IYY, NOMINAL_COUNTERWEIGHT_IZZ, NOMINAL_COUNTERWEIGHT_IXY, NOMINAL_COUNTERWEIGHT_IXZ, NOMINAL_COUNTERWEIGHT_IYZ}},
    };
    const double carriage_com = NOMINAL_CARRIAGE_COM, counterweight_com = NOMINAL_COUNTERWEIGHT_COM; /* m, z3 */
    const double gravity = NOMINAL_GRAVITY;                                                      /* m/s2 */
    psm_rigid_body_setup(rb, NOMINAL, carriage_com, counterweight_com, 1.0, 1.0, gravity);
}

void psm_computed_torque(const PsmRigidBody *rb, double tool_offset, const double q[3], const double qd[3],
                         const double a[3], const double f_e[3], double tau[3]) {
    double h[3][3], nle[3];
    int i;
    /* H a + (V + G) from the terms of psm_rigid_body.h (the generated closed form): the
     * quantity pinocchio's RNEA computes in one pass (RigidBodyModel.inverse_dynamics),
     * equal up to rounding; evaluated this way so the plant and the controllers share one
     * dynamics code. */
    psm_rigid_body_terms(rb, q, qd, h, nle);
    for (i = 0; i < 3; i++) tau[i] = h[i][0] * a[0] + h[i][1] * a[1] + h[i][2] * a[2] + nle[i];
    /* + J^T F_e (skipped for F_e = 0, as the Python laws do) */
    if (f_e[0] != 0.0 || f_e[1] != 0.0 || f_e[2] != 0.0) psm_add_tip_force(q, tool_offset, f_e, 1.0, tau);
}

fmi2Status psm_check_positive(ModelInstance *comp, const char *name, const double x[], int n) {
    int i;
    for (i = 0; i < n; i++) {
        if (x[i] > 0.0) continue;
        if (n == 1)
            fmu_log(comp, fmi2Error, "fmi2ExitInitializationMode: parameter %s = %g must be > 0", name, x[i]);
        else
            fmu_log(comp, fmi2Error, "fmi2ExitInitializationMode: parameter %s[%d] = %g must be > 0", name, i + 1,
                    x[i]);
        return fmi2Error;
    }
    return fmi2OK;
}

long long psm_samples_in_step(double t0, double period, long long next_sample, double t, double h) {
    const double end = t + h;
    const double limit = end - SAMPLE_RTOL * fmax(period, fabs(end));
    long long n = 0;
    while (t0 + (double)(next_sample + n) * period < limit) n++;
    return n;
}

fmi2Status psm_check_effort(ModelInstance *comp, double t, const double tau[3]) {
    int i;
    for (i = 0; i < 3; i++) {
        if (isfinite(tau[i])) continue;
        fmu_log(comp, fmi2Error,
                "fmi2DoStep: the effort tau[%d] = %g computed at t = %.17g s is not finite; the state at t is kept",
                i + 1, tau[i], t);
        return fmi2Error;
    }
    return fmi2OK;
}
