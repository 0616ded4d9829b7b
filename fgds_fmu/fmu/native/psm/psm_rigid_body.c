/* The PSM rigid-body terms of psm_rigid_body.h: set-up for both implementations, the
 * closed form by default and the spatial-algebra CRBA and RNEA on the 4-joint tree with
 * -DPSM_RIGID_BODY_CRBA.
 *
 * All spatial quantities are expressed in the fixed RCM (base) frame and taken about its
 * origin, which keeps the recursions to plain sums: a motion is (angular, linear velocity
 * of the body point at the origin), a force is (moment about the origin, force), and a
 * body inertia is (m, m c, rotational inertia about the origin) (Featherstone 2008 §2).
 */
#include <math.h>
#include <string.h>

#include "psm_rigid_body.h"

#define N_BODIES 4

/* closed_form_setup fills p[] body by body: the generated layout must be that one. */
typedef char psm_cf_layout_check[(PSM_CF_YAW_M == 0 && PSM_CF_PITCH_M == PSM_CF_BODY_STRIDE &&
                                   PSM_CF_COUNTERWEIGHT_IZZ == PSM_CF_YAW_IZZ + 3 * PSM_CF_BODY_STRIDE &&
                                   PSM_CF_CARRIAGE_COM == 4 * PSM_CF_BODY_STRIDE) ? 1 : -1];

static const double PI = 3.14159265358979323846;

/* RotX(alpha) RotZ(theta) and the origin of RotX(alpha) TransX(a) RotZ(theta) TransZ(d). */
static void mdh_placement(double alpha, double a, double theta, double d, Mat3 *rot, double pos[3]) {
    double ca = cos(alpha), sa = sin(alpha), ct = cos(theta), st = sin(theta);
    rot->m[0][0] = ct;      rot->m[0][1] = -st;     rot->m[0][2] = 0.0;
    rot->m[1][0] = ca * st; rot->m[1][1] = ca * ct; rot->m[1][2] = -sa;
    rot->m[2][0] = sa * st; rot->m[2][1] = sa * ct; rot->m[2][2] = ca;
    pos[0] = a;
    pos[1] = -sa * d;
    pos[2] = ca * d;
}

/* The closed form's body parameters: the scaled masses and inertias of rb, the centres of
 * mass as given (the shifts along z3 are parameters of their own there). */
static void closed_form_setup(PsmRigidBody *rb, const BodyParams bodies[4], double carriage_com,
                              double counterweight_com, double gravity) {
    double p[PSM_CF_N_PARAMS];
    int b;
    for (b = 0; b < N_BODIES; b++) {
        /* the block of body b, indexed by the yaw body's offsets */
        double *pb = &p[PSM_CF_BODY_STRIDE * b];
        double(*ib)[3] = rb->inertia[b].m;
        pb[PSM_CF_YAW_M] = rb->mass[b];
        pb[PSM_CF_YAW_C1] = bodies[b].com[0];
        pb[PSM_CF_YAW_C2] = bodies[b].com[1];
        pb[PSM_CF_YAW_C3] = bodies[b].com[2];
        pb[PSM_CF_YAW_IXX] = ib[0][0];
        pb[PSM_CF_YAW_IXY] = ib[0][1];
        pb[PSM_CF_YAW_IXZ] = ib[0][2];
        pb[PSM_CF_YAW_IYY] = ib[1][1];
        pb[PSM_CF_YAW_IYZ] = ib[1][2];
        pb[PSM_CF_YAW_IZZ] = ib[2][2];
    }
    p[PSM_CF_CARRIAGE_COM] = carriage_com;
    p[PSM_CF_COUNTERWEIGHT_COM] = counterweight_com;
    p[PSM_CF_GRAVITY] = gravity;
    psm_closed_form_coefficients(p, rb->closed_form);
}

void psm_rigid_body_setup(PsmRigidBody *rb, const BodyParams bodies[4], double carriage_com,
                          double counterweight_com, double mass_scale, double counterweight_scale, double gravity) {
    /* Modified-DH rows (alpha rad, a m, theta offset rad, d offset m) of the joint
     * placements: DH_ROWS of fgds_fmu/model/kinematics.py. The counterweight slides on the
     * insertion axis measured from the RCM, so its row has no d offset. */
    const double rows[N_BODIES][4] = {
        {PI / 2, 0.0, PI / 2, 0.0},
        {-PI / 2, 0.0, -PI / 2, 0.0},
        {PI / 2, 0.0, 0.0, PSM_INSERTION_OFFSET},
        {PI / 2, 0.0, 0.0, 0.0},
    };
    /* InertialParams.scaled: counterweight x (mass_scale * counterweight_scale). */
    const double scale[N_BODIES] = {mass_scale, mass_scale, mass_scale, mass_scale * counterweight_scale};
    int b, k;
    memset(rb, 0, sizeof *rb);
    for (b = 0; b < N_BODIES; b++) {
        const BodyParams *body = &bodies[b];
        const double *in = body->inertia;
        double s = scale[b], (*ib)[3];
        mdh_placement(rows[b][0], rows[b][1], rows[b][2], rows[b][3], &rb->placement_rotation[b],
                      rb->placement_position[b]);
        rb->mass[b] = body->mass * s;
        for (k = 0; k < 3; k++) rb->com[b][k] = body->com[k];
        ib = rb->inertia[b].m;
        ib[0][0] = in[0] * s;
        ib[1][1] = in[1] * s;
        ib[2][2] = in[2] * s;
        ib[0][1] = ib[1][0] = in[3] * s;
        ib[0][2] = ib[2][0] = in[4] * s;
        ib[1][2] = ib[2][1] = in[5] * s;
    }
    rb->com[2][2] += carriage_com;
    rb->com[3][2] += counterweight_com;
    rb->gravity = gravity;
    closed_form_setup(rb, bodies, carriage_com, counterweight_com, gravity);
}

#ifndef PSM_RIGID_BODY_CRBA
void psm_rigid_body_terms(const PsmRigidBody *rb, const double q[3], const double qd[3], double h[3][3],
                          double nle[3]) {
    psm_closed_form_terms(rb->closed_form, q, qd, h, nle);
}

double psm_rigid_body_energy(const PsmRigidBody *rb, const double q[3], const double qd[3]) {
    double h[3][3], nle[3], kinetic = 0.0;
    int r, c;
    psm_closed_form_terms(rb->closed_form, q, qd, h, nle);
    for (r = 0; r < 3; r++)
        for (c = 0; c < 3; c++) kinetic += 0.5 * qd[r] * h[r][c] * qd[c];
    return kinetic + psm_closed_form_potential(rb->closed_form, q);
}
#else
/* Tree structure of rigid_body.py: parent of each joint (-1 = base) and joint type. */
static const int PARENT[N_BODIES] = {-1, 0, 1, 1};
static const int PRISMATIC[N_BODIES] = {0, 0, 1, 1};

typedef struct { double w[3], v[3]; } Motion;
typedef struct { double n[3], f[3]; } Force;
typedef struct { double m, h[3]; Mat3 i; } Inertia;

static void cross(const double a[3], const double b[3], double out[3]) {
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

static double dot(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static void mat_mul(const Mat3 *a, const Mat3 *b, Mat3 *out) {
    int r, c;
    for (r = 0; r < 3; r++)
        for (c = 0; c < 3; c++)
            out->m[r][c] = a->m[r][0] * b->m[0][c] + a->m[r][1] * b->m[1][c] + a->m[r][2] * b->m[2][c];
}

static void mat_vec(const Mat3 *a, const double x[3], double out[3]) {
    int r;
    for (r = 0; r < 3; r++) out[r] = a->m[r][0] * x[0] + a->m[r][1] * x[1] + a->m[r][2] * x[2];
}

/* f = I v */
static void inertia_apply(const Inertia *in, const Motion *v, Force *f) {
    double h_x_v[3], h_x_w[3], iw[3];
    int k;
    cross(in->h, v->v, h_x_v);
    cross(in->h, v->w, h_x_w);
    mat_vec(&in->i, v->w, iw);
    for (k = 0; k < 3; k++) {
        f->n[k] = iw[k] + h_x_v[k];
        f->f[k] = in->m * v->v[k] - h_x_w[k];
    }
}

static void inertia_add(Inertia *acc, const Inertia *in) {
    int r, c;
    acc->m += in->m;
    for (r = 0; r < 3; r++) {
        acc->h[r] += in->h[r];
        for (c = 0; c < 3; c++) acc->i.m[r][c] += in->i.m[r][c];
    }
}

static double power(const Motion *v, const Force *f) { return dot(v->w, f->n) + dot(v->v, f->f); }

/* Spatial cross products a x b (motion) and a x* f (force). */
static void cross_motion(const Motion *a, const Motion *b, Motion *out) {
    double t1[3], t2[3];
    int k;
    cross(a->w, b->w, out->w);
    cross(a->w, b->v, t1);
    cross(a->v, b->w, t2);
    for (k = 0; k < 3; k++) out->v[k] = t1[k] + t2[k];
}

static void cross_force(const Motion *a, const Force *f, Force *out) {
    double t1[3], t2[3];
    int k;
    cross(a->w, f->n, t1);
    cross(a->v, f->f, t2);
    for (k = 0; k < 3; k++) out->n[k] = t1[k] + t2[k];
    cross(a->w, f->f, out->f);
}

/* Joint motion subspaces and body inertias at configuration q, all in the RCM frame. */
typedef struct {
    Motion axis[N_BODIES];
    Inertia body[N_BODIES];
} TreePose;

static void tree_pose(const PsmRigidBody *rb, const double q[3], TreePose *pose) {
    const double qt[N_BODIES] = {q[0], q[1], q[2], -q[2]};
    Mat3 rot[N_BODIES];
    double pos[N_BODIES][3];
    int b, r, c;
    for (b = 0; b < N_BODIES; b++) {
        int p = PARENT[b];
        Mat3 joint_rot, rc;
        double offset[3], z[3], c_world[3], cc;
        Motion *s = &pose->axis[b];
        Inertia *in = &pose->body[b];
        if (p < 0) {
            joint_rot = rb->placement_rotation[b];
            memcpy(pos[b], rb->placement_position[b], sizeof pos[b]);
        } else {
            mat_mul(&rot[p], &rb->placement_rotation[b], &joint_rot);
            mat_vec(&rot[p], rb->placement_position[b], offset);
            for (r = 0; r < 3; r++) pos[b][r] = pos[p][r] + offset[r];
        }
        for (r = 0; r < 3; r++) z[r] = joint_rot.m[r][2];
        if (PRISMATIC[b]) {
            rot[b] = joint_rot;
            for (r = 0; r < 3; r++) pos[b][r] += z[r] * qt[b];
            memset(s->w, 0, sizeof s->w);
            memcpy(s->v, z, sizeof s->v);
        } else {
            double cq = cos(qt[b]), sq = sin(qt[b]);
            for (r = 0; r < 3; r++) {
                rot[b].m[r][0] = joint_rot.m[r][0] * cq + joint_rot.m[r][1] * sq;
                rot[b].m[r][1] = -joint_rot.m[r][0] * sq + joint_rot.m[r][1] * cq;
                rot[b].m[r][2] = joint_rot.m[r][2];
            }
            /* rotation about z through pos: the body point at the origin moves at pos x z */
            memcpy(s->w, z, sizeof s->w);
            cross(pos[b], z, s->v);
        }
        /* Inertia about the origin: R I_c R^T + m (|c|^2 1 - c c^T), c = world COM. */
        mat_vec(&rot[b], rb->com[b], c_world);
        for (r = 0; r < 3; r++) c_world[r] += pos[b][r];
        mat_mul(&rot[b], &rb->inertia[b], &rc);
        cc = dot(c_world, c_world);
        in->m = rb->mass[b];
        for (r = 0; r < 3; r++) {
            in->h[r] = in->m * c_world[r];
            for (c = 0; c < 3; c++) {
                double ric = rc.m[r][0] * rot[b].m[c][0] + rc.m[r][1] * rot[b].m[c][1] + rc.m[r][2] * rot[b].m[c][2];
                in->i.m[r][c] = ric + in->m * ((r == c ? cc : 0.0) - c_world[r] * c_world[c]);
            }
        }
    }
}

/* Body velocities v_i = v_parent + s_i qd_i. */
static void tree_velocities(const TreePose *pose, const double qd[3], Motion vel[N_BODIES]) {
    const double qdt[N_BODIES] = {qd[0], qd[1], qd[2], -qd[2]};
    int b, k;
    for (b = 0; b < N_BODIES; b++) {
        int p = PARENT[b];
        for (k = 0; k < 3; k++) {
            vel[b].w[k] = (p < 0 ? 0.0 : vel[p].w[k]) + pose->axis[b].w[k] * qdt[b];
            vel[b].v[k] = (p < 0 ? 0.0 : vel[p].v[k]) + pose->axis[b].v[k] * qdt[b];
        }
    }
}

void psm_rigid_body_terms(const PsmRigidBody *rb, const double q[3], const double qd[3], double h[3][3],
                          double nle[3]) {
    const double qdt[N_BODIES] = {qd[0], qd[1], qd[2], -qd[2]};
    TreePose pose;
    Inertia composite[N_BODIES];
    Motion vel[N_BODIES], acc[N_BODIES];
    Force f[N_BODIES];
    double m[N_BODIES][N_BODIES], tau[N_BODIES];
    int b, j, k;
    tree_pose(rb, q, &pose);

    /* CRBA: composite inertias from the leaves, M_ij = s_j . (I^c_i s_i), j ancestor of i. */
    memcpy(composite, pose.body, sizeof composite);
    for (b = N_BODIES - 1; b > 0; b--) inertia_add(&composite[PARENT[b]], &composite[b]);
    memset(m, 0, sizeof m);
    for (b = 0; b < N_BODIES; b++) {
        Force fb;
        inertia_apply(&composite[b], &pose.axis[b], &fb);
        for (j = b; j >= 0; j = PARENT[j]) m[b][j] = m[j][b] = power(&pose.axis[j], &fb);
    }

    /* RNEA with qdd = 0; gravity as a base acceleration of +g along z (Featherstone §5.3). */
    tree_velocities(&pose, qd, vel);
    for (b = 0; b < N_BODIES; b++) {
        int p = PARENT[b];
        Motion c;
        Force iv, ia, x;
        cross_motion(&vel[b], &pose.axis[b], &c);
        for (k = 0; k < 3; k++) {
            acc[b].w[k] = (p < 0 ? 0.0 : acc[p].w[k]) + c.w[k] * qdt[b];
            acc[b].v[k] = (p < 0 ? (k == 2 ? rb->gravity : 0.0) : acc[p].v[k]) + c.v[k] * qdt[b];
        }
        inertia_apply(&pose.body[b], &acc[b], &ia);
        inertia_apply(&pose.body[b], &vel[b], &iv);
        cross_force(&vel[b], &iv, &x);
        for (k = 0; k < 3; k++) {
            f[b].n[k] = ia.n[k] + x.n[k];
            f[b].f[k] = ia.f[k] + x.f[k];
        }
    }
    for (b = N_BODIES - 1; b >= 0; b--) {
        tau[b] = power(&pose.axis[b], &f[b]);
        if (PARENT[b] >= 0)
            for (k = 0; k < 3; k++) {
                f[PARENT[b]].n[k] += f[b].n[k];
                f[PARENT[b]].f[k] += f[b].f[k];
            }
    }

    /* S projection; carriage and counterweight are on different branches: M_34 = 0. */
    h[0][0] = m[0][0];
    h[1][0] = h[0][1] = m[1][0];
    h[1][1] = m[1][1];
    h[2][0] = h[0][2] = m[2][0] - m[3][0];
    h[2][1] = h[1][2] = m[2][1] - m[3][1];
    h[2][2] = m[2][2] + m[3][3];
    nle[0] = tau[0];
    nle[1] = tau[1];
    nle[2] = tau[2] - tau[3];
}

double psm_rigid_body_energy(const PsmRigidBody *rb, const double q[3], const double qd[3]) {
    TreePose pose;
    Motion vel[N_BODIES];
    double kinetic = 0.0, potential = 0.0;
    int b;
    tree_pose(rb, q, &pose);
    tree_velocities(&pose, qd, vel);
    for (b = 0; b < N_BODIES; b++) {
        Force p;
        inertia_apply(&pose.body[b], &vel[b], &p);
        kinetic += 0.5 * power(&vel[b], &p);
        potential += rb->gravity * pose.body[b].h[2]; /* m g z_com */
    }
    return kinetic + potential;
}
#endif
