/* CTMControllerNative: the computed-torque law of fgds_fmu/control/computed_torque.py (the
 * paper's Case I) in C, with the variables of the pythonfmu CTMController.fmu
 * (fgds_fmu/fmu/controller_slave.py) row for row, so an SSP can swap one for the other.
 * Read by the shared layer (src/fmu_model.h) and by fgds_fmu/fmu/build.py: one
 * MODEL_VARIABLES row per line, literal numbers or constants of the generated derived.h. */
#ifndef CTMCONTROLLERNATIVE_CONFIG_H
#define CTMCONTROLLERNATIVE_CONFIG_H

#include "derived.h"
#include "fmi2TypesPlatform.h"
#include "psm_rigid_body.h"

#define MODEL_IDENTIFIER "CTMControllerNative"
#define MODEL_DESCRIPTION "Computed-torque controller of the da Vinci PSM joints 1-3 (the paper's Case I) in C, no Python at run time; the variables of CTMController.fmu. @SAMPLED_CONTROLLER_SEMANTICS@ Errors answer fmi2Error with a log line, logged even with logging off: non-positive gains or period at fmi2ExitInitializationMode, non-finite inputs at fmi2SetReal, a non-finite effort at fmi2DoStep (the state at t is kept); fmi2Reset or fmi2SetFMUstate recovers."
#define DEFAULT_STOP_TIME 10.0
#define DEFAULT_STEP_SIZE 0.001
/* psm/: the rigid-body dynamics shared with PSMPlant; controller/: the nominal model and the
 * computed-torque map shared with FGDSControllerNative. */
#define MODEL_SOURCE_DIRS "psm controller"
/* Direct feedthrough: every effort depends on every input. */
#define MODEL_FEEDTHROUGH "tau[1]: q_ref[1], q_ref[2], q_ref[3], qd_ref[1], qd_ref[2], qd_ref[3], qdd_ref[1], qdd_ref[2], qdd_ref[3], q[1], q[2], q[3], qd[1], qd[2], qd[3], F_e[1], F_e[2], F_e[3]; tau[2]: q_ref[1], q_ref[2], q_ref[3], qd_ref[1], qd_ref[2], qd_ref[3], qdd_ref[1], qdd_ref[2], qdd_ref[3], q[1], q[2], q[3], qd[1], qd[2], qd[3], F_e[1], F_e[2], F_e[3]; tau[3]: q_ref[1], q_ref[2], q_ref[3], qd_ref[1], qd_ref[2], qd_ref[3], qdd_ref[1], qdd_ref[2], qdd_ref[3], q[1], q[2], q[3], qd[1], qd[2], qd[3], F_e[1], F_e[2], F_e[3]"

typedef struct {
    /* inputs, measured or sampled at the communication point t: rad|m, per s, per s2, N */
    double q_ref[3], qd_ref[3], qdd_ref[3];
    double q[3], qd[3];
    double f_e[3];           /* tool-tip force, RCM frame */
    /* output of the last sample, held until the next one */
    double tau[3];           /* N.m, N.m, N */
    /* parameters: CTMParams of computed_torque.py, then the tip offset */
    double kp[3];            /* 1/s2 */
    double kd[3];            /* 1/s */
    double period;           /* s */
    double tool_offset;      /* m */
    /* the sample clock: index k of the next sample instant t0 + k*period (psm_controller.h) */
    long long next_sample;
    /* derived at initialization */
    PsmRigidBody nominal;
} ModelData;

/* X(type, field, name, causality, variability, unit, start, min, max, description).
 * Value reference = row index, in the order of controller_slave.py (inputs, outputs,
 * CTMParams fields, tool_offset); start values are the CTMParams defaults (Section IV.A), named in derived.h (CTM_*).
 * The table's bounds are inclusive; the strict ones are checked in model_validate. */
#define MODEL_VARIABLES(X) \
    X(Real, q_ref[0], "q_ref[1]", input, continuous, "rad", 0.0, NOMIN, NOMAX, "reference position at t, yaw") \
    X(Real, q_ref[1], "q_ref[2]", input, continuous, "rad", 0.0, NOMIN, NOMAX, "reference position at t, pitch") \
    X(Real, q_ref[2], "q_ref[3]", input, continuous, "m", 0.0, NOMIN, NOMAX, "reference position at t, insertion") \
    X(Real, qd_ref[0], "qd_ref[1]", input, continuous, "rad/s", 0.0, NOMIN, NOMAX, "reference velocity at t, yaw") \
    X(Real, qd_ref[1], "qd_ref[2]", input, continuous, "rad/s", 0.0, NOMIN, NOMAX, "reference velocity at t, pitch") \
    X(Real, qd_ref[2], "qd_ref[3]", input, continuous, "m/s", 0.0, NOMIN, NOMAX, "reference velocity at t, insertion") \
    X(Real, qdd_ref[0], "qdd_ref[1]", input, continuous, "rad/s2", 0.0, NOMIN, NOMAX, "reference acceleration at t, yaw") \
    X(Real, qdd_ref[1], "qdd_ref[2]", input, continuous, "rad/s2", 0.0, NOMIN, NOMAX, "reference acceleration at t, pitch") \
    X(Real, qdd_ref[2], "qdd_ref[3]", input, continuous, "m/s2", 0.0, NOMIN, NOMAX, "reference acceleration at t, insertion") \
    X(Real, q[0], "q[1]", input, continuous, "rad", 0.0, NOMIN, NOMAX, "measured position at t, yaw") \
    X(Real, q[1], "q[2]", input, continuous, "rad", 0.0, NOMIN, NOMAX, "measured position at t, pitch") \
    X(Real, q[2], "q[3]", input, continuous, "m", 0.0, NOMIN, NOMAX, "measured position at t, insertion") \
    X(Real, qd[0], "qd[1]", input, continuous, "rad/s", 0.0, NOMIN, NOMAX, "measured velocity at t, yaw") \
    X(Real, qd[1], "qd[2]", input, continuous, "rad/s", 0.0, NOMIN, NOMAX, "measured velocity at t, pitch") \
    X(Real, qd[2], "qd[3]", input, continuous, "m/s", 0.0, NOMIN, NOMAX, "measured velocity at t, insertion") \
    X(Real, f_e[0], "F_e[1]", input, continuous, "N", 0.0, NOMIN, NOMAX, "measured interaction force at the tool tip, x of the RCM frame") \
    X(Real, f_e[1], "F_e[2]", input, continuous, "N", 0.0, NOMIN, NOMAX, "measured interaction force at the tool tip, y of the RCM frame") \
    X(Real, f_e[2], "F_e[3]", input, continuous, "N", 0.0, NOMIN, NOMAX, "measured interaction force at the tool tip, z of the RCM frame") \
    X(Real, tau[0], "tau[1]", output, discrete, "N.m", 0.0, NOMIN, NOMAX, "joint effort of the last sample, held until the next one, computed torque, yaw") \
    X(Real, tau[1], "tau[2]", output, discrete, "N.m", 0.0, NOMIN, NOMAX, "joint effort of the last sample, held until the next one, computed torque, pitch") \
    X(Real, tau[2], "tau[3]", output, discrete, "N", 0.0, NOMIN, NOMAX, "joint effort of the last sample, held until the next one, computed torque, insertion") \
    X(Real, kp[0], "kp[1]", parameter, fixed, "1/s2", CTM_KP_1, 0.0, NOMAX, "position gain Kp (> 0), Section IV.A, yaw") \
    X(Real, kp[1], "kp[2]", parameter, fixed, "1/s2", CTM_KP_2, 0.0, NOMAX, "position gain Kp (> 0), Section IV.A, pitch") \
    X(Real, kp[2], "kp[3]", parameter, fixed, "1/s2", CTM_KP_3, 0.0, NOMAX, "position gain Kp (> 0), Section IV.A, insertion") \
    X(Real, kd[0], "kd[1]", parameter, fixed, "1/s", CTM_KD_1, 0.0, NOMAX, "velocity gain Kd (> 0), Section IV.A, yaw") \
    X(Real, kd[1], "kd[2]", parameter, fixed, "1/s", CTM_KD_2, 0.0, NOMAX, "velocity gain Kd (> 0), Section IV.A, pitch") \
    X(Real, kd[2], "kd[3]", parameter, fixed, "1/s", CTM_KD_3, 0.0, NOMAX, "velocity gain Kd (> 0), Section IV.A, insertion") \
    X(Real, period, "period", parameter, fixed, "s", CTM_PERIOD, 0.0, NOMAX, "control period T (> 0): the internal sample clock, any communication step is accepted") \
    X(Real, tool_offset, "tool_offset", parameter, fixed, "m", PSM_TOOL_OFFSET, NOMIN, NOMAX, "tool-tip distance along the shaft from the adaptor (F_e acts there)")

#endif
