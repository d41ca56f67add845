/*
 * elastic_joint.h — the elastic-joint robot model (Oaki, eqs. 1-2; SPEC section 3), written once
 * for the plant FMU and for the controller's observer (eqs. 8-9 are the same equations):
 *
 *   m_M th''_M + d_M th'_M + f_M sgn(th'_M) = e u - n_G tau_G                          (1)
 *   M_L(th_L) th''_L + c_L(th'_L, th_L) + g_L(th_L) + D_L th'_L = tau_G + tau_dist     (2)
 *   tau_G = K_G (n_G th_M - th_L) + D_G (n_G th'_M - th'_L)
 *
 * State x (24): th_M (rad), th'_M (rad/s), th_L (rad), th'_L (rad/s), 6 each (offsets EJ_XM,
 * EJ_WM, EJ_XL, EJ_WL). Coulomb friction: stick-slip with exact stop events (friction_model 1)
 * or smooth f_M tanh(th'_M / omega_c) (friction_model 2). All structs are plain data.
 */
#ifndef ELASTIC_JOINT_H
#define ELASTIC_JOINT_H

#include "robot_model.h"

#define EJ_NJ 6      /* joints */
#define EJ_NX 24     /* continuous states */
#define EJ_XM 0      /* offset of the motor angles th_M (rad) */
#define EJ_WM 6      /* offset of the motor velocities th'_M (rad/s) */
#define EJ_XL 12     /* offset of the link angles th_L (rad) */
#define EJ_WL 18     /* offset of the link velocities th'_L (rad/s) */
#define EJ_ERR_NOT_PD (-1)    /* return code: M_L(th_L) is not positive definite */
#define EJ_ERR_NONFINITE (-2) /* return code: an RK4 stage (the state it is evaluated at) is not finite */

/** Parameters of the elastic-joint model. */
typedef struct EJParams {
    double pi[RM_NPI]; /**< link base parameters (robot_model.h order; kg m^2, kg m) */
    double m_M[EJ_NJ]; /**< motor inertias (kg m^2) */
    double k_G[EJ_NJ]; /**< gear stiffnesses (N m/rad) */
    double d_M[EJ_NJ]; /**< motor viscous friction (N m s/rad) */
    double d_L[EJ_NJ]; /**< link viscous friction (N m s/rad) */
    double d_G[EJ_NJ]; /**< gear damping (N m s/rad) */
    double f_M[EJ_NJ]; /**< motor Coulomb friction (N m) */
    double n_G[EJ_NJ]; /**< gear ratios (link angle / motor angle) */
    double e[EJ_NJ];   /**< torque/input coefficients (N m/V) */
    double gravity;    /**< gravity acceleration along -z0 (m/s^2) */
    int friction_model; /**< 1: stick-slip with stop events; 2: smooth tanh */
    double omega_c;    /**< velocity scale of the smooth friction (rad/s) */
} EJParams;

/** Inputs, held constant over a step. */
typedef struct EJInput {
    double u[EJ_NJ];        /**< motor command (V) */
    int brake[EJ_NJ];       /**< 1: motor locked */
    double tau_dist[EJ_NJ]; /**< link-side disturbance torque (N m) */
} EJInput;

/**
 * The link acceleration th''_L of eq. (2) last computed at a state (the expensive part of dx/dt:
 * M_L, c_L + g_L and the Cholesky solve), so that the same state is not evaluated twice — the
 * plant's outputs are computed at the state its next step starts from.
 */
typedef struct EJLinkCache {
    int valid;               /**< 1: x, tau_dist and acc below belong together */
    double x[EJ_NX];         /**< the state (rad, rad/s) */
    double tau_dist[EJ_NJ];  /**< the disturbance input (N m) */
    double acc[EJ_NJ];       /**< th''_L at them (rad/s^2) */
} EJLinkCache;

/** State: continuous part and friction modes. */
typedef struct EJState {
    double x[EJ_NX];     /**< th_M, th'_M, th_L, th'_L */
    int stuck[EJ_NJ];    /**< 1: motor held at rest by friction or brake (stick-slip model) */
    long long n_events;  /**< friction stop events so far (diagnostics) */
    EJLinkCache link;    /**< link acceleration at the last state the outputs were computed at */
} EJState;

/** Gear torque tau_G (link side, N m) at state x. */
void ej_gear_torque(const EJParams *p, const double *x, double tauG[EJ_NJ]);

/**
 * Friction modes at x: updates stuck[] (breakaway when the torque on a motor at rest exceeds
 * f_M), sets lock[] (1: th'_M = th''_M = 0) and the sliding friction direction s[] (+-1).
 */
void ej_friction_modes(const EJParams *p, const EJInput *in, const double *x, int stuck[EJ_NJ], int lock[EJ_NJ],
                       double s[EJ_NJ]);

/** dx/dt of eqs. (1)-(2) at x for fixed modes; returns 0, EJ_ERR_NONFINITE if x is not finite (an
 *  overflowing RK4 stage), or EJ_ERR_NOT_PD if M_L(th_L) is not positive definite. */
int ej_rhs(const EJParams *p, const EJInput *in, const double *x, const int lock[EJ_NJ], const double s[EJ_NJ],
           double dx[EJ_NX]);

/**
 * As ej_rhs, through the cache c: its link acceleration is used if c holds this x and tau_dist
 * (bit for bit), else computed and stored in c. The results are those of ej_rhs.
 */
int ej_rhs_cached(const EJParams *p, const EJInput *in, const double *x, const int lock[EJ_NJ],
                  const double s[EJ_NJ], double dx[EJ_NX], EJLinkCache *c);

/** One RK4 sub-step of dt (s) with friction stop events; returns 0 or the first ej_rhs error
 *  (EJ_ERR_NONFINITE, EJ_ERR_NOT_PD). */
int ej_substep(const EJParams *p, const EJInput *in, EJState *st, double dt);

/**
 * As ej_substep; with locate_breakaway = 1 (the plant's scheme) stops are located on the cubic
 * Hermite interpolant of th'_M and the breakaway of a motor held by friction is an event too,
 * located inside the sub-step. ej_substep is this with 0 (the controller's observer).
 */
int ej_substep_events(const EJParams *p, const EJInput *in, EJState *st, double dt, int locate_breakaway);

/**
 * Static equilibrium of the links under gravity with the gear input side at q0 (rad):
 * solves K_G (q0 - th_L) = g_L(th_L) by Newton's method. Returns the iterations used and the
 * final residual (N m) in *residual; th_L (rad) receives the solution.
 */
int ej_static_equilibrium(const EJParams *p, const double q0[EJ_NJ], double thL[EJ_NJ], double *residual);

#endif /* ELASTIC_JOINT_H */
