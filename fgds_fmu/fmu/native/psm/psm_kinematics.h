/* Tool-tip kinematics of the PSM joints 1-3, shared by the plant and the controllers:
 * p = z3(q1, q2) (q3 - 0.4318 + tool_offset), the closed form of the modified-DH chain
 * (fgds_fmu/model/kinematics.py tip_position_fast, tip_jacobian_fast). */
#ifndef PSM_KINEMATICS_H
#define PSM_KINEMATICS_H

/* Tool-tip position (m, RCM frame) for q (rad, rad, m). */
void psm_tip_position(const double q[3], double tool_offset, double p[3]);

/* J(q)^T f added to u, J the tip Jacobian: the generalised effort (N.m, N.m, N) of a
 * force f (N, RCM frame) at the tip; pass sign = -1 to subtract it. */
void psm_add_tip_force(const double q[3], double tool_offset, const double f[3], double sign, double u[3]);

#endif
