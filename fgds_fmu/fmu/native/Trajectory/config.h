/* Trajectory: the reference trajectories of fgds_fmu/trajectory.py as an FMI 2.0
 * co-simulation FMU (no inputs; outputs are a function of time only, so they have no
 * direct feedthrough). Read by the shared layer (src/fmu_model.h) and by
 * fgds_fmu/fmu/build.py: one MODEL_VARIABLES row per line, literal numbers only (its C includes derived.h). */
#ifndef TRAJECTORY_CONFIG_H
#define TRAJECTORY_CONFIG_H

#include "fmi2TypesPlatform.h"

#define MODEL_IDENTIFIER "Trajectory"
#define MODEL_DESCRIPTION "Reference position, velocity and acceleration of the da Vinci PSM joints 1-3 (fgds_fmu.trajectory): per-joint sinusoids or rest-to-rest quintic moves timed to the dVRK limits, and a constant interaction force F_e; outputs at t after a step to t"
#define DEFAULT_STOP_TIME 10.0
#define DEFAULT_STEP_SIZE 0.001
#define MODEL_FEEDTHROUGH ""

#define MAX_WAYPOINTS 8

typedef struct {
    /* outputs */
    double q_ref[3];     /* rad, rad, m */
    double qd_ref[3];    /* rad/s, rad/s, m/s */
    double qdd_ref[3];   /* rad/s2, rad/s2, m/s2 */
    double f_e[3];       /* N */
    /* parameters: SinusoidTrajectory and PointToPointTrajectory of trajectory.py */
    fmi2Integer kind;
    double center[3], amplitude[3], frequency[3], phase[3];
    fmi2Integer n_waypoints;
    double waypoints[MAX_WAYPOINTS][3];
    double dwell;        /* s */
    double f_e_const[3]; /* N */
    /* derived at initialization: start and duration of each quintic segment (s) */
    double seg_start[MAX_WAYPOINTS - 1], seg_duration[MAX_WAYPOINTS - 1];
    double time;         /* s, the time the outputs are for */
} ModelData;

/* X(type, field, name, causality, variability, unit, start, min, max, description).
 * Start values are the defaults of trajectory.py. Frequencies in 1/s (Hz). */
#define MODEL_VARIABLES(X) \
    X(Real, q_ref[0], "q_ref[1]", output, continuous, "rad", 0.0, NOMIN, NOMAX, "reference position, yaw") \
    X(Real, q_ref[1], "q_ref[2]", output, continuous, "rad", 0.0, NOMIN, NOMAX, "reference position, pitch") \
    X(Real, q_ref[2], "q_ref[3]", output, continuous, "m", 0.0, NOMIN, NOMAX, "reference position, insertion") \
    X(Real, qd_ref[0], "qd_ref[1]", output, continuous, "rad/s", 0.0, NOMIN, NOMAX, "reference velocity, yaw") \
    X(Real, qd_ref[1], "qd_ref[2]", output, continuous, "rad/s", 0.0, NOMIN, NOMAX, "reference velocity, pitch") \
    X(Real, qd_ref[2], "qd_ref[3]", output, continuous, "m/s", 0.0, NOMIN, NOMAX, "reference velocity, insertion") \
    X(Real, qdd_ref[0], "qdd_ref[1]", output, continuous, "rad/s2", 0.0, NOMIN, NOMAX, "reference acceleration, yaw") \
    X(Real, qdd_ref[1], "qdd_ref[2]", output, continuous, "rad/s2", 0.0, NOMIN, NOMAX, "reference acceleration, pitch") \
    X(Real, qdd_ref[2], "qdd_ref[3]", output, continuous, "m/s2", 0.0, NOMIN, NOMAX, "reference acceleration, insertion") \
    X(Real, f_e[0], "F_e[1]", output, continuous, "N", 0.0, NOMIN, NOMAX, "interaction force at the tool tip, x of the RCM frame (= F_e_const)") \
    X(Real, f_e[1], "F_e[2]", output, continuous, "N", 0.0, NOMIN, NOMAX, "interaction force at the tool tip, y of the RCM frame (= F_e_const)") \
    X(Real, f_e[2], "F_e[3]", output, continuous, "N", 0.0, NOMIN, NOMAX, "interaction force at the tool tip, z of the RCM frame (= F_e_const)") \
    X(Integer, kind, "kind", parameter, fixed, "", 1, 1, 2, "1 = per-joint sinusoids, 2 = point-to-point quintic moves through the waypoints") \
    X(Real, center[0], "center[1]", parameter, fixed, "rad", 0.0, NOMIN, NOMAX, "sinusoid centre, yaw") \
    X(Real, center[1], "center[2]", parameter, fixed, "rad", 0.0, NOMIN, NOMAX, "sinusoid centre, pitch") \
    X(Real, center[2], "center[3]", parameter, fixed, "m", 0.12, NOMIN, NOMAX, "sinusoid centre, insertion") \
    X(Real, amplitude[0], "amplitude[1]", parameter, fixed, "rad", 0.4, 0.0, NOMAX, "sinusoid amplitude (>= 0), yaw") \
    X(Real, amplitude[1], "amplitude[2]", parameter, fixed, "rad", 0.3, 0.0, NOMAX, "sinusoid amplitude (>= 0), pitch") \
    X(Real, amplitude[2], "amplitude[3]", parameter, fixed, "m", 0.06, 0.0, NOMAX, "sinusoid amplitude (>= 0), insertion") \
    X(Real, frequency[0], "frequency[1]", parameter, fixed, "1/s", 0.2, 0.0, NOMAX, "sinusoid frequency (>= 0), yaw") \
    X(Real, frequency[1], "frequency[2]", parameter, fixed, "1/s", 0.25, 0.0, NOMAX, "sinusoid frequency (>= 0), pitch") \
    X(Real, frequency[2], "frequency[3]", parameter, fixed, "1/s", 0.2, 0.0, NOMAX, "sinusoid frequency (>= 0), insertion") \
    X(Real, phase[0], "phase[1]", parameter, fixed, "rad", -1.5707963267948966, NOMIN, NOMAX, "sinusoid phase, yaw") \
    X(Real, phase[1], "phase[2]", parameter, fixed, "rad", -1.5707963267948966, NOMIN, NOMAX, "sinusoid phase, pitch") \
    X(Real, phase[2], "phase[3]", parameter, fixed, "rad", -1.5707963267948966, NOMIN, NOMAX, "sinusoid phase, insertion") \
    X(Integer, n_waypoints, "n_waypoints", parameter, fixed, "", 4, 2, 8, "number of waypoints used (kind = 2)") \
    X(Real, waypoints[0][0], "waypoints[1,1]", parameter, fixed, "rad", 0.0, NOMIN, NOMAX, "waypoint 1, yaw") \
    X(Real, waypoints[0][1], "waypoints[1,2]", parameter, fixed, "rad", 0.0, NOMIN, NOMAX, "waypoint 1, pitch") \
    X(Real, waypoints[0][2], "waypoints[1,3]", parameter, fixed, "m", 0.05, NOMIN, NOMAX, "waypoint 1, insertion") \
    X(Real, waypoints[1][0], "waypoints[2,1]", parameter, fixed, "rad", 0.5, NOMIN, NOMAX, "waypoint 2, yaw") \
    X(Real, waypoints[1][1], "waypoints[2,2]", parameter, fixed, "rad", 0.3, NOMIN, NOMAX, "waypoint 2, pitch") \
    X(Real, waypoints[1][2], "waypoints[2,3]", parameter, fixed, "m", 0.15, NOMIN, NOMAX, "waypoint 2, insertion") \
    X(Real, waypoints[2][0], "waypoints[3,1]", parameter, fixed, "rad", -0.4, NOMIN, NOMAX, "waypoint 3, yaw") \
    X(Real, waypoints[2][1], "waypoints[3,2]", parameter, fixed, "rad", -0.2, NOMIN, NOMAX, "waypoint 3, pitch") \
    X(Real, waypoints[2][2], "waypoints[3,3]", parameter, fixed, "m", 0.2, NOMIN, NOMAX, "waypoint 3, insertion") \
    X(Real, waypoints[3][0], "waypoints[4,1]", parameter, fixed, "rad", 0.0, NOMIN, NOMAX, "waypoint 4, yaw") \
    X(Real, waypoints[3][1], "waypoints[4,2]", parameter, fixed, "rad", 0.0, NOMIN, NOMAX, "waypoint 4, pitch") \
    X(Real, waypoints[3][2], "waypoints[4,3]", parameter, fixed, "m", 0.05, NOMIN, NOMAX, "waypoint 4, insertion") \
    X(Real, waypoints[4][0], "waypoints[5,1]", parameter, fixed, "rad", 0.0, NOMIN, NOMAX, "waypoint 5, yaw") \
    X(Real, waypoints[4][1], "waypoints[5,2]", parameter, fixed, "rad", 0.0, NOMIN, NOMAX, "waypoint 5, pitch") \
    X(Real, waypoints[4][2], "waypoints[5,3]", parameter, fixed, "m", 0.05, NOMIN, NOMAX, "waypoint 5, insertion") \
    X(Real, waypoints[5][0], "waypoints[6,1]", parameter, fixed, "rad", 0.0, NOMIN, NOMAX, "waypoint 6, yaw") \
    X(Real, waypoints[5][1], "waypoints[6,2]", parameter, fixed, "rad", 0.0, NOMIN, NOMAX, "waypoint 6, pitch") \
    X(Real, waypoints[5][2], "waypoints[6,3]", parameter, fixed, "m", 0.05, NOMIN, NOMAX, "waypoint 6, insertion") \
    X(Real, waypoints[6][0], "waypoints[7,1]", parameter, fixed, "rad", 0.0, NOMIN, NOMAX, "waypoint 7, yaw") \
    X(Real, waypoints[6][1], "waypoints[7,2]", parameter, fixed, "rad", 0.0, NOMIN, NOMAX, "waypoint 7, pitch") \
    X(Real, waypoints[6][2], "waypoints[7,3]", parameter, fixed, "m", 0.05, NOMIN, NOMAX, "waypoint 7, insertion") \
    X(Real, waypoints[7][0], "waypoints[8,1]", parameter, fixed, "rad", 0.0, NOMIN, NOMAX, "waypoint 8, yaw") \
    X(Real, waypoints[7][1], "waypoints[8,2]", parameter, fixed, "rad", 0.0, NOMIN, NOMAX, "waypoint 8, pitch") \
    X(Real, waypoints[7][2], "waypoints[8,3]", parameter, fixed, "m", 0.05, NOMIN, NOMAX, "waypoint 8, insertion") \
    X(Real, dwell, "dwell", parameter, fixed, "s", 0.5, 0.0, NOMAX, "rest at every waypoint (kind = 2)") \
    X(Real, f_e_const[0], "F_e_const[1]", parameter, fixed, "N", 0.0, NOMIN, NOMAX, "constant interaction force output, x of the RCM frame") \
    X(Real, f_e_const[1], "F_e_const[2]", parameter, fixed, "N", 0.0, NOMIN, NOMAX, "constant interaction force output, y of the RCM frame") \
    X(Real, f_e_const[2], "F_e_const[3]", parameter, fixed, "N", 0.0, NOMIN, NOMAX, "constant interaction force output, z of the RCM frame")

#endif
