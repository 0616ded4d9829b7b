/* Rigid-body dynamics of the PSM joints 1-3: the 4-joint tree of
 * fgds_fmu/model/rigid_body.py (yaw RZ, pitch RZ, insertion carriage PZ, counterweight PZ
 * as a second child of pitch), with the counterweight tied to the insertion by q4 = -q3:
 *
 *     H = S^T M_tree S,    V + G = S^T nle_tree(S q, S qd),    S = [e1, e2, e3 - e4].
 *
 * M_tree comes from the composite-rigid-body algorithm and nle_tree from the recursive
 * Newton-Euler algorithm with zero acceleration, both in spatial algebra (Featherstone,
 * "Rigid Body Dynamics Algorithms", 2008, ch. 5 and 6) expressed in the fixed RCM frame.
 *
 * One code for two parameter sets: PSMPlant evaluates the true arm (PlantParams.inertia),
 * the native controller FMUs their nominal model (NOMINAL_INERTIA, psm_controller.c).
 */
#ifndef PSM_RIGID_BODY_H
#define PSM_RIGID_BODY_H

/* The frame-3 origin sits at (q3 + PSM_INSERTION_OFFSET) m along the insertion axis: the d
 * offset of the insertion row of DH_ROWS, fgds_fmu/model/kinematics.py (PSM.json), via the
 * generated derived.h. */
#include "derived.h"

/* One body as parameterised in fgds_fmu/model/parameters.py (Body). */
typedef struct {
    double mass;        /* kg */
    double com[3];      /* m, centre of mass in the body's joint frame */
    double inertia[6];  /* kg.m2 about the centre of mass, joint frame: xx, yy, zz, xy, xz, yz */
} BodyParams;

typedef struct { double m[3][3]; } Mat3;

/* The tree, ready for evaluation: placements from the modified-DH rows and the bodies
 * after mass scaling. A POD, part of the FMU state. */
typedef struct {
    Mat3 placement_rotation[4];          /* joint frame in the parent frame at q = 0 */
    double placement_position[4][3];     /* m */
    double mass[4];                      /* kg */
    double com[4][3];                    /* m, body frame */
    Mat3 inertia[4];                     /* kg.m2 about the centre of mass, body frame */
    double gravity;                      /* m/s2, along -z of the RCM frame */
} PsmRigidBody;

/* As RigidBodyModel(InertialParams.scaled(mass_scale, counterweight_scale), gravity):
 * bodies in the order yaw, pitch, carriage, counterweight. The carriage centre of mass is
 * shifted by carriage_com and the counterweight one by counterweight_com along z3. */
void psm_rigid_body_setup(PsmRigidBody *rb, const BodyParams bodies[4], double carriage_com,
                          double counterweight_com, double mass_scale, double counterweight_scale, double gravity);

/* H(q) (3x3, kg.m2 / kg.m / kg, symmetric) and V(q, qd) + G(q) (N.m, N.m, N). */
void psm_rigid_body_terms(const PsmRigidBody *rb, const double q[3], const double qd[3], double h[3][3],
                          double nle[3]);

/* Kinetic energy 0.5 qd^T H qd plus gravitational potential energy, zero for every body at
 * the RCM height (J), as pinocchio's computeKineticEnergy + computePotentialEnergy. */
double psm_rigid_body_energy(const PsmRigidBody *rb, const double q[3], const double qd[3]);

#endif
