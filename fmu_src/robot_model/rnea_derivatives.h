/*
 * rnea_derivatives.h - the TV800 link torque along a trajectory and its time derivatives (C99 API),
 * for the elastic-joint feedforward of the MotionController.
 *
 * Hand-written wrapper around the CasADi-generated tv800_derivatives_gen.c (regenerate with
 * `PYTHONPATH=python python -m ejcosim.model.codegen`; do not edit it), generated from
 * ejcosim.model.symbolic.rnea_time_derivatives by forward-mode AD of the one symbolic model:
 *
 *     tau   = M_L(q) qdd + c_L(qd, q) + g_L(q)                 (link side of eq. 2, N m)
 *     tau'  = d tau / dt    along q(t)                          (N m/s)
 *     tau'' = d^2 tau / dt^2 along q(t)                         (N m/s^2)
 *
 * Conventions as robot_model.h (arrays of 6 per joint, pi[36] base parameters, g m/s^2 along -z0).
 * Pure function: no global or static mutable state; inputs and outputs must not overlap.
 */
#ifndef RNEA_DERIVATIVES_H
#define RNEA_DERIVATIVES_H

#include "robot_model.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Link torque and its first two time derivatives along a trajectory.
 *   q[6] rad, qd[6] rad/s, qdd[6] rad/s^2, qddd[6] rad/s^3, qdddd[6] rad/s^4 (the trajectory's
 *   derivatives at one instant), pi[36] base parameters, g m/s^2;
 *   out tau[6] N m, tau1[6] N m/s, tau2[6] N m/s^2. */
RM_API void rm_rnea_derivatives(const double q[6], const double qd[6], const double qdd[6],
                                const double qddd[6], const double qdddd[6], const double pi[36],
                                double g, double tau[6], double tau1[6], double tau2[6]);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* RNEA_DERIVATIVES_H */
