#include <math.h>

#include "psm_kinematics.h"
#include "psm_rigid_body.h"

void psm_tip_position(const double q[3], double tool_offset, double p[3]) {
    double c1 = cos(q[0]), s1 = sin(q[0]), c2 = cos(q[1]), s2 = sin(q[1]);
    double r = q[2] + PSM_INSERTION_OFFSET + tool_offset;
    p[0] = s1 * c2 * r;
    p[1] = -s2 * r;
    p[2] = -c1 * c2 * r;
}

void psm_add_tip_force(const double q[3], double tool_offset, const double f[3], double sign, double u[3]) {
    double c1 = cos(q[0]), s1 = sin(q[0]), c2 = cos(q[1]), s2 = sin(q[1]);
    double r = q[2] + PSM_INSERTION_OFFSET + tool_offset;
    double j[3][3];
    int i;
    j[0][0] = c1 * c2 * r; j[0][1] = -s1 * s2 * r; j[0][2] = s1 * c2;
    j[1][0] = 0.0;         j[1][1] = -c2 * r;      j[1][2] = -s2;
    j[2][0] = s1 * c2 * r; j[2][1] = c1 * s2 * r;  j[2][2] = -c1 * c2;
    for (i = 0; i < 3; i++) u[i] += sign * (j[0][i] * f[0] + j[1][i] * f[1] + j[2][i] * f[2]);
}
