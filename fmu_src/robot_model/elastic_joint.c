/*
 * elastic_joint.c — the elastic-joint robot model, eqs. (1)-(2) (see elastic_joint.h).
 */
#include <math.h>
#include <string.h>

#include "elastic_joint.h"
#include "linalg.h"

/** Largest number of friction stop events handled within one sub-step. */
#define MAX_EVENTS 24

/** Gear torque of joint i (link side, N m): tau_G = K_G (n_G th_M - th_L) + D_G (n_G th'_M - th'_L). */
static double gear_torque(const EJParams *p, const double *x, int i)
{
    return p->k_G[i] * (p->n_G[i] * x[EJ_XM + i] - x[EJ_XL + i]) + p->d_G[i] * (p->n_G[i] * x[EJ_WM + i] - x[EJ_WL + i]);
}

void ej_gear_torque(const EJParams *p, const double *x, double tauG[EJ_NJ])
{
    int i;
    for (i = 0; i < EJ_NJ; i++) tauG[i] = gear_torque(p, x, i);
}

/** (1) motor side of dx/dt: th_M' and th_M'' (tauG: the gear torques at x). */
static inline void motor_rhs(const EJParams *p, const EJInput *in, const double *x, const int lock[EJ_NJ],
                      const double s[EJ_NJ], const double tauG[EJ_NJ], double dx[EJ_NX])
{
    int i;
    for (i = 0; i < EJ_NJ; i++) { /* (1) motor side: m_M th''_M = e u - d_M th'_M - f_M sgn - n_G tau_G */
        double fr;
        if (lock[i]) {
            dx[EJ_XM + i] = 0.0;
            dx[EJ_WM + i] = 0.0;
            continue;
        }
        fr = p->friction_model == 2 ? p->f_M[i] * tanh(x[EJ_WM + i] / p->omega_c) : p->f_M[i] * s[i];
        dx[EJ_XM + i] = x[EJ_WM + i];
        dx[EJ_WM + i] = (p->e[i] * in->u[i] - p->d_M[i] * x[EJ_WM + i] - fr - p->n_G[i] * tauG[i]) / p->m_M[i];
    }
}

/** (2) link side: th''_L into acc (rad/s^2) from M_L th''_L = tau_G + tau_dist - (c_L + g_L) - D_L th'_L. */
static inline int link_accel(const EJParams *p, const EJInput *in, const double *x, const double tauG[EJ_NJ],
                      double acc[EJ_NJ])
{
    double M[RM_NJ * RM_NJ], h[RM_NJ];
    int i;
    rm_dynamics(x + EJ_XL, x + EJ_WL, p->pi, p->gravity, M, h);
    for (i = 0; i < EJ_NJ; i++) acc[i] = tauG[i] + in->tau_dist[i] - h[i] - p->d_L[i] * x[EJ_WL + i];
    if (la_cholesky(M, EJ_NJ) != 0) return EJ_ERR_NOT_PD;
    la_cholesky_solve(M, EJ_NJ, acc);
    return 0;
}

/** EJ_ERR_NONFINITE if a component of the state x is not finite (an overflowed RK4 stage), else 0. */
static int nonfinite_state(const double *x)
{
    int i;
    for (i = 0; i < EJ_NX; i++) /* an overflowed stage: say so, rather than "M_L not positive definite" */
        if (!isfinite(x[i])) return EJ_ERR_NONFINITE;
    return 0;
}

int ej_rhs(const EJParams *p, const EJInput *in, const double *x, const int lock[EJ_NJ], const double s[EJ_NJ],
           double dx[EJ_NX])
{
    double tauG[EJ_NJ];
    int i, r;
    if ((r = nonfinite_state(x)) != 0) return r;
    ej_gear_torque(p, x, tauG);
    motor_rhs(p, in, x, lock, s, tauG, dx);
    if ((r = link_accel(p, in, x, tauG, dx + EJ_WL)) != 0) return r;
    for (i = 0; i < EJ_NJ; i++) dx[EJ_XL + i] = x[EJ_WL + i];
    return 0;
}

int ej_rhs_cached(const EJParams *p, const EJInput *in, const double *x, const int lock[EJ_NJ],
                  const double s[EJ_NJ], double dx[EJ_NX], EJLinkCache *c)
{
    double tauG[EJ_NJ];
    int i, r;
    if ((r = nonfinite_state(x)) != 0) return r;
    ej_gear_torque(p, x, tauG);
    motor_rhs(p, in, x, lock, s, tauG, dx);
    if (c->valid && memcmp(c->x, x, sizeof c->x) == 0 && memcmp(c->tau_dist, in->tau_dist, sizeof c->tau_dist) == 0) {
        memcpy(dx + EJ_WL, c->acc, sizeof c->acc);
    } else {
        if ((r = link_accel(p, in, x, tauG, dx + EJ_WL)) != 0) return r;
        memcpy(c->x, x, sizeof c->x);
        memcpy(c->tau_dist, in->tau_dist, sizeof c->tau_dist);
        memcpy(c->acc, dx + EJ_WL, sizeof c->acc);
        c->valid = 1;
    }
    for (i = 0; i < EJ_NJ; i++) dx[EJ_XL + i] = x[EJ_WL + i];
    return 0;
}

/** One classical RK4 step of length dt from x to x1 with fixed friction modes (the first stage
 * through the link-acceleration cache c if not NULL). */
static int rk4(const EJParams *p, const EJInput *in, const double *x, double dt, const int *lock, const double *s,
               double *x1, EJLinkCache *c)
{
    double k1[EJ_NX], k2[EJ_NX], k3[EJ_NX], k4[EJ_NX], y[EJ_NX];
    int i, r;
    if ((r = c ? ej_rhs_cached(p, in, x, lock, s, k1, c) : ej_rhs(p, in, x, lock, s, k1)) != 0) return r;
    for (i = 0; i < EJ_NX; i++) y[i] = x[i] + 0.5 * dt * k1[i];
    if ((r = ej_rhs(p, in, y, lock, s, k2)) != 0) return r;
    for (i = 0; i < EJ_NX; i++) y[i] = x[i] + 0.5 * dt * k2[i];
    if ((r = ej_rhs(p, in, y, lock, s, k3)) != 0) return r;
    for (i = 0; i < EJ_NX; i++) y[i] = x[i] + dt * k3[i];
    if ((r = ej_rhs(p, in, y, lock, s, k4)) != 0) return r;
    for (i = 0; i < EJ_NX; i++) x1[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    return 0;
}

void ej_friction_modes(const EJParams *p, const EJInput *in, const double *x, int stuck[EJ_NJ], int lock[EJ_NJ],
                       double s[EJ_NJ])
{
    double tauG[EJ_NJ];
    int i;
    ej_gear_torque(p, x, tauG);
    for (i = 0; i < EJ_NJ; i++) {
        s[i] = 0.0;
        lock[i] = 0;
        if (in->brake[i]) {
            stuck[i] = 1;
            lock[i] = 1;
            continue;
        }
        if (p->friction_model == 2) {
            stuck[i] = 0;
            continue;
        }
        if (!stuck[i] && x[EJ_WM + i] == 0.0) stuck[i] = 1;
        if (stuck[i]) {
            /* torque on the motor at rest, without friction (th'_M = 0: no d_M term) */
            double tau = p->e[i] * in->u[i] - p->n_G[i] * tauG[i];
            if (fabs(tau) > p->f_M[i]) {
                stuck[i] = 0; /* breakaway */
                s[i] = tau > 0 ? 1.0 : -1.0;
            } else {
                lock[i] = 1;
            }
        } else {
            s[i] = x[EJ_WM + i] > 0 ? 1.0 : -1.0;
        }
    }
}

/** Torque on motor i at rest, without friction (eq. 1 with th'_M = 0: no d_M term), N m. */
static double rest_torque(const EJParams *p, const EJInput *in, const double *x, int i)
{
    return p->e[i] * in->u[i] - p->n_G[i] * gear_torque(p, x, i);
}

/** Motor acceleration th''_M of eq. (1) at x while sliding with friction direction s (rad/s^2). */
static double motor_accel(const EJParams *p, const EJInput *in, const double *x, int i, double s)
{
    return (p->e[i] * in->u[i] - p->d_M[i] * x[EJ_WM + i] - p->f_M[i] * s - p->n_G[i] * gear_torque(p, x, i)) / p->m_M[i];
}

/**
 * Zero of the cubic Hermite interpolant on [0, 1] of values w0 > 0 >= w1 and derivatives
 * d0, d1 (per unit of the interval); Newton's method from the linear-interpolation zero, which
 * is returned if the iteration leaves the bracket or fails to converge.
 */
static double hermite_zero(double w0, double w1, double d0, double d1)
{
    const double lin = w0 / (w0 - w1);
    double t = lin;
    int it;
    for (it = 0; it < 8; it++) {
        double t2 = t * t, t3 = t2 * t;
        double f = (2 * t3 - 3 * t2 + 1) * w0 + (t3 - 2 * t2 + t) * d0 + (-2 * t3 + 3 * t2) * w1 + (t3 - t2) * d1;
        double df = (6 * t2 - 6 * t) * w0 + (3 * t2 - 4 * t + 1) * d0 + (-6 * t2 + 6 * t) * w1 + (3 * t2 - 2 * t) * d1;
        double dt;
        if (!(fabs(df) > 0.0)) return lin;
        dt = f / df;
        t -= dt;
        if (!(t >= 0.0 && t <= 1.0)) return lin;
        if (fabs(dt) < 1e-14) return t;
    }
    return lin;
}

/*
 * With the stick-slip model every motor stop inside the sub-step is an event: the step is cut
 * at the instant the velocity crosses zero (linear interpolation between the sub-step's ends),
 * the motor stopped, and the rest integrated in the new mode. With locate_breakaway (the plant's
 * scheme) the events are located to higher order, which is what lets one RK4 sub-step per 0.25 ms
 * be as accurate as four sub-steps without it:
 *   - a stop at the zero of the cubic Hermite interpolant of th'_M through both ends' velocity
 *     and acceleration (eq. 1 at each end; no extra evaluation of the link dynamics);
 *   - every breakaway is an event too: a motor held by friction whose rest torque
 *     |e u - n_G tau_G| reaches f_M inside the sub-step (linear interpolation of the torque)
 *     starts sliding at that instant, not at the start of the next sub-step.
 */
int ej_substep_events(const EJParams *p, const EJInput *in, EJState *st, double dt, int locate_breakaway)
{
    double rem = dt;
    int events = 0, r, force = -1; /* force: motor that broke away at the cut, -1: none */
    double force_s = 0.0;           /* its sliding direction (+-1) */
    while (rem > 0.0) {
        int lock[EJ_NJ], i, kmin = -1, kbreak = 0;
        double s[EJ_NJ], x1[EJ_NX], frac = 2.0, sb = 0.0;
        ej_friction_modes(p, in, st->x, st->stuck, lock, s);
        if (force >= 0 && lock[force] && !in->brake[force]) { /* breakaway located at this instant */
            st->stuck[force] = 0;
            lock[force] = 0;
            s[force] = force_s;
        }
        force = -1;
        for (i = 0; i < EJ_NJ; i++)
            if (lock[i]) st->x[EJ_WM + i] = 0.0;
        if ((r = rk4(p, in, st->x, rem, lock, s, x1, locate_breakaway ? &st->link : NULL)) != 0) return r;
        if (p->friction_model == 1)
            for (i = 0; i < EJ_NJ; i++) {
                double w0 = st->x[EJ_WM + i] * s[i], w1 = x1[EJ_WM + i] * s[i], fr;
                if (lock[i] && locate_breakaway && !in->brake[i] && p->f_M[i] > 0.0) {
                    /* held: the rest torque crossing +-f_M is a breakaway */
                    double t0 = rest_torque(p, in, st->x, i), t1 = rest_torque(p, in, x1, i), lim;
                    if (fabs(t1) <= p->f_M[i]) continue;
                    lim = t1 > 0 ? p->f_M[i] : -p->f_M[i];
                    fr = (lim - t0) / (t1 - t0);
                    if (!(fr >= 0.0)) fr = 0.0;
                    if (fr < frac) {
                        frac = fr;
                        kmin = i;
                        kbreak = 1;
                        sb = t1 > 0 ? 1.0 : -1.0;
                    }
                    continue;
                }
                if (lock[i] || p->f_M[i] <= 0.0 || w1 > 0.0) continue;
                fr = w0 > 0.0 ? w0 / (w0 - w1) : 0.5; /* just broke away and turned back: bisect */
                if (locate_breakaway && w0 > 0.0) /* cubic through both ends' velocity and acceleration */
                    fr = hermite_zero(w0, w1, rem * s[i] * motor_accel(p, in, st->x, i, s[i]),
                                      rem * s[i] * motor_accel(p, in, x1, i, s[i]));
                if (fr < frac) {
                    frac = fr;
                    kmin = i;
                    kbreak = 0;
                }
            }
        if (kmin < 0 || events >= MAX_EVENTS) {
            memcpy(st->x, x1, sizeof x1);
            if (kmin >= 0) /* event budget spent: stop every motor that reversed */
                for (i = 0; i < EJ_NJ; i++)
                    if (!lock[i] && p->f_M[i] > 0.0 && x1[EJ_WM + i] * s[i] <= 0.0) {
                        st->x[EJ_WM + i] = 0.0;
                        st->stuck[i] = 1;
                    }
            return 0;
        }
        events++;
        st->n_events++;
        if (frac > 0.0) {
            if ((r = rk4(p, in, st->x, frac * rem, lock, s, x1, locate_breakaway ? &st->link : NULL)) != 0) return r;
            memcpy(st->x, x1, sizeof x1);
        }
        if (kbreak) { /* the motor starts sliding here */
            force = kmin;
            force_s = sb;
        } else { /* the motor stops here */
            st->x[EJ_WM + kmin] = 0.0;
            st->stuck[kmin] = 1;
        }
        rem -= frac * rem;
    }
    return 0;
}

int ej_substep(const EJParams *p, const EJInput *in, EJState *st, double dt)
{
    return ej_substep_events(p, in, st, dt, 0);
}

int ej_static_equilibrium(const EJParams *p, const double q0[EJ_NJ], double thL[EJ_NJ], double *residual)
{
    double g[EJ_NJ], r = 0.0;
    int it, i, j;
    memcpy(thL, q0, sizeof(double) * EJ_NJ);
    for (it = 0; it < 50; it++) {
        double J[EJ_NJ * EJ_NJ], F[EJ_NJ], step = 0.0;
        rm_gravity(thL, p->pi, p->gravity, g);
        rm_gravity_jacobian(thL, p->pi, p->gravity, J);
        for (i = 0; i < EJ_NJ; i++) { /* F = K_G (q0 - th_L) - g_L(th_L); Newton: J_F dq = -F */
            F[i] = -(p->k_G[i] * (q0[i] - thL[i]) - g[i]);
            for (j = 0; j < EJ_NJ; j++) J[i * EJ_NJ + j] = -J[i * EJ_NJ + j] - (i == j ? p->k_G[i] : 0.0);
        }
        if (la_lu_solve(J, EJ_NJ, F) != 0) break;
        for (i = 0; i < EJ_NJ; i++) {
            thL[i] += F[i];
            step = fmax(step, fabs(F[i]));
        }
        if (step < 1e-15) break;
    }
    rm_gravity(thL, p->pi, p->gravity, g);
    for (i = 0; i < EJ_NJ; i++) r = fmax(r, fabs(p->k_G[i] * (q0[i] - thL[i]) - g[i]));
    *residual = r;
    return it + 1;
}
