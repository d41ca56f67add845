/*
 * robot_model.c - thin wrapper from the robot_model.h API to the CasADi-generated functions of
 * tv800_dynamics_gen.c (hand-written; the generated file is not to be edited).
 *
 * Each wrapper puts the CasADi argument/result pointer arrays and work arrays on the stack, with
 * sizes fixed at generation time (TV800_<NAME>_SZ_* in tv800_dynamics_gen.h), and calls the
 * generated function. No global or static mutable state. The generated functions return 0 always
 * (they have no failure mode for plain arithmetic); the return value is ignored.
 */
#include "robot_model.h"

#include "tv800_dynamics_gen.h"

/* Length of a stack work array: the generated size, at least 1 (C99 has no zero-length arrays).
 * A constant expression, so the arrays are ordinary fixed-size arrays, not VLAs. */
#define RM_LEN(n) ((n) > 0 ? (n) : 1)

/* Declares the four CasADi work arrays of generated function NAME (upper-case macro prefix P). */
#define RM_WORK(P)                                \
    const casadi_real *arg[RM_LEN(P##_SZ_ARG)];   \
    casadi_real *res[RM_LEN(P##_SZ_RES)];         \
    casadi_int iw[RM_LEN(P##_SZ_IW)];             \
    casadi_real w[RM_LEN(P##_SZ_W)]

/* Arrays of the exact lengths the generated code reads (pi[36] etc.) are passed through as
 * they are: casadi_real is double, and the generated functions read/write dense column-major
 * storage, which is the row-major layout of robot_model.h because M_L is symmetric and the
 * gravity Jacobian is generated transposed. */

/* M_L(q) (kg m^2, row-major 6x6) and h = c_L + g_L (N m) from q (rad), qd (rad/s), pi (base
 * parameters, kg m^2 / kg m), g (m/s^2). See robot_model.h. */
void rm_dynamics(const double q[6], const double qd[6], const double pi[36], double g,
                 double M[36], double h[6])
{
    RM_WORK(TV800_DYNAMICS);
    arg[0] = q;
    arg[1] = qd;
    arg[2] = pi;
    arg[3] = &g;
    res[0] = M;
    res[1] = h;
    (void)tv800_dynamics(arg, res, iw, w, 0);
}

/* M_L(q) (kg m^2, row-major 6x6) from q (rad) and pi. See robot_model.h. */
void rm_mass(const double q[6], const double pi[36], double M[36])
{
    RM_WORK(TV800_MASS);
    arg[0] = q;
    arg[1] = pi;
    res[0] = M;
    (void)tv800_mass(arg, res, iw, w, 0);
}

/* g_L(q) (N m) from q (rad), pi and g (m/s^2). See robot_model.h. */
void rm_gravity(const double q[6], const double pi[36], double g, double gL[6])
{
    RM_WORK(TV800_GRAVITY);
    arg[0] = q;
    arg[1] = pi;
    arg[2] = &g;
    res[0] = gL;
    (void)tv800_gravity(arg, res, iw, w, 0);
}

/* dgdq[i*6 + j] = d gL_i / d q_j (N m/rad) from q (rad), pi and g (m/s^2); the generated
 * function returns the transposed Jacobian column-major, i.e. this row-major layout. */
void rm_gravity_jacobian(const double q[6], const double pi[36], double g, double dgdq[36])
{
    RM_WORK(TV800_GRAVITY_JACOBIAN);
    arg[0] = q;
    arg[1] = pi;
    arg[2] = &g;
    res[0] = dgdq;
    (void)tv800_gravity_jacobian(arg, res, iw, w, 0);
}

/* tau = M_L qdd + c_L + g_L (N m) from q (rad), qd (rad/s), qdd (rad/s^2), pi, g (m/s^2). */
void rm_rnea(const double q[6], const double qd[6], const double qdd[6], const double pi[36],
             double g, double tau[6])
{
    RM_WORK(TV800_RNEA);
    arg[0] = q;
    arg[1] = qd;
    arg[2] = qdd;
    arg[3] = pi;
    arg[4] = &g;
    res[0] = tau;
    (void)tv800_rnea(arg, res, iw, w, 0);
}

/* Tool centre point tcp (m, frame 6): position p (m), velocity v (m/s), acceleration a (m/s^2)
 * in the floor frame from q (rad), qd (rad/s), qdd (rad/s^2). */
void rm_tip(const double q[6], const double qd[6], const double qdd[6], const double tcp[3],
            double p[3], double v[3], double a[3])
{
    RM_WORK(TV800_TIP);
    arg[0] = q;
    arg[1] = qd;
    arg[2] = qdd;
    arg[3] = tcp;
    res[0] = p;
    res[1] = v;
    res[2] = a;
    (void)tv800_tip(arg, res, iw, w, 0);
}

/* Tool centre point tcp (m, frame 6): position p (m) in the floor frame from q (rad). */
void rm_tip_position(const double q[6], const double tcp[3], double p[3])
{
    RM_WORK(TV800_TIP_POSITION);
    arg[0] = q;
    arg[1] = tcp;
    res[0] = p;
    (void)tv800_tip_position(arg, res, iw, w, 0);
}
