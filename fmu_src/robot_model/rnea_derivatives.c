/*
 * rnea_derivatives.c - wrapper from rnea_derivatives.h to the CasADi-generated
 * tv800_derivatives_gen.c (hand-written; the generated file is not to be edited). Work arrays on
 * the stack with the sizes fixed at generation time; no global or static mutable state.
 */
#include "rnea_derivatives.h"

#include "tv800_derivatives_gen.h"

/* Length of a stack work array: the generated size, at least 1 (C99 has no zero-length arrays). */
#define RD_LEN(n) ((n) > 0 ? (n) : 1)

/* tau (N m), tau' (N m/s), tau'' (N m/s^2) along q..qdddd (rad .. rad/s^4). See the header. */
void rm_rnea_derivatives(const double q[6], const double qd[6], const double qdd[6], const double qddd[6],
                         const double qdddd[6], const double pi[36], double g, double tau[6], double tau1[6],
                         double tau2[6])
{
    const casadi_real *arg[RD_LEN(TV800_RNEA_DERIVATIVES_SZ_ARG)];
    casadi_real *res[RD_LEN(TV800_RNEA_DERIVATIVES_SZ_RES)];
    casadi_int iw[RD_LEN(TV800_RNEA_DERIVATIVES_SZ_IW)];
    casadi_real w[RD_LEN(TV800_RNEA_DERIVATIVES_SZ_W)];
    arg[0] = q;
    arg[1] = qd;
    arg[2] = qdd;
    arg[3] = qddd;
    arg[4] = qdddd;
    arg[5] = pi;
    arg[6] = &g;
    res[0] = tau;
    res[1] = tau1;
    res[2] = tau2;
    (void)tv800_rnea_derivatives(arg, res, iw, w, 0);
}
