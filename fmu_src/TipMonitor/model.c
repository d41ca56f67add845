/*
 * model.c — TipMonitor: the arm tip as the paper measured it (Oaki, section 2), from the motor
 * encoders and a 3-axis accelerometer on the payload, by a complementary filter (docs/tip_monitor.md).
 *
 * Per sample k (one per communication step; the inputs at the step's start t_k):
 *   qm_k  = n_G theta_M,k                                  virtual motor joint angles (the encoders)
 *   q_k   = the link posture of the deflection model (below; qm_k without it)
 *   y_k   = o_6(q_k) + R_6(q_k) acc_mount                  the sensor point by the link posture (floor frame)
 *   R_k   = R_6(q_k) R(acc_rpy)                            sensor frame -> floor frame, by the link posture
 *   f_k   = f~_k-1 + (acc_k - f~_k-1) / alpha              the sensor's low-pass inverted (f~: its raw samples,
 *                                                          alpha = 1 - exp(-2 pi acc_bandwidth dt))
 *   e     = y_k - p                                        innovation: encoders minus the estimate
 *   p += k1 e,  v += k2 e,  b -= g3 R_k^T e                correction (b: bias in the sensor frame)
 *   a_j   = R_j (f_j - b) + (0, 0, -gravity), j = k, k-1   acceleration of the sensor point (gravity removed)
 *   p += dt v + dt^2 (4 a_k - a_k-1) / 6                   prediction to t_k + dt, the acceleration linear
 *   v += dt (3 a_k - a_k-1) / 2                            through its last two samples (Adams-Bashforth 2)
 * The closed loop of this observer has all its poles at z = r = exp(-2 pi f_c dt) (filter_order of
 * them; 2: no bias state), which makes it the complementary pair L + H = 1 with, continuous-time,
 * H(s) = s^n / (s + w_c)^n on the accelerometer's double integral and L = 1 - H on the encoders:
 *   order 3: k1 = 1 - r^3, k2 = (3 s^2 - 3 s^3 / 2) / dt, g3 = s^3 / dt^2   (s = 1 - r)
 *   order 2: k1 = 1 - r^2, k2 = s^2 / dt, g3 = 0
 * (matching det(zI - F (I - K C)) to (z - r)^n, F the prediction above; the second-order
 * integration of the acceleration weights the bias as the first-order one does, dt^2 / 2 and dt,
 * while the rotation changes little between two samples, so the poles are those). Integrating the
 * held sample a_k instead would lag the velocity by half a sample, the accelerometer's own low-pass
 * by 1 / (2 pi acc_bandwidth): each 0.1-0.2 mm of tip error at the moves' 1 m/s.
 *
 * The deflection model (deflection_model = 1): the link side of eqs. 1-2 driven by the encoders,
 *   M_L(q) q'' + c_L(q', q) + g_L(q) + D_L q' = K_G (qm - q) + D_G (qm' - q')               (2)
 * integrated by the trapezoidal rule with qm linear over the sample (qm' = (qm_k - qm_k-1) / dt):
 *   (M_L + E) dv = dt (K_G (qm_mid - q - dt/2 v) + D_G qm' - (D_G + D_L) v - h),  E = dt/2 (D_G + D_L) + dt^2/4 K_G
 *   q += dt (v + dv / 2),  v += dv
 * with (M_L + E)^-1 and h = c_L + g_L evaluated every deflection_every samples and held between. It
 * starts at the static posture q = qm - K_G^-1 g_L(q), at rest.
 *
 * The outputs at t_k + dt are the prediction p, v for that time (the sample's latency is predicted
 * out), plus the lever arm from the sensor to the tool centre point by the link posture,
 * l = R_6(q) (tcp - acc_mount), extrapolated over the same latency by the quadratic through its last
 * three samples, as is the virtual motor tip o_6(qm) + R_6(qm) tcp (both assume equal sample spacing).
 * Before the first step the outputs are those of the current inputs (the static link posture, at rest).
 * Cost: one forward kinematics per step. With the deflection model there are two postures, q for the
 * filter and qm for the virtual motor tip: their frame-6 poses are evaluated at alternate samples, each
 * linear in its last two evaluations at the other samples (1.4 µm at most in the PTP moves,
 * docs/tip_monitor.md).
 */
#include <math.h>
#include <string.h>

#include "fmu_framework.h"
#include "linalg.h"
#include "model_parameters.h"
#include "robot_model.h"
#include "tv800_constants_gen.h"
#include "variables.h"

FMU_DECLARE_VARIABLES(TIP_MONITOR_VARIABLES);
FMU_VARIABLE_TABLE(TIP_MONITOR_VARIABLES, VARIABLES);

/** Largest communication step per fmi2DoStep (s): one sample whatever h is. */
#define TM_MAX_STEP 1.0
/** Shortest sample spacing the filter accepts (s): its gains divide by dt^2, which must not
 *  underflow, and the deflection model's motor velocity by dt. */
#define TM_MIN_STEP 1e-9
/** Bound on the magnitude of every internal state quantity (m, m/s, m/s^2, rad, rad/s) a restored
 *  state may carry: far beyond anything the filter reaches from inputs in range, and small enough
 *  that every output computed from it is finite. */
#define TM_STATE_MAX 1e12

/** The filter's gains for one sample spacing (top), kept while the master's step stays the same. */
typedef struct TMGains {
    double dt;     /**< the sample spacing they are for (s); 0: none computed yet */
    double k1;     /**< position correction gain (1) */
    double k2;     /**< velocity correction gain (1/s) */
    double g3;     /**< bias correction gain (1/s^2) */
    double inv_lp; /**< 1 / alpha of the sensor's low-pass (1); 0: no low-pass to invert */
    double c_p;    /**< dt^2 / 6 (s^2): the prediction's position weight */
    double c_v;    /**< dt / 2 (s): the prediction's velocity weight */
} TMGains;

/** The deflection model's link dynamics held between evaluations (top): a pure function of the
 *  point (q, v, dt) and the parameters, so that a restored state is checked by evaluating it again. */
typedef struct TMLinkDyn {
    double q[6];   /**< the link posture it was evaluated at (rad) */
    double v[6];   /**< the link velocity it was evaluated at (rad/s) */
    double dt;     /**< the sample spacing it was evaluated for (s); 0: none yet */
    double B[36];  /**< dt (M_L(q) + E)^-1 (s/(kg m^2), row-major) */
    double h[6];   /**< c_L(v, q) + g_L(q) (N m) */
    double ca[6];  /**< coefficient of qm_k in the trapezoidal torque: K_G / 2 + D_G / dt (N m/rad) */
    double cb[6];  /**< coefficient of qm_k-1: K_G / 2 - D_G / dt (N m/rad) */
    double cv[6];  /**< coefficient of v: dt/2 K_G + D_G + D_L (N m s/rad) */
    double half_dt; /**< dt / 2 (s) */
} TMLinkDyn;

/** The link kinematics the filter uses, as one array: the sensor point y (m), the sensor -> floor
 *  rotation R (row-major) and the lever arm l (m) (link_kinematics), offsets 0, 3, 12. */
#define TM_LINK 15

/** Internal state of the monitor (after the variables in model memory; plain data, no pointers). */
typedef struct ModelState {
    int started;        /**< 1: the filter has taken its first sample */
    double R6s[9];      /**< sensor orientation in frame 6 (rotation sensor -> frame 6, row-major), from acc_rpy */
    double lever6[3];   /**< tcp - acc_mount: the lever arm sensor -> tool centre point in frame 6 (m) */
    double p[3];        /**< predicted sensor-point position at the current time (m, floor frame) */
    double v[3];        /**< predicted sensor-point velocity at the current time (m/s, floor frame) */
    double b[3];        /**< accelerometer bias estimate (m/s^2, sensor frame) */
    double raw_prev[3]; /**< the previous sample's accelerometer input acc (m/s^2, sensor frame) */
    double f_prev[3];   /**< the previous sample's specific force, low-pass inverted (m/s^2, sensor frame) */
    double R_prev[9];   /**< the previous sample's sensor -> floor rotation (row-major) */
    double lever[3][3]; /**< lever arm sensor -> tool centre point R_6 (tcp - acc_mount) at the last three samples, newest first (m, floor) */
    double motor[3][3]; /**< virtual motor tip at the last three samples, newest first (m, floor) */
    FMUGrid grid;       /**< communication grid t0 + n h (fmu_grid_step) */
    TMGains gains;      /**< gains for the current sample spacing */
    double pi[RM_NPI];  /**< the model's base parameters in use (robot_model.h order), from the variables */
    double qm_prev[6];  /**< the previous sample's virtual motor joint angles n_G theta_M (rad) */
    double qL[6];       /**< the deflection model's link posture (rad) */
    double vL[6];       /**< the deflection model's link velocity (rad/s) */
    TMLinkDyn dyn;      /**< the link dynamics held since their last evaluation */
    double link_hist[2][TM_LINK]; /**< the link kinematics (y, R, l) at its last two evaluations, newest first (m, 1, m) */
    double motor_hist[2][3];      /**< the virtual motor tip at its last two evaluations, newest first (m, floor) */
    long long k;        /**< samples taken (the forward kinematics alternates between the two postures by its parity) */
    int dyn_count;      /**< samples since the link dynamics' last evaluation (0 … deflection_every - 1) */
} ModelState;

/** The model memory: variables at offset 0 (as the framework requires), then the state. */
typedef struct Model {
    ModelVariables v; /**< the FMI variables */
    ModelState s;     /**< internal state */
} Model;

/* ---------------------------------------------------------------- defaults */

/** Sets every variable to its default: the nominal TV800 with the plant's accelerometer. */
static void model_set_defaults(void *mem)
{
    Model *m = (Model *)mem;
    const TV800JointVars j = TV800_JOINT_VARS(&m->v);
    int i;
    tv800_set_nominal(&MODEL_INFO, m, VR_ZZR1, &j);
    for (i = 0; i < 6; i++) m->v.theta_M[i] = 0.0;
    for (i = 0; i < 3; i++) {
        m->v.acc[i] = 0.0;
        m->v.tcp[i] = 0.0;
        m->v.acc_mount[i] = 0.0;
        m->v.acc_rpy[i] = 0.0;
    }
    m->v.tcp[2] = TV800_TCP_Z;                 /* the flange centre, as the plant's tcp */
    m->v.acc_mount[2] = TV800_ACC_MOUNT_Z;     /* the payload centre, as the plant's acc_mount */
    m->v.acc_bandwidth = TV800_ACC_BANDWIDTH; /* the plant's (ADXL355 at 4 kHz ODR) */
    m->v.gravity = TV800_GRAVITY;
    m->v.f_c = 0.25; /* docs/tip_monitor.md: far below the arm's first mode (8.6 Hz), for a small encoder leak there */
    m->v.filter_order = 3;
    m->v.init_at_rest = 1;
    m->v.deflection_model = 1;
    m->v.deflection_every = 128; /* 32 ms at the 0.25 ms step: the evaluation's cost / 128 (docs/tip_monitor.md) */
}

/* ---------------------------------------------------------------- kinematics */

/** The points and sensor frame the filter uses, from the pose (o, R6) of frame 6 at the link posture:
 *  the sensor point y (m), the sensor -> floor rotation R and the lever arm l from the sensor to the
 *  tool centre point (m), floor frame. */
static void link_kinematics(const Model *m, const double o[3], const double R6[9], double y[3], double R[9], double l[3])
{
    const double *mt = m->v.acc_mount, *d = m->s.lever6, *S = m->s.R6s;
    int i, j;
    for (i = 0; i < 3; i++) {
        const double *r = R6 + 3 * i;
        y[i] = o[i] + (r[0] * mt[0] + r[1] * mt[1] + r[2] * mt[2]);
        l[i] = r[0] * d[0] + r[1] * d[1] + r[2] * d[2];
        for (j = 0; j < 3; j++) R[3 * i + j] = r[0] * S[j] + r[1] * S[3 + j] + r[2] * S[6 + j];
    }
}

/** The tool centre point o + R6 tcp of the frame-6 pose (o, R6) (m, floor frame). */
static void tcp_point(const Model *m, const double o[3], const double R6[9], double pm[3])
{
    int i;
    for (i = 0; i < 3; i++) pm[i] = o[i] + R6[3 * i] * m->v.tcp[0] + R6[3 * i + 1] * m->v.tcp[1] + R6[3 * i + 2] * m->v.tcp[2];
}

/** Bias estimate of a robot at rest: the measured specific force minus gravity, R^T (0, 0, g). */
static void rest_bias(const Model *m, const double R[9], double b[3])
{
    int i;
    for (i = 0; i < 3; i++) b[i] = m->v.init_at_rest ? m->v.acc[i] - R[6 + i] * m->v.gravity : 0.0;
}

/** The gains for sample spacing dt > 0 (s): all poles at r = exp(-2 pi f_c dt), s = 1 - r (top). */
static void filter_gains(const Model *m, double dt, TMGains *g)
{
    const double s = -expm1(-2.0 * PI * m->v.f_c * dt);
    const double alpha = -expm1(-2.0 * PI * m->v.acc_bandwidth * dt);
    g->dt = dt;
    if (m->v.filter_order == 3) {
        g->k1 = s * (3.0 - 3.0 * s + s * s);
        g->k2 = (3.0 * s * s - 1.5 * s * s * s) / dt;
        g->g3 = s * s * s / (dt * dt);
    } else {
        g->k1 = s * (2.0 - s);
        g->k2 = s * s / dt;
        g->g3 = 0.0;
    }
    g->inv_lp = alpha > 0 ? 1.0 / alpha : 0.0;
    g->c_p = dt * dt / 6.0;
    g->c_v = dt / 2.0;
}

/** The virtual motor joint angles qm = n_G theta_M (rad). */
static void motor_angles(const Model *m, double qm[6])
{
    int i;
    for (i = 0; i < 6; i++) qm[i] = m->v.n_G[i] * m->v.theta_M[i];
}

/* ---------------------------------------------------------------- the deflection model */

/** The static link posture at the motor posture qm: q = qm - K_G^-1 g_L(q), TV800_STATIC_ITERATIONS
 *  fixed-point iterations from qm; fmi2Error if its deflection is not finite or beyond TM_STATE_MAX. */
static fmi2Status static_posture(FMUInstance *inst, const Model *m, const double qm[6], double q[6])
{
    double gL[6];
    int i, it;
    memcpy(q, qm, 6 * sizeof *q);
    for (it = 0; it < TV800_STATIC_ITERATIONS; it++) {
        rm_gravity(q, m->s.pi, m->v.gravity, gL);
        for (i = 0; i < 6; i++) q[i] = qm[i] - gL[i] / m->v.k_G[i];
    }
    for (i = 0; i < 6; i++)
        if (!(fabs(qm[i] - q[i]) <= TM_STATE_MAX))
            return fmu_error(inst, "the deflection model's static deflection of joint %d is not finite or beyond %g", i + 1,
                             TM_STATE_MAX);
    return fmi2OK;
}

/** The link dynamics held between evaluations at link posture q (rad), velocity v (rad/s), sample
 *  spacing dt (s) (TMLinkDyn, top); fmi2Error if M_L(q) + E is not positive definite or (q, v) or
 *  the result is not finite or beyond TM_STATE_MAX. */
static fmi2Status link_dynamics_at(FMUInstance *inst, const Model *m, const double q[6], const double v[6], double dt,
                                   TMLinkDyn *d)
{
    double M[36];
    int i, j;
    for (i = 0; i < 6; i++)
        if (!(fabs(q[i]) <= TM_STATE_MAX && fabs(v[i]) <= TM_STATE_MAX))
            return fmu_error(inst, "the deflection model's link angle or velocity of joint %d is not finite or beyond %g", i + 1,
                             TM_STATE_MAX);
    memset(d, 0, sizeof *d);
    memcpy(d->q, q, sizeof d->q);
    memcpy(d->v, v, sizeof d->v);
    d->dt = dt;
    d->half_dt = 0.5 * dt;
    rm_dynamics(q, v, m->s.pi, m->v.gravity, M, d->h);
    for (i = 0; i < 6; i++) {
        const double D = m->v.d_G[i] + m->v.d_L[i];
        M[7 * i] += 0.5 * dt * D + 0.25 * dt * dt * m->v.k_G[i];
        d->ca[i] = 0.5 * m->v.k_G[i] + m->v.d_G[i] / dt;
        d->cb[i] = 0.5 * m->v.k_G[i] - m->v.d_G[i] / dt;
        d->cv[i] = 0.5 * dt * m->v.k_G[i] + D;
    }
    if (la_cholesky(M, 6) != 0) return fmu_error(inst, "the deflection model's M_L(q_L) + E is not positive definite");
    for (j = 0; j < 6; j++) { /* column j of dt times the inverse */
        double x[6] = {0, 0, 0, 0, 0, 0};
        x[j] = dt;
        la_cholesky_solve(M, 6, x);
        for (i = 0; i < 6; i++) d->B[6 * i + j] = x[i];
    }
    for (i = 0; i < 36; i++)
        if (!(fabs(d->B[i]) <= TM_STATE_MAX) || (i < 6 && !(fabs(d->h[i]) <= TM_STATE_MAX)))
            return fmu_error(inst, "the deflection model's held dynamics at q_L are not finite or beyond %g", TM_STATE_MAX);
    return fmi2OK;
}

/**
 * The deflection model's link posture at this sample (top): at the first sample the static posture,
 * at rest; after it one trapezoidal step from qm_prev to qm, with the held dynamics evaluated again
 * at the step's start every deflection_every samples and whenever dt changes.
 */
static fmi2Status link_step(FMUInstance *inst, Model *m, const double qm[6], double dt, int first)
{
    ModelState *s = &m->s;
    const TMLinkDyn *d = &s->dyn;
    double r[6];
    int i;
    if (first) {
        if (static_posture(inst, m, qm, s->qL) != fmi2OK) return fmi2Error;
        memset(s->vL, 0, sizeof s->vL);
        s->dyn_count = 0;
    }
    if ((first || s->dyn_count == 0 || d->dt != dt) && link_dynamics_at(inst, m, s->qL, s->vL, dt, &s->dyn) != fmi2OK)
        return fmi2Error;
    if (!first) { /* B is symmetric: dv = B r by its columns */
        const double *restrict kG = m->v.k_G, *restrict qp = s->qm_prev;
        double *restrict qL = s->qL, *restrict vL = s->vL;
        double dv[6] = {0, 0, 0, 0, 0, 0};
        int j;
        for (i = 0; i < 6; i++) r[i] = d->ca[i] * qm[i] + d->cb[i] * qp[i] - kG[i] * qL[i] - d->cv[i] * vL[i] - d->h[i];
        for (j = 0; j < 6; j++)
            for (i = 0; i < 6; i++) dv[i] += d->B[6 * j + i] * r[j];
        for (i = 0; i < 6; i++) {
            qL[i] += dt * vL[i] + d->half_dt * dv[i];
            vL[i] += dv[i];
        }
    }
    memcpy(s->qm_prev, qm, sizeof s->qm_prev);
    return fmi2OK;
}

/**
 * The link kinematics K = (y, R, l) at the link posture q and the virtual motor tip pm at the motor
 * posture qm at sample k (top): one forward kinematics per sample, of q at even k and of qm at odd k
 * (both at k = 0); the other one linear in its last two evaluations, two samples apart,
 * X_k = (3 X_k-1 - X_k-3) / 2 (at k = 1 and 2 the one last evaluated).
 */
static void alternating_kinematics(const Model *m, ModelState *s, const double q[6], const double qm[6],
                                   double K[TM_LINK], double pm[3])
{
    double o[3], R6[9];
    int i;
    if (s->k == 0 || !(s->k & 1)) {
        rm_frame6(q, o, R6);
        link_kinematics(m, o, R6, K, K + 3, K + 12);
        memcpy(s->link_hist[1], s->k <= 1 ? K : s->link_hist[0], sizeof s->link_hist[1]);
        memcpy(s->link_hist[0], K, sizeof s->link_hist[0]);
    }
    if (s->k == 0 || (s->k & 1)) {
        rm_frame6(qm, o, R6);
        tcp_point(m, o, R6, pm);
        memcpy(s->motor_hist[1], s->k <= 1 ? pm : s->motor_hist[0], sizeof s->motor_hist[1]);
        memcpy(s->motor_hist[0], pm, sizeof s->motor_hist[0]);
    }
    if (s->k == 0) return;
    if (s->k & 1)
        for (i = 0; i < TM_LINK; i++) K[i] = 1.5 * s->link_hist[0][i] - 0.5 * s->link_hist[1][i];
    else
        for (i = 0; i < 3; i++) pm[i] = 1.5 * s->motor_hist[0][i] - 0.5 * s->motor_hist[1][i];
}

/* ---------------------------------------------------------------- initialisation */

/** fmi2ExitInitializationMode: the sensor orientation; the filter starts at the first step. */
static fmi2Status model_initialize(FMUInstance *inst, void *mem, double t0)
{
    Model *m = (Model *)mem;
    int i;
    (void)inst;
    fmu_grid_init(&m->s.grid, t0, 0.0); /* the grid step is the master's first communication step */
    memset(m->s.p, 0, sizeof m->s.p);
    memset(m->s.v, 0, sizeof m->s.v);
    memset(m->s.b, 0, sizeof m->s.b);
    memset(m->s.lever, 0, sizeof m->s.lever);
    memset(m->s.motor, 0, sizeof m->s.motor);
    memset(m->s.raw_prev, 0, sizeof m->s.raw_prev);
    memset(m->s.f_prev, 0, sizeof m->s.f_prev);
    memset(m->s.R_prev, 0, sizeof m->s.R_prev);
    memset(&m->s.gains, 0, sizeof m->s.gains);
    memset(m->s.qm_prev, 0, sizeof m->s.qm_prev);
    memset(m->s.qL, 0, sizeof m->s.qL);
    memset(m->s.vL, 0, sizeof m->s.vL);
    memset(&m->s.dyn, 0, sizeof m->s.dyn);
    memset(m->s.link_hist, 0, sizeof m->s.link_hist);
    memset(m->s.motor_hist, 0, sizeof m->s.motor_hist);
    m->s.k = 0;
    m->s.dyn_count = 0;
    for (i = 0; i < RM_NPI; i++) m->s.pi[i] = *tv800_base_param(&MODEL_INFO, m, VR_ZZR1, i);
    rm_rpy_matrix(m->v.acc_rpy, m->s.R6s);
    for (i = 0; i < 3; i++) m->s.lever6[i] = m->v.tcp[i] - m->v.acc_mount[i];
    m->s.started = 0;
    return fmi2OK;
}

/* ---------------------------------------------------------------- stepping and outputs */

/** Pushes sample x into a three-sample history (newest first); fills it on the first sample. */
static void push(double hist[3][3], const double x[3], int first)
{
    int i;
    for (i = 0; i < 3; i++) {
        hist[2][i] = first ? x[i] : hist[1][i];
        hist[1][i] = first ? x[i] : hist[0][i];
        hist[0][i] = x[i];
    }
}

/** fmi2DoStep: one filter sample with the inputs at t, prediction to t + h (the top's equations). */
static fmi2Status model_do_step(FMUInstance *inst, void *mem, double t, double h)
{
    Model *m = (Model *)mem;
    double qm[6], K[TM_LINK], pm[3], e[3], f[3], a[3], a1[3], dt;
    const double *y = K, *R = K + 3, *l = K + 12;
    const TMGains *g = &m->s.gains;
    long long steps;
    int i;
    if (fmu_grid_step(inst, &m->s.grid, t, h, "the communication grid step", &steps) != fmi2OK) return fmi2Error;
    dt = fmu_grid_span(&m->s.grid, steps);
    if (!(dt >= TM_MIN_STEP)) /* the filter's gains divide by the sample spacing and its square */
        return fmu_error(inst, "fmi2DoStep: the step h = %.17g s spans %g s on the grid: shorter than the %g s the "
                               "filter's gains are defined for", h, dt, TM_MIN_STEP);
    if (m->s.gains.dt != dt) filter_gains(m, dt, &m->s.gains);
    motor_angles(m, qm);
    if (m->v.deflection_model) {
        if (link_step(inst, m, qm, dt, !m->s.started) != fmi2OK) return fmi2Error;
        alternating_kinematics(m, &m->s, m->s.qL, qm, K, pm);
        m->s.dyn_count = m->s.dyn_count + 1 < m->v.deflection_every ? m->s.dyn_count + 1 : 0;
    } else {
        double o[3], R6[9];
        rm_frame6(qm, o, R6);
        link_kinematics(m, o, R6, K, K + 3, K + 12);
        tcp_point(m, o, R6, pm);
    }
    m->s.k++;
    for (i = 0; i < 3; i++) /* the sensor's low-pass inverted (inv_lp = 0: no low-pass to invert) */
        f[i] = (m->s.started && g->inv_lp > 0) ? m->s.raw_prev[i] + (m->v.acc[i] - m->s.raw_prev[i]) * g->inv_lp
                                                : m->v.acc[i];
    if (!m->s.started) {
        memcpy(m->s.p, y, sizeof m->s.p);
        rest_bias(m, R, m->s.b);
        memcpy(m->s.f_prev, f, sizeof f);
        memcpy(m->s.R_prev, R, sizeof m->s.R_prev);
    }
    push(m->s.lever, l, !m->s.started);
    push(m->s.motor, pm, !m->s.started);
    m->s.started = 1;
    /* correction with the encoders */
    for (i = 0; i < 3; i++) {
        e[i] = y[i] - m->s.p[i];
        m->s.p[i] += g->k1 * e[i];
        m->s.v[i] += g->k2 * e[i];
    }
    for (i = 0; i < 3; i++) m->s.b[i] -= g->g3 * (R[i] * e[0] + R[3 + i] * e[1] + R[6 + i] * e[2]);
    /* prediction with the accelerometer, rotated into the floor frame, gravity removed */
    for (i = 0; i < 3; i++) {
        const double *r = R + 3 * i, *r1 = m->s.R_prev + 3 * i, *f1 = m->s.f_prev, *b = m->s.b;
        a[i] = r[0] * (f[0] - b[0]) + r[1] * (f[1] - b[1]) + r[2] * (f[2] - b[2]);
        a1[i] = r1[0] * (f1[0] - b[0]) + r1[1] * (f1[1] - b[1]) + r1[2] * (f1[2] - b[2]);
    }
    a[2] -= m->v.gravity;
    a1[2] -= m->v.gravity;
    memcpy(m->s.raw_prev, m->v.acc, sizeof m->s.raw_prev);
    memcpy(m->s.f_prev, f, sizeof f);
    memcpy(m->s.R_prev, R, sizeof m->s.R_prev);
    for (i = 0; i < 3; i++) {
        m->s.p[i] += dt * m->s.v[i] + g->c_p * (4.0 * a[i] - a1[i]);
        m->s.v[i] += g->c_v * (3.0 * a[i] - a1[i]);
        if (!(fabs(m->s.p[i]) <= TM_STATE_MAX && fabs(m->s.v[i]) <= TM_STATE_MAX && fabs(m->s.b[i]) <= TM_STATE_MAX))
            return fmu_error(inst, "t = %.6f s: the filter state diverged (p, v or b[%d] beyond %g)", t, i + 1, TM_STATE_MAX);
    }
    m->s.grid.n += steps;
    return fmi2OK;
}

/** Computes the outputs: the filter's prediction plus the extrapolated lever arm (top). */
static fmi2Status model_update_outputs(FMUInstance *inst, void *mem)
{
    Model *m = (Model *)mem;
    int i;
    if (!m->s.started) { /* before the first sample: the static link posture of the current inputs, at rest */
        double qm[6], qL[6], o[3], R6[9], y[3], R[9], l[3], pm[3];
        motor_angles(m, qm);
        rm_frame6(qm, o, R6);
        tcp_point(m, o, R6, pm);
        if (m->v.deflection_model) {
            if (static_posture(inst, m, qm, qL) != fmi2OK) return fmi2Error;
            rm_frame6(qL, o, R6);
        }
        link_kinematics(m, o, R6, y, R, l);
        rest_bias(m, R, m->v.acc_bias_est);
        for (i = 0; i < 3; i++) {
            m->v.p_tip_est[i] = y[i] + l[i];
            m->v.p_acc_est[i] = y[i];
            m->v.v_tip_est[i] = 0.0;
            m->v.p_motor_tip[i] = pm[i];
        }
        return fmi2OK;
    }
    {
        const double hs = fmu_grid_span(&m->s.grid, 1);
        const double (*l)[3] = (const double (*)[3])m->s.lever, (*pm)[3] = (const double (*)[3])m->s.motor;
        for (i = 0; i < 3; i++) {
            /* quadratic through the samples at -h, -2h, -3h of the output time, at 0 (value, slope) */
            m->v.p_acc_est[i] = m->s.p[i];
            m->v.p_tip_est[i] = m->s.p[i] + (3.0 * l[0][i] - 3.0 * l[1][i] + l[2][i]);
            m->v.v_tip_est[i] = m->s.v[i] + (hs > 0 ? (5.0 * l[0][i] - 8.0 * l[1][i] + 3.0 * l[2][i]) / (2.0 * hs) : 0.0);
            m->v.p_motor_tip[i] = 3.0 * pm[0][i] - 3.0 * pm[1][i] + pm[2][i];
            m->v.acc_bias_est[i] = m->s.b[i];
        }
    }
    return fmi2OK;
}

/**
 * Checks a restored state (ModelInfo.validate_state; the framework has checked every variable
 * against its table row). Initialised: the started flag is 0 or 1, the sensor orientation is that of
 * acc_rpy, every state quantity is finite and within TM_STATE_MAX, the deflection model's held
 * quantities are those of the points they were evaluated at, and the grid is sound.
 */
static fmi2Status model_validate_state(FMUInstance *inst, const void *mem, int phase)
{
    const Model *m = (const Model *)mem;
    double R6s[9];
    int i, j;
    if (phase != FMU_STEP_COMPLETE && phase != FMU_TERMINATED) return fmi2OK;
    if (m->s.started != 0 && m->s.started != 1)
        return fmu_error(inst, "restored state: started flag = %d, must be 0 or 1", m->s.started);
    rm_rpy_matrix(m->v.acc_rpy, R6s);
    if (memcmp(R6s, m->s.R6s, sizeof R6s) != 0)
        return fmu_error(inst, "restored state: the sensor orientation in use differs from acc_rpy");
    for (i = 0; i < 3; i++)
        if (m->s.lever6[i] != m->v.tcp[i] - m->v.acc_mount[i])
            return fmu_error(inst, "restored state: the lever arm in use differs from tcp - acc_mount");
    for (i = 0; i < 3; i++) {
        const double q[11] = {m->s.p[i], m->s.v[i], m->s.b[i], m->s.lever[0][i], m->s.lever[1][i], m->s.lever[2][i],
                              m->s.motor[0][i], m->s.motor[1][i], m->s.motor[2][i], m->s.raw_prev[i], m->s.f_prev[i]};
        for (j = 0; j < 11; j++)
            if (!(fabs(q[j]) <= TM_STATE_MAX))
                return fmu_error(inst, "restored state: filter quantity %d of axis %d = %g is not finite or beyond %g", j + 1,
                                 i + 1, q[j], TM_STATE_MAX);
    }
    for (i = 0; i < RM_NPI; i++)
        if (m->s.pi[i] != *tv800_base_param(&MODEL_INFO, (void *)m, VR_ZZR1, i))
            return fmu_error(inst, "restored state: base parameter %d in use differs from its variable", i + 1);
    for (i = 0; i < 6; i++) {
        const double q[3] = {m->s.qm_prev[i], m->s.qL[i], m->s.vL[i]};
        for (j = 0; j < 3; j++)
            if (!(fabs(q[j]) <= TM_STATE_MAX))
                return fmu_error(inst, "restored state: deflection-model quantity %d of joint %d = %g is not finite or beyond %g",
                                 j + 1, i + 1, q[j], TM_STATE_MAX);
    }
    if (!(m->s.dyn_count >= 0 && m->s.dyn_count < m->v.deflection_every))
        return fmu_error(inst, "restored state: deflection-model sample counter %d is not in [0, %d)", m->s.dyn_count,
                         m->v.deflection_every);
    if (!(m->s.k >= 0 && m->s.k <= m->s.grid.n && (m->s.k > 0) == (m->s.started != 0)))
        return fmu_error(inst, "restored state: sample count %lld does not fit the grid (%lld steps) and the started flag",
                         m->s.k, (long long)m->s.grid.n);
    for (i = 0; i < 2; i++)
        for (j = 0; j < TM_LINK; j++)
            if (!(fabs(m->s.link_hist[i][j]) <= (j >= 3 && j < 12 ? 1.0 + 1e-9 : TM_STATE_MAX) &&
                  (j >= 3 || fabs(m->s.motor_hist[i][j]) <= TM_STATE_MAX)))
                return fmu_error(inst, "restored state: kinematics history element %d is not finite or beyond its bound", j + 1);
    for (i = 0; i < 9; i++)
        if (!(fabs(m->s.R_prev[i]) <= 1.0 + 1e-9))
            return fmu_error(inst, "restored state: previous rotation element %d = %g is not in [-1, 1]", i + 1, m->s.R_prev[i]);
    if (m->v.deflection_model && m->s.started) { /* the held quantities: those of their evaluation points */
        TMLinkDyn d;
        if (!(m->s.dyn.dt >= TM_MIN_STEP && m->s.dyn.dt <= TM_MAX_STEP))
            return fmu_error(inst, "restored state: the deflection model's sample spacing %g s is not in [%g, %g]",
                             m->s.dyn.dt, TM_MIN_STEP, TM_MAX_STEP);
        if (link_dynamics_at(inst, m, m->s.dyn.q, m->s.dyn.v, m->s.dyn.dt, &d) != fmi2OK) return fmi2Error;
        if (memcmp(&d, &m->s.dyn, sizeof d) != 0)
            return fmu_error(inst, "restored state: the deflection model's held dynamics differ from those of their point");
    }
    if (m->s.gains.dt != 0) { /* gains in use: those of their sample spacing */
        TMGains g;
        if (!(m->s.gains.dt >= TM_MIN_STEP && m->s.gains.dt <= TM_MAX_STEP))
            return fmu_error(inst, "restored state: the gains' sample spacing %g s is not in [%g, %g]", m->s.gains.dt,
                             TM_MIN_STEP, TM_MAX_STEP);
        filter_gains(m, m->s.gains.dt, &g);
        if (memcmp(&g, &m->s.gains, sizeof g) != 0)
            return fmu_error(inst, "restored state: the filter gains differ from those of f_c, filter_order and acc_bandwidth");
    }
    if (m->s.started && !(m->s.grid.h > 0))
        return fmu_error(inst, "restored state: the filter has started but the grid step is %g", m->s.grid.h);
    return fmu_grid_check(inst, &m->s.grid, 0.0);
}

const ModelInfo MODEL_INFO = {
    "TipMonitor",
    "The TV800's arm tip as the paper measured it (Oaki, section 2): a complementary filter over the motor "
    "encoders (low frequencies, forward kinematics of n_G theta_M minus the model's gear deflection) and a "
    "3-axis accelerometer on the payload (high frequencies, rotated into the floor frame by the same "
    "kinematics, gravity removed), with the "
    "accelerometer bias estimated. Inputs: theta_M and the accelerometer's three signals; outputs: the "
    "estimated tip position and velocity, the virtual motor tip and the bias estimate. Monitoring only.",
    VARIABLES,
    sizeof VARIABLES / sizeof VARIABLES[0],
    VR_COUNT_,
    sizeof(Model),
    1, /* before the first step the outputs are those of the current inputs */
    2.1,
    TV800_TS, /* DefaultExperiment stepSize (s): the control period */
    model_set_defaults,
    model_initialize,
    model_do_step,
    model_update_outputs,
    TM_MAX_STEP,
    model_validate_state,
};
