/* Shared part of the native controller FMUs, see psm_controller.h. */
#include <math.h>

#include "derived.h"
#include "psm_controller.h"
#include "psm_kinematics.h"

void psm_nominal_model(PsmRigidBody *rb) {
    /* NOMINAL_INERTIA of fgds_fmu/model/parameters.py (Fontanelli 2017 insertion stage,
     * CAD-mass yaw and pitch), bodies yaw, pitch, carriage, counterweight: mass kg, centre
     * of mass m in the joint frame, inertia about it kg.m2 (xx, yy, zz, xy, xz, yz).
     * tests/fmu/test_native_controller.py compares every effort with the Python controller
     * on nominal_model(), so a change there fails until this table follows. */
    static const BodyParams NOMINAL[4] = {
        {1.4705, {0.0, 0.0, 0.0150}, {0.0012, 0.0012, 0.0010, 0.0, 0.0, 0.0}},
        {3.78, {-0.0060, 0.0, -0.0065}, {0.1500, 0.0200, 0.1500, 0.0, 0.0, 0.0}},
        {0.2377, {0.0, 0.0, 0.0}, {0.0030, 0.0030, 0.0003, 0.0, 0.0, 0.0}},
        {0.179, {0.0, 0.0, 0.0}, {0.0030, 0.0030, 0.0003, 0.0, 0.0, 0.0}},
    };
    const double carriage_com = 0.0, counterweight_com = 0.195; /* m along z3 */
    const double gravity = 9.81;                                /* m/s2, parameters.py GRAVITY */
    psm_rigid_body_setup(rb, NOMINAL, carriage_com, counterweight_com, 1.0, 1.0, gravity);
}

void psm_computed_torque(const PsmRigidBody *rb, double tool_offset, const double q[3], const double qd[3],
                         const double a[3], const double f_e[3], double tau[3]) {
    double h[3][3], nle[3];
    int i;
    /* H a + (V + G) from the CRBA mass matrix and the Newton-Euler bias of psm_rigid_body.c:
     * the quantity pinocchio's RNEA computes in one pass (RigidBodyModel.inverse_dynamics),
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
