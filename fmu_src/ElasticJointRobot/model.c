/*
 * model.c — ElasticJointRobot: the TV800 with six elastic (harmonic-drive) joints.
 *
 * Six motor/gear/link two-inertia joints coupled by the nonlinear rigid-body link dynamics
 * (Oaki, eqs. 1-2; SPEC section 3):
 *
 *   m_M th''_M + d_M th'_M + f_M sgn(th'_M) = e u - n_G tau_G                          (1)
 *   M_L(th_L) th''_L + c_L(th'_L, th_L) + g_L(th_L) + D_L th'_L = tau_G + tau_dist     (2)
 *   tau_G = K_G (n_G th_M - th_L) + D_G (n_G th'_M - th'_L)
 *
 * integrated with n_substeps classical RK4 sub-steps per communication step. Coulomb friction
 * is a stick-slip model with exact stop events (friction_model = 1): a motor at rest stays at rest
 * while the torque on it is at most f_M; a sliding motor whose velocity reaches zero inside a
 * sub-step is stopped at the (interpolated) instant and the rest of the sub-step integrated in
 * the new mode. friction_model = 2 is the smooth f_M tanh(omega/omega_c) alternative.
 * M_L, c_L + g_L and the tip kinematics come from the generated robot model (robot_model.h).
 */
#include <math.h>
#include <string.h>

#include "fmu_framework.h"
#include "linalg.h"
#include "nominal_parameters.h"
#include "robot_model.h"
#include "variables.h"

FMU_DECLARE_VARIABLES(ELASTIC_JOINT_ROBOT_VARIABLES);
FMU_VARIABLE_TABLE(ELASTIC_JOINT_ROBOT_VARIABLES, VARIABLES);

/** Number of joints. */
#define NJ 6
/** Number of continuous states: th_M, th'_M, th_L, th'_L (6 each). */
#define NX 24
/** Offsets of the state groups in x. */
#define XM 0   /* motor angles th_M (rad) */
#define WM 6   /* motor velocities th'_M (rad/s) */
#define XL 12  /* link angles th_L (rad) */
#define WL 18  /* link velocities th'_L (rad/s) */
/** Largest number of friction stop events handled within one sub-step. */
#define MAX_EVENTS 24
/** Pi. */
#define PI 3.14159265358979323846

/** Internal state of the plant (after the variables in model memory; plain data, no pointers). */
typedef struct ModelState {
    double x[NX];       /**< continuous state: th_M, th'_M (rad, rad/s), th_L, th'_L (rad, rad/s) */
    int stuck[NJ];      /**< 1: motor held at rest by friction or brake (friction_model 1) */
    double pi[RM_NPI];  /**< the 36 base parameters gathered from the variables (ALL_BASE_NAMES order) */
    long long n_events; /**< friction stop events so far (diagnostics) */
} ModelState;

/** The model memory: variables at offset 0 (as the framework requires), then the state. */
typedef struct Model {
    ModelVariables v; /**< the FMI variables */
    ModelState s;     /**< internal state */
} Model;

/** Joint limits (rad), from the TV800 data sheet: lower, upper per joint. */
static const double JOINT_LIMITS[NJ][2] = {
    {-170.0 * PI / 180, 170.0 * PI / 180}, {-100.0 * PI / 180, 150.0 * PI / 180},
    {-127.0 * PI / 180, 167.0 * PI / 180}, {-190.0 * PI / 180, 190.0 * PI / 180},
    {-120.0 * PI / 180, 120.0 * PI / 180}, {-360.0 * PI / 180, 360.0 * PI / 180}};

/* ---------------------------------------------------------------- defaults */

/** Address of the variable holding base parameter i (0…35, robot-model order = VR order). */
static double *base_param(Model *m, int i)
{
    int k;
    const FMUVariable *var = fmu_find_variable(&MODEL_INFO, (unsigned)VR_ZZR1 + (unsigned)i, &k);
    return (double *)((char *)m + var->offset);
}

/** Sets every variable to its default: the nominal TV800 at the PTP start posture. */
static void model_set_defaults(void *mem)
{
    Model *m = (Model *)mem;
    static const double pi[RM_NPI] = NOMINAL_PI;
    static const double mM[NJ] = NOMINAL_M_M, kG[NJ] = NOMINAL_K_G, dM[NJ] = NOMINAL_D_M, dL[NJ] = NOMINAL_D_L,
                        dG[NJ] = NOMINAL_D_G, fM[NJ] = NOMINAL_F_M, nG[NJ] = NOMINAL_N_G, e[NJ] = NOMINAL_E;
    int i;
    for (i = 0; i < RM_NPI; i++) *base_param(m, i) = pi[i];
    memcpy(m->v.m_M, mM, sizeof mM);
    memcpy(m->v.k_G, kG, sizeof kG);
    memcpy(m->v.d_M, dM, sizeof dM);
    memcpy(m->v.d_L, dL, sizeof dL);
    memcpy(m->v.d_G, dG, sizeof dG);
    memcpy(m->v.f_M, fM, sizeof fM);
    memcpy(m->v.n_G, nG, sizeof nG);
    memcpy(m->v.e, e, sizeof e);
    for (i = 0; i < NJ; i++) m->v.q0[i] = 0.0;
    m->v.q0[1] = PI / 2; /* PTP start posture q_A = [0, 90, 0, 0, 0, 0] deg */
    m->v.tcp[0] = 0.0;
    m->v.tcp[1] = 0.0;
    m->v.tcp[2] = 0.085;
    m->v.gravity = 9.81;
    m->v.n_substeps = 4;
    m->v.friction_model = 1;
    m->v.omega_c = 0.0075; /* converged to 1 % (tests/test_plant.py); needs n_substeps >= 32 */
    m->v.encoder_counts = 0;
    m->v.omega_M_max = 1.0e4;
    m->v.omega_L_max = 100.0;
    m->v.check_workspace = 1;
}

/** Gathers the 36 base parameters from their variables, in robot-model order. */
static void gather_pi(Model *m)
{
    int i;
    for (i = 0; i < RM_NPI; i++) m->s.pi[i] = *base_param(m, i);
}

/* ---------------------------------------------------------------- equations */

/** Gear torque tau_G (link side, N m) of every joint at state x. */
static void gear_torque(const Model *m, const double *x, double *tauG)
{
    int i;
    for (i = 0; i < NJ; i++)
        tauG[i] = m->v.k_G[i] * (m->v.n_G[i] * x[XM + i] - x[XL + i]) +
                  m->v.d_G[i] * (m->v.n_G[i] * x[WM + i] - x[WL + i]);
}

/**
 * Right-hand side dx/dt of eqs. (1)-(2) at state x.
 * lock[i]: motor i held (brake or stick: th'_M = th''_M = 0); s[i]: direction of its Coulomb
 * friction when sliding (friction_model 1).
 * Returns 0, or -1 if M_L(th_L) is not positive definite.
 */
static int rhs(const Model *m, const double *x, const int *lock, const double *s, double *dx)
{
    double M[RM_NJ * RM_NJ], h[RM_NJ], tauG[NJ], b[NJ];
    int i;
    gear_torque(m, x, tauG);
    for (i = 0; i < NJ; i++) { /* (1) motor side */
        double fr;
        if (lock[i]) {
            dx[XM + i] = 0.0;
            dx[WM + i] = 0.0;
            continue;
        }
        fr = m->v.friction_model == 2 ? m->v.f_M[i] * tanh(x[WM + i] / m->v.omega_c) : m->v.f_M[i] * s[i];
        dx[XM + i] = x[WM + i];
        dx[WM + i] = (m->v.e[i] * m->v.u[i] - m->v.d_M[i] * x[WM + i] - fr - m->v.n_G[i] * tauG[i]) / m->v.m_M[i];
    }
    /* (2) link side: M_L th''_L = tau_G + tau_dist - (c_L + g_L) - D_L th'_L */
    rm_dynamics(x + XL, x + WL, m->s.pi, m->v.gravity, M, h);
    for (i = 0; i < NJ; i++) b[i] = tauG[i] + m->v.tau_dist[i] - h[i] - m->v.d_L[i] * x[WL + i];
    if (la_cholesky(M, NJ) != 0) return -1;
    la_cholesky_solve(M, NJ, b);
    for (i = 0; i < NJ; i++) {
        dx[XL + i] = x[WL + i];
        dx[WL + i] = b[i];
    }
    return 0;
}

/** Reports M_L not positive definite at the link posture q, naming it and the smallest eigenvalue. */
static fmi2Status not_pd(FMUInstance *inst, const Model *m, const double *q, const char *where)
{
    double M[RM_NJ * RM_NJ];
    rm_mass(q, m->s.pi, M);
    return fmu_error(inst,
                     "%s: the link inertia matrix M_L is not positive definite at theta_L = [%.4g, %.4g, %.4g, %.4g, "
                     "%.4g, %.4g] deg (smallest eigenvalue %.4g kg m^2): the base parameters are not physically "
                     "consistent",
                     where, q[0] * 180 / PI, q[1] * 180 / PI, q[2] * 180 / PI, q[3] * 180 / PI, q[4] * 180 / PI,
                     q[5] * 180 / PI, la_sym_min_eig(M, NJ));
}

/** One classical RK4 step of length dt from x to x1 with fixed friction modes. Returns rhs's code. */
static int rk4(const Model *m, const double *x, double dt, const int *lock, const double *s, double *x1)
{
    double k1[NX], k2[NX], k3[NX], k4[NX], y[NX];
    int i;
    if (rhs(m, x, lock, s, k1)) return -1;
    for (i = 0; i < NX; i++) y[i] = x[i] + 0.5 * dt * k1[i];
    if (rhs(m, y, lock, s, k2)) return -1;
    for (i = 0; i < NX; i++) y[i] = x[i] + 0.5 * dt * k2[i];
    if (rhs(m, y, lock, s, k3)) return -1;
    for (i = 0; i < NX; i++) y[i] = x[i] + dt * k3[i];
    if (rhs(m, y, lock, s, k4)) return -1;
    for (i = 0; i < NX; i++) x1[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    return 0;
}

/**
 * Friction modes at state x (stick-slip model): updates stuck[] (breakaway when the torque on a
 * motor at rest exceeds f_M) and sets lock[] and the sliding direction s[].
 */
static void friction_modes(const Model *m, const double *x, int *stuck, int *lock, double *s)
{
    double tauG[NJ];
    int i;
    gear_torque(m, x, tauG);
    for (i = 0; i < NJ; i++) {
        s[i] = 0.0;
        lock[i] = 0;
        if (m->v.brake[i]) {
            stuck[i] = 1;
            lock[i] = 1;
            continue;
        }
        if (m->v.friction_model == 2) {
            stuck[i] = 0;
            continue;
        }
        if (!stuck[i] && x[WM + i] == 0.0) stuck[i] = 1;
        if (stuck[i]) {
            /* torque on the motor at rest, without friction (th'_M = 0: no d_M term) */
            double tau = m->v.e[i] * m->v.u[i] - m->v.n_G[i] * tauG[i];
            if (fabs(tau) > m->v.f_M[i]) {
                stuck[i] = 0; /* breakaway */
                s[i] = tau > 0 ? 1.0 : -1.0;
            } else {
                lock[i] = 1;
            }
        } else {
            s[i] = x[WM + i] > 0 ? 1.0 : -1.0;
        }
    }
}

/**
 * Advances the state by one sub-step dt (s). With the stick-slip model, every motor stop inside
 * the sub-step is an event: the step is cut at the instant the velocity crosses zero (linear
 * interpolation between the sub-step's ends), the motor stopped, and the rest integrated in the
 * new mode.
 */
static int substep(Model *m, double dt)
{
    double rem = dt;
    int events = 0;
    while (rem > 0.0) {
        int lock[NJ], i, kmin = -1;
        double s[NJ], x1[NX], frac = 2.0;
        friction_modes(m, m->s.x, m->s.stuck, lock, s);
        for (i = 0; i < NJ; i++)
            if (lock[i]) m->s.x[WM + i] = 0.0;
        if (rk4(m, m->s.x, rem, lock, s, x1)) return -1;
        if (m->v.friction_model == 1)
            for (i = 0; i < NJ; i++) {
                double w0 = m->s.x[WM + i] * s[i], w1 = x1[WM + i] * s[i], fr;
                if (lock[i] || m->v.f_M[i] <= 0.0 || w1 > 0.0) continue;
                fr = w0 > 0.0 ? w0 / (w0 - w1) : 0.5; /* just broke away and turned back: bisect */
                if (fr < frac) {
                    frac = fr;
                    kmin = i;
                }
            }
        if (kmin < 0 || events >= MAX_EVENTS) {
            memcpy(m->s.x, x1, sizeof x1);
            if (kmin >= 0) /* event budget spent: stop every motor that reversed */
                for (i = 0; i < NJ; i++)
                    if (!lock[i] && m->v.f_M[i] > 0.0 && x1[WM + i] * s[i] <= 0.0) {
                        m->s.x[WM + i] = 0.0;
                        m->s.stuck[i] = 1;
                    }
            return 0;
        }
        events++;
        m->s.n_events++;
        if (frac > 0.0) {
            if (rk4(m, m->s.x, frac * rem, lock, s, x1)) return -1;
            memcpy(m->s.x, x1, sizeof x1);
        }
        m->s.x[WM + kmin] = 0.0; /* the motor stops here */
        m->s.stuck[kmin] = 1;
        rem -= frac * rem;
    }
    return 0;
}

/* ---------------------------------------------------------------- initialisation */

/** Checks that the parameters are physical; names the first offending variable. */
static fmi2Status check_parameters(FMUInstance *inst, const Model *m)
{
    int i;
    for (i = 0; i < NJ; i++) {
        if (!(m->v.m_M[i] > 0)) return fmu_error(inst, "m_M[%d] = %g: motor inertia must be > 0", i + 1, m->v.m_M[i]);
        if (!(m->v.k_G[i] > 0)) return fmu_error(inst, "k_G[%d] = %g: gear stiffness must be > 0", i + 1, m->v.k_G[i]);
        if (!(m->v.n_G[i] > 0)) return fmu_error(inst, "n_G[%d] = %g: gear ratio must be in (0, 1]", i + 1, m->v.n_G[i]);
        if (!(m->v.e[i] > 0)) return fmu_error(inst, "e[%d] = %g: torque coefficient must be > 0", i + 1, m->v.e[i]);
        if (m->v.q0[i] < JOINT_LIMITS[i][0] || m->v.q0[i] > JOINT_LIMITS[i][1])
            return fmu_error(inst, "q0[%d] = %g deg is outside the joint limits [%g, %g] deg", i + 1,
                             m->v.q0[i] * 180 / PI, JOINT_LIMITS[i][0] * 180 / PI, JOINT_LIMITS[i][1] * 180 / PI);
    }
    if (!(m->v.omega_M_max > 0) || !(m->v.omega_L_max > 0))
        return fmu_error(inst, "omega_M_max and omega_L_max must be > 0");
    return fmi2OK;
}

/** Checks M_L for positive definiteness on a grid over the joint limits (q1 does not enter M_L). */
static fmi2Status check_workspace(FMUInstance *inst, const Model *m)
{
    static const double f[5] = {0.0, 0.25, 0.5, 0.75, 1.0};
    int a, b, c, d, e;
    for (a = 0; a < 5; a++)
        for (b = 0; b < 5; b++)
            for (c = 0; c < 5; c++)
                for (d = 0; d < 5; d++)
                    for (e = 0; e < 3; e++) {
                        double q[NJ], M[RM_NJ * RM_NJ];
                        const int idx[5] = {a, b, c, d, 2 * e};
                        int j;
                        q[0] = 0.0;
                        for (j = 1; j < NJ; j++)
                            q[j] = JOINT_LIMITS[j][0] + f[idx[j - 1]] * (JOINT_LIMITS[j][1] - JOINT_LIMITS[j][0]);
                        rm_mass(q, m->s.pi, M);
                        if (la_cholesky(M, NJ) != 0) return not_pd(inst, m, q, "check_workspace");
                    }
    return fmi2OK;
}

/**
 * Static equilibrium of the sagged links (SPEC 3.3): solves K_G (q0 - th_L) = g_L(th_L) by
 * Newton's method with the analytic gravity Jacobian. Result in m->s.x[XL..].
 */
static fmi2Status static_equilibrium(FMUInstance *inst, Model *m)
{
    double *q = m->s.x + XL, r = 0.0;
    int it, i, j;
    memcpy(q, m->v.q0, sizeof(double) * NJ);
    for (it = 0; it < 50; it++) {
        double g[NJ], J[NJ * NJ], F[NJ], step = 0.0;
        rm_gravity(q, m->s.pi, m->v.gravity, g);
        rm_gravity_jacobian(q, m->s.pi, m->v.gravity, J);
        for (i = 0; i < NJ; i++) {
            F[i] = -(m->v.k_G[i] * (m->v.q0[i] - q[i]) - g[i]); /* Newton: J_F dq = -F */
            for (j = 0; j < NJ; j++) J[i * NJ + j] = -J[i * NJ + j] - (i == j ? m->v.k_G[i] : 0.0);
        }
        if (la_lu_solve(J, NJ, F) != 0) return fmu_error(inst, "static equilibrium: singular Jacobian");
        for (i = 0; i < NJ; i++) {
            q[i] += F[i];
            step = fmax(step, fabs(F[i]));
        }
        if (step < 1e-15) break;
    }
    {
        double g[NJ];
        rm_gravity(q, m->s.pi, m->v.gravity, g);
        for (i = 0; i < NJ; i++) r = fmax(r, fabs(m->v.k_G[i] * (m->v.q0[i] - q[i]) - g[i]));
    }
    if (!(r < 1e-9)) return fmu_error(inst, "static equilibrium not found (residual %g N m)", r);
    fmu_log(inst, FMU_LOG_EVENTS, "static equilibrium after %d Newton iterations, residual %.3g N m, sag of joint 2 %.4g mrad",
            it + 1, r, (m->v.q0[1] - q[1]) * 1e3);
    return fmi2OK;
}

/** fmi2ExitInitializationMode: checks the parameters, sets the sagged rest state (SPEC 3.3). */
static fmi2Status model_initialize(FMUInstance *inst, void *mem, double t0)
{
    Model *m = (Model *)mem;
    double M[RM_NJ * RM_NJ];
    int i;
    (void)t0;
    if (check_parameters(inst, m) != fmi2OK) return fmi2Error;
    gather_pi(m);
    memset(m->s.x, 0, sizeof m->s.x);
    if (m->v.check_workspace && check_workspace(inst, m) != fmi2OK) return fmi2Error;
    if (static_equilibrium(inst, m) != fmi2OK) return fmi2Error;
    rm_mass(m->s.x + XL, m->s.pi, M);
    if (la_cholesky(M, NJ) != 0) return not_pd(inst, m, m->s.x + XL, "initialisation");
    for (i = 0; i < NJ; i++) {
        m->s.x[XM + i] = m->v.q0[i] / m->v.n_G[i];
        m->s.stuck[i] = 1; /* motors at rest */
    }
    m->s.n_events = 0;
    return fmi2OK;
}

/* ---------------------------------------------------------------- stepping and outputs */

/** Checks the state after a sub-step: finite and within the speed bounds, else an error. */
static fmi2Status check_state(FMUInstance *inst, const Model *m, double t)
{
    int i;
    for (i = 0; i < NX; i++)
        if (!isfinite(m->s.x[i])) return fmu_error(inst, "t = %.6f s: the state diverged (non-finite value)", t);
    for (i = 0; i < NJ; i++) {
        if (fabs(m->s.x[WM + i]) > m->v.omega_M_max)
            return fmu_error(inst, "t = %.6f s: the state diverged: |omega_M[%d]| = %g > omega_M_max = %g rad/s", t, i + 1,
                             fabs(m->s.x[WM + i]), m->v.omega_M_max);
        if (fabs(m->s.x[WL + i]) > m->v.omega_L_max)
            return fmu_error(inst, "t = %.6f s: the state diverged: |omega_L[%d]| = %g > omega_L_max = %g rad/s", t, i + 1,
                             fabs(m->s.x[WL + i]), m->v.omega_L_max);
    }
    return fmi2OK;
}

/** fmi2DoStep: integrates [t, t + h] with n_substeps sub-steps, inputs held constant. */
static fmi2Status model_do_step(FMUInstance *inst, void *mem, double t, double h)
{
    Model *m = (Model *)mem;
    const int n = m->v.n_substeps;
    const double dt = h / n;
    int k;
    for (k = 0; k < n; k++) {
        double tk = t + k * dt;
        if (substep(m, dt) != 0) return not_pd(inst, m, m->s.x + XL, "fmi2DoStep");
        if (check_state(inst, m, tk + dt) != fmi2OK) return fmi2Error;
    }
    return fmi2OK;
}

/** Computes the outputs from the state and the current inputs. */
static fmi2Status model_update_outputs(FMUInstance *inst, void *mem)
{
    Model *m = (Model *)mem;
    double dx[NX], tauG[NJ], s[NJ], qm[NJ];
    int lock[NJ], stuck[NJ], i;
    memcpy(stuck, m->s.stuck, sizeof stuck);
    friction_modes(m, m->s.x, stuck, lock, s);
    if (rhs(m, m->s.x, lock, s, dx) != 0) return not_pd(inst, m, m->s.x + XL, "outputs");
    gear_torque(m, m->s.x, tauG);
    for (i = 0; i < NJ; i++) {
        double th = m->s.x[XM + i];
        if (m->v.encoder_counts > 0) {
            double res = 2.0 * PI / m->v.encoder_counts;
            th = res * floor(th / res);
        }
        m->v.theta_M[i] = th;
        m->v.omega_M[i] = m->s.x[WM + i];
        m->v.theta_L[i] = m->s.x[XL + i];
        m->v.omega_L[i] = m->s.x[WL + i];
        m->v.torsion[i] = m->v.n_G[i] * m->s.x[XM + i] - m->s.x[XL + i];
        m->v.tau_G[i] = tauG[i];
        m->v.motor_stuck[i] = lock[i];
        qm[i] = m->v.n_G[i] * m->s.x[XM + i];
    }
    rm_tip(m->s.x + XL, m->s.x + WL, dx + WL, m->v.tcp, m->v.p_tip, m->v.v_tip, m->v.a_tip);
    rm_tip_position(qm, m->v.tcp, m->v.p_motor_tip);
    return fmi2OK;
}

const ModelInfo MODEL_INFO = {
    "ElasticJointRobot",
    "TV800 6-DOF industrial robot with elastic harmonic-drive joints (Oaki, eqs. 1-2): six motor/gear/link "
    "two-inertia joints coupled by the nonlinear rigid-body link dynamics, stick-slip motor Coulomb friction, "
    "brakes, link-side disturbance torques, encoder and arm-tip kinematics. Inputs u (V); outputs motor-side "
    "measurements and monitoring signals. Starts at rest in static equilibrium under gravity.",
    VARIABLES,
    sizeof VARIABLES / sizeof VARIABLES[0],
    VR_COUNT_,
    sizeof(Model),
    0,
    2.0,
    0.00025,
    model_set_defaults,
    model_initialize,
    model_do_step,
    model_update_outputs,
};
