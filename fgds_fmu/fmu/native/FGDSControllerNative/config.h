/* FGDSControllerNative: the FGDS law of fgds_fmu/control/dynamic_surface.py in C, with the
 * variables of the pythonfmu FGDSController.fmu (fgds_fmu/fmu/controller_slave.py) row for
 * row (names, value references, units, start values), so an SSP can swap one for the
 * other. Read by the shared layer (src/fmu_model.h) and by fgds_fmu/fmu/build.py: one
 * MODEL_VARIABLES row per line, literal numbers or constants of the generated derived.h. */
#ifndef FGDSCONTROLLERNATIVE_CONFIG_H
#define FGDSCONTROLLERNATIVE_CONFIG_H

#include "derived.h"
#include "fmi2TypesPlatform.h"
#include "fuzzy_gain.h"
#include "psm_rigid_body.h"

#define MODEL_IDENTIFIER "FGDSControllerNative"
#define MODEL_DESCRIPTION "Fuzzy Gain Dynamic Surface torque controller of the da Vinci PSM joints 1-3 (eqs. 8-15, Table I) in C, no Python at run time; the variables of FGDSController.fmu. @SAMPLED_CONTROLLER_SEMANTICS@ Errors answer fmi2Error with a log line, logged even with logging off: parameters violating Theorem 1 or the law's bounds (period <= 0 included) at fmi2ExitInitializationMode, non-finite inputs at fmi2SetReal, a non-finite effort at fmi2DoStep (the state at t is kept); fmi2Reset or fmi2SetFMUstate recovers."
#define DEFAULT_STOP_TIME 10.0
#define DEFAULT_STEP_SIZE 0.001
/* psm/: the rigid-body dynamics shared with PSMPlant; controller/: the nominal model and the
 * computed-torque map shared with CTMControllerNative. */
#define MODEL_SOURCE_DIRS "psm controller"
/* Direct feedthrough of a sampled law: tau[i] depends on every input but qdd_ref; K1[i],
 * K2[i] and S2[i] on joint i's q_ref, qd_ref, q, qd (S2 through x2f(0) = xbar2(0)); S1[i]
 * on q_ref[i] and q[i]. */
#define MODEL_FEEDTHROUGH "tau[1]: q_ref[1], q_ref[2], q_ref[3], qd_ref[1], qd_ref[2], qd_ref[3], q[1], q[2], q[3], qd[1], qd[2], qd[3], F_e[1], F_e[2], F_e[3]; tau[2]: q_ref[1], q_ref[2], q_ref[3], qd_ref[1], qd_ref[2], qd_ref[3], q[1], q[2], q[3], qd[1], qd[2], qd[3], F_e[1], F_e[2], F_e[3]; tau[3]: q_ref[1], q_ref[2], q_ref[3], qd_ref[1], qd_ref[2], qd_ref[3], q[1], q[2], q[3], qd[1], qd[2], qd[3], F_e[1], F_e[2], F_e[3]; K1[1]: q_ref[1], qd_ref[1], q[1], qd[1]; K1[2]: q_ref[2], qd_ref[2], q[2], qd[2]; K1[3]: q_ref[3], qd_ref[3], q[3], qd[3]; K2[1]: q_ref[1], qd_ref[1], q[1], qd[1]; K2[2]: q_ref[2], qd_ref[2], q[2], qd[2]; K2[3]: q_ref[3], qd_ref[3], q[3], qd[3]; S1[1]: q_ref[1], q[1]; S1[2]: q_ref[2], q[2]; S1[3]: q_ref[3], q[3]; S2[1]: q_ref[1], qd_ref[1], q[1], qd[1]; S2[2]: q_ref[2], qd_ref[2], q[2], qd[2]; S2[3]: q_ref[3], qd_ref[3], q[3], qd[3]"

typedef struct {
    /* inputs, measured or sampled at the communication point t: rad|m, per s, per s2, N */
    double q_ref[3], qd_ref[3], qdd_ref[3];
    double q[3], qd[3];
    double f_e[3];           /* tool-tip force, RCM frame */
    /* outputs of the last sample, held until the next one */
    double tau[3];           /* N.m, N.m, N */
    double k1[3], k2[3];     /* 1/s */
    double s1[3];            /* rad, rad, m */
    double s2[3];            /* rad/s, rad/s, m/s */
    /* parameters: FGDSParams of dynamic_surface.py, then the tip offset */
    double period, tau2;     /* s */
    double epsilon;
    double k1_min[3], k1_max[3];  /* 1/s */
    double s1_scale[3], ds1_scale[3];
    double sigma;
    double tool_offset;      /* m */
    /* state of the filter (11): x2f (rad/s, rad/s, m/s), and whether it holds a value yet
     * (before the first step it starts at xbar2) */
    double x2f[3];
    fmi2Boolean initialised;
    /* the sample clock: index k of the next sample instant t0 + k*period (psm_controller.h) */
    long long next_sample;
    /* derived from the parameters at initialization */
    PsmRigidBody nominal;
    FuzzyGain fuzzy;
    double decay;            /* exp(-period/tau2) */
    double inv_tau2;         /* 1/s */
} ModelData;

/* X(type, field, name, causality, variability, unit, start, min, max, description).
 * Value reference = row index, in the order of controller_slave.py (inputs, outputs,
 * FGDSParams fields, tool_offset); start values are the FGDSParams defaults, named in derived.h (FGDS_*). The table's
 * bounds are inclusive; the strict ones and Theorem 1 are checked in model_validate. */
#define MODEL_VARIABLES(X) \
    X(Real, q_ref[0], "q_ref[1]", input, continuous, "rad", 0.0, NOMIN, NOMAX, "reference position at t, yaw") \
    X(Real, q_ref[1], "q_ref[2]", input, continuous, "rad", 0.0, NOMIN, NOMAX, "reference position at t, pitch") \
    X(Real, q_ref[2], "q_ref[3]", input, continuous, "m", 0.0, NOMIN, NOMAX, "reference position at t, insertion") \
    X(Real, qd_ref[0], "qd_ref[1]", input, continuous, "rad/s", 0.0, NOMIN, NOMAX, "reference velocity at t, yaw") \
    X(Real, qd_ref[1], "qd_ref[2]", input, continuous, "rad/s", 0.0, NOMIN, NOMAX, "reference velocity at t, pitch") \
    X(Real, qd_ref[2], "qd_ref[3]", input, continuous, "m/s", 0.0, NOMIN, NOMAX, "reference velocity at t, insertion") \
    X(Real, qdd_ref[0], "qdd_ref[1]", input, continuous, "rad/s2", 0.0, NOMIN, NOMAX, "reference acceleration at t (not used by the FGDS law), yaw") \
    X(Real, qdd_ref[1], "qdd_ref[2]", input, continuous, "rad/s2", 0.0, NOMIN, NOMAX, "reference acceleration at t (not used by the FGDS law), pitch") \
    X(Real, qdd_ref[2], "qdd_ref[3]", input, continuous, "m/s2", 0.0, NOMIN, NOMAX, "reference acceleration at t (not used by the FGDS law), insertion") \
    X(Real, q[0], "q[1]", input, continuous, "rad", 0.0, NOMIN, NOMAX, "measured position at t, yaw") \
    X(Real, q[1], "q[2]", input, continuous, "rad", 0.0, NOMIN, NOMAX, "measured position at t, pitch") \
    X(Real, q[2], "q[3]", input, continuous, "m", 0.0, NOMIN, NOMAX, "measured position at t, insertion") \
    X(Real, qd[0], "qd[1]", input, continuous, "rad/s", 0.0, NOMIN, NOMAX, "measured velocity at t, yaw") \
    X(Real, qd[1], "qd[2]", input, continuous, "rad/s", 0.0, NOMIN, NOMAX, "measured velocity at t, pitch") \
    X(Real, qd[2], "qd[3]", input, continuous, "m/s", 0.0, NOMIN, NOMAX, "measured velocity at t, insertion") \
    X(Real, f_e[0], "F_e[1]", input, continuous, "N", 0.0, NOMIN, NOMAX, "measured interaction force at the tool tip, x of the RCM frame") \
    X(Real, f_e[1], "F_e[2]", input, continuous, "N", 0.0, NOMIN, NOMAX, "measured interaction force at the tool tip, y of the RCM frame") \
    X(Real, f_e[2], "F_e[3]", input, continuous, "N", 0.0, NOMIN, NOMAX, "measured interaction force at the tool tip, z of the RCM frame") \
    X(Real, tau[0], "tau[1]", output, discrete, "N.m", 0.0, NOMIN, NOMAX, "joint effort of the last sample, held until the next one, eq. (15), yaw") \
    X(Real, tau[1], "tau[2]", output, discrete, "N.m", 0.0, NOMIN, NOMAX, "joint effort of the last sample, held until the next one, eq. (15), pitch") \
    X(Real, tau[2], "tau[3]", output, discrete, "N", 0.0, NOMIN, NOMAX, "joint effort of the last sample, held until the next one, eq. (15), insertion") \
    X(Real, k1[0], "K1[1]", output, discrete, "1/s", 0.0, NOMIN, NOMAX, "fuzzy gain K1 of the last sample (Table I), yaw") \
    X(Real, k1[1], "K1[2]", output, discrete, "1/s", 0.0, NOMIN, NOMAX, "fuzzy gain K1 of the last sample (Table I), pitch") \
    X(Real, k1[2], "K1[3]", output, discrete, "1/s", 0.0, NOMIN, NOMAX, "fuzzy gain K1 of the last sample (Table I), insertion") \
    X(Real, k2[0], "K2[1]", output, discrete, "1/s", 0.0, NOMIN, NOMAX, "K2 = epsilon*K1 of the last sample, yaw") \
    X(Real, k2[1], "K2[2]", output, discrete, "1/s", 0.0, NOMIN, NOMAX, "K2 = epsilon*K1 of the last sample, pitch") \
    X(Real, k2[2], "K2[3]", output, discrete, "1/s", 0.0, NOMIN, NOMAX, "K2 = epsilon*K1 of the last sample, insertion") \
    X(Real, s1[0], "S1[1]", output, discrete, "rad", 0.0, NOMIN, NOMAX, "first surface S1 = q - q_ref of the last sample, eq. (8), yaw") \
    X(Real, s1[1], "S1[2]", output, discrete, "rad", 0.0, NOMIN, NOMAX, "first surface S1 = q - q_ref of the last sample, eq. (8), pitch") \
    X(Real, s1[2], "S1[3]", output, discrete, "m", 0.0, NOMIN, NOMAX, "first surface S1 = q - q_ref of the last sample, eq. (8), insertion") \
    X(Real, s2[0], "S2[1]", output, discrete, "rad/s", 0.0, NOMIN, NOMAX, "second surface S2 = qd - x2f of the last sample, eq. (12), yaw") \
    X(Real, s2[1], "S2[2]", output, discrete, "rad/s", 0.0, NOMIN, NOMAX, "second surface S2 = qd - x2f of the last sample, eq. (12), pitch") \
    X(Real, s2[2], "S2[3]", output, discrete, "m/s", 0.0, NOMIN, NOMAX, "second surface S2 = qd - x2f of the last sample, eq. (12), insertion") \
    X(Real, period, "period", parameter, fixed, "s", FGDS_PERIOD, 0.0, NOMAX, "control period T (> 0): the internal sample clock, any communication step is accepted") \
    X(Real, tau2, "tau2", parameter, fixed, "s", FGDS_TAU2, 0.0, NOMAX, "time constant of the filter (11); Theorem 1 needs tau2 < 0.8 s") \
    X(Real, epsilon, "epsilon", parameter, fixed, "", FGDS_EPSILON, 0.0, NOMAX, "K2 = epsilon*K1; Theorem 1 needs epsilon*min(k1_min) > 1.25") \
    X(Real, k1_min[0], "k1_min[1]", parameter, fixed, "1/s", FGDS_K1_MIN_1, 0.0, NOMAX, "lower end of the fuzzy gain K1 (Theorem 1: > 2), yaw") \
    X(Real, k1_min[1], "k1_min[2]", parameter, fixed, "1/s", FGDS_K1_MIN_2, 0.0, NOMAX, "lower end of the fuzzy gain K1 (Theorem 1: > 2), pitch") \
    X(Real, k1_min[2], "k1_min[3]", parameter, fixed, "1/s", FGDS_K1_MIN_3, 0.0, NOMAX, "lower end of the fuzzy gain K1 (Theorem 1: > 2), insertion") \
    X(Real, k1_max[0], "k1_max[1]", parameter, fixed, "1/s", FGDS_K1_MAX_1, 0.0, NOMAX, "upper end of the fuzzy gain K1 (> k1_min; max(K1, K2)*period <= 0.2), yaw") \
    X(Real, k1_max[1], "k1_max[2]", parameter, fixed, "1/s", FGDS_K1_MAX_2, 0.0, NOMAX, "upper end of the fuzzy gain K1 (> k1_min; max(K1, K2)*period <= 0.2), pitch") \
    X(Real, k1_max[2], "k1_max[3]", parameter, fixed, "1/s", FGDS_K1_MAX_3, 0.0, NOMAX, "upper end of the fuzzy gain K1 (> k1_min; max(K1, K2)*period <= 0.2), insertion") \
    X(Real, s1_scale[0], "s1_scale[1]", parameter, fixed, "rad", FGDS_S1_SCALE_1, 0.0, NOMAX, "S1 that counts as Big for the fuzzy gain (> 0), yaw") \
    X(Real, s1_scale[1], "s1_scale[2]", parameter, fixed, "rad", FGDS_S1_SCALE_2, 0.0, NOMAX, "S1 that counts as Big for the fuzzy gain (> 0), pitch") \
    X(Real, s1_scale[2], "s1_scale[3]", parameter, fixed, "m", FGDS_S1_SCALE_3, 0.0, NOMAX, "S1 that counts as Big for the fuzzy gain (> 0), insertion") \
    X(Real, ds1_scale[0], "ds1_scale[1]", parameter, fixed, "rad/s", FGDS_DS1_SCALE_1, 0.0, NOMAX, "dS1 that counts as Big for the fuzzy gain (> 0), yaw") \
    X(Real, ds1_scale[1], "ds1_scale[2]", parameter, fixed, "rad/s", FGDS_DS1_SCALE_2, 0.0, NOMAX, "dS1 that counts as Big for the fuzzy gain (> 0), pitch") \
    X(Real, ds1_scale[2], "ds1_scale[3]", parameter, fixed, "m/s", FGDS_DS1_SCALE_3, 0.0, NOMAX, "dS1 that counts as Big for the fuzzy gain (> 0), insertion") \
    X(Real, sigma, "sigma", parameter, fixed, "", FGDS_SIGMA, 0.1, 2.0, "width of the input Gaussians of the fuzzy gain (normalised; default: neighbours cross at 1/2)") \
    X(Real, tool_offset, "tool_offset", parameter, fixed, "m", PSM_TOOL_OFFSET, NOMIN, NOMAX, "tool-tip distance along the shaft from the adaptor (F_e acts there)")

#endif
