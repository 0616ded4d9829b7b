/* What the native controller FMUs (FGDSControllerNative, CTMControllerNative) share: the
 * controllers' nominal model, the computed-torque map both laws end in, their sample clock and
 * the checks of a sampled step. Compiled into each controller FMU against its own config.h, like the FMI
 * layer in src/ (the ModelInstance is used for logging only).
 */
#ifndef PSM_CONTROLLER_H
#define PSM_CONTROLLER_H

#include "fmu_model.h"
#include "psm_rigid_body.h"

/* RigidBodyModel(NOMINAL_INERTIA) of fgds_fmu/model (nominal_model()): what the controllers
 * believe the arm is. */
void psm_nominal_model(PsmRigidBody *rb);

/* tau = H(q) a + V(q, qd) + G(q) + J(q)^T F_e (N.m, N.m, N): the efforts that give the joint
 * acceleration a (rad/s2, rad/s2, m/s2) on the nominal model while the tool tip, tool_offset
 * (m) along the shaft, pushes with F_e (N, RCM frame) on the environment. */
void psm_computed_torque(const PsmRigidBody *rb, double tool_offset, const double q[3], const double qd[3],
                         const double a[3], const double f_e[3], double tau[3]);

/* fmi2OK if x[0..n-1] are all > 0, else a log line naming the parameter (name, or name[i]
 * for n > 1) and fmi2Error. For model_validate, at fmi2ExitInitializationMode. */
fmi2Status psm_check_positive(ModelInstance *comp, const char *name, const double x[], int n);

/* The sample clock (fgds_fmu/fmu/sampling.py, samples_in_step, the same float operations
 * in the same order): how many sample instants t0 + k*period, k = next_sample,
 * next_sample + 1, ..., fall in the step [t, t + h). An instant within
 * SAMPLE_RTOL*max(period, |t + h|) of t + h (derived.h) belongs to the next step, so a
 * master that accumulates its time still samples once per period. */
long long psm_samples_in_step(double t0, double period, long long next_sample, double t, double h);

/* fmi2OK if the three efforts are finite, else logged, fmi2Error: a non-finite effort (inputs
 * so large that the dynamics overflow) must not reach the plant. */
fmi2Status psm_check_effort(ModelInstance *comp, double t, const double tau[3]);

#endif
