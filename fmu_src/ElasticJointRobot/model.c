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
 * integrated with n_substeps classical RK4 sub-steps per communication step (default 1). Coulomb
 * friction is a stick-slip model with exact stop events (friction_model = 1): a motor at rest
 * stays at rest while the torque on it is at most f_M; a sliding motor whose velocity reaches zero
 * inside a sub-step is stopped at that instant (zero of the cubic Hermite interpolant of its
 * velocity), a held motor whose torque reaches f_M inside a sub-step breaks away at that instant
 * (linear interpolation), and the rest of the sub-step is integrated in the new mode
 * (ej_substep_events). Located so, one sub-step is as accurate as four sub-steps with the stops
 * interpolated linearly and breakaway checked only at sub-step starts (tests/test_fmu_elastic_joint_robot.py).
 * friction_model = 2 is the smooth f_M tanh(omega/omega_c) alternative.
 * The equations themselves live in robot_model/elastic_joint.c (shared with the controller's
 * observer); M_L, c_L + g_L and the tip kinematics come from the generated robot model.
 * Timing stamps (timing_stamps.h): t_meas is the time of the outputs, u_stamp_applied the
 * controller's u_stamp that was held over the last step.
 *
 * The tip accelerometer (docs/tip_monitor.md) is sampled once per communication step, at the state
 * the step ends in: the specific force a - g_vec at acc_mount, in the sensor's frame, with scale
 * error, bias and seeded white noise, through a first-order low-pass, then clipped and quantised.
 * It reads the state and changes nothing of it: every other output is what it was without it.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "fmu_framework.h"
#include "elastic_joint.h"
#include "model_checks.h"
#include "model_parameters.h"
#include "robot_model.h"
#include "tv800_constants_gen.h"
#include "variables.h"

FMU_DECLARE_VARIABLES(ELASTIC_JOINT_ROBOT_VARIABLES);
FMU_VARIABLE_TABLE(ELASTIC_JOINT_ROBOT_VARIABLES, VARIABLES);

/** Number of joints. */
#define NJ EJ_NJ
/** Number of continuous states: th_M, th'_M, th_L, th'_L (6 each). */
#define NX EJ_NX
#define XM EJ_XM /* motor angles th_M (rad) */
#define WM EJ_WM /* motor velocities th'_M (rad/s) */
#define XL EJ_XL /* link angles th_L (rad) */
#define WL EJ_WL /* link velocities th'_L (rad/s) */
/** Largest communication step per fmi2DoStep (s): the documented bound on one call's work, which is
 *  n_substeps (<= 1000) RK4 sub-steps whatever h is. */
#define PLANT_MAX_STEP 1.0
/** Names of the four state blocks of x, for messages. */
static const char *const STATE_NAME[4] = {"theta_M", "omega_M", "theta_L", "omega_L"};

/** Internal state of the plant (after the variables in model memory; plain data, no pointers). */
typedef struct ModelState {
    EJParams p; /**< model parameters, gathered from the variables at initialisation */
    EJState st; /**< continuous state and friction modes */
    FMUGrid grid; /**< communication grid t0 + n h: a step integrates whole grid steps (fmu_grid_step) */
    double u_stamp_applied; /**< the u_stamp input held over the last step (s; TV800_NO_STAMP before the first) */
    double acc_lp[3]; /**< accelerometer low-pass state: filtered specific force before the ADC (m/s^2, sensor frame) */
    double acc_p[3];  /**< accelerometer origin at the last sample (m, floor frame): the output p_acc */
    double acc_R6s[9]; /**< accelerometer orientation in frame 6 (sensor -> frame 6, row-major), from acc_rpy */
} ModelState;

/** The model memory: variables at offset 0 (as the framework requires), then the state. */
typedef struct Model {
    ModelVariables v; /**< the FMI variables */
    ModelState s;     /**< internal state */
} Model;

/* ---------------------------------------------------------------- defaults */

/** Sets every variable to its default: the nominal TV800 at the PTP start posture. */
static void model_set_defaults(void *mem)
{
    Model *m = (Model *)mem;
    const TV800JointVars j = TV800_JOINT_VARS(&m->v);
    static const double qA[NJ] = TV800_Q_A_INIT; /* the PTP start posture q_A (rad) */
    int i;
    tv800_set_nominal(&MODEL_INFO, m, VR_ZZR1, &j);
    for (i = 0; i < NJ; i++) m->v.q0[i] = qA[i];
    m->v.tcp[0] = 0.0;
    m->v.tcp[1] = 0.0;
    m->v.tcp[2] = TV800_TCP_Z;
    m->v.gravity = TV800_GRAVITY;
    m->v.n_substeps = 1; /* enough with the located friction events (see the top) */
    m->v.friction_model = 1;
    m->v.omega_c = 0.0075; /* converged to 1 % (tests/test_fmu_elastic_joint_robot.py); needs n_substeps >= 32 */
    m->v.encoder_counts = 0;
    m->v.omega_M_max = 1.0e4;
    m->v.omega_L_max = 100.0;
    m->v.check_workspace = 1;
    m->v.u_stamp = TV800_NO_STAMP;
    m->s.u_stamp_applied = TV800_NO_STAMP;
    /* Accelerometer: Analog Devices ADXL355 in its +-8 g range (the moves reach 2.4 g of specific
     * force), 4 kHz output data rate; typical figures of its data sheet (docs/tip_monitor.md): noise
     * density 22.5 ug/sqrt(Hz), zero-g offset 25 mg, 20-bit ADC of 15.6 ug/LSB over +-8.192 g,
     * digital low-pass at ODR/4 = 1 kHz; scale error 0.1 % (+-0.01 %/degC over 10 degC after
     * calibration). 1 g = 9.80665 m/s^2. */
    m->v.acc_mount[0] = 0.0;
    m->v.acc_mount[1] = 0.0;
    m->v.acc_mount[2] = TV800_ACC_MOUNT_Z; /* payload centre */
    for (i = 0; i < 3; i++) m->v.acc_rpy[i] = 0.0;
    m->v.acc_noise_psd = (22.5e-6 * 9.80665) * (22.5e-6 * 9.80665);
    m->v.acc_bias[0] = 25e-3 * 9.80665;
    m->v.acc_bias[1] = -25e-3 * 9.80665;
    m->v.acc_bias[2] = 25e-3 * 9.80665;
    for (i = 0; i < 3; i++) m->v.acc_scale_error[i] = 1e-3;
    m->v.acc_bandwidth = TV800_ACC_BANDWIDTH;
    m->v.acc_range = 8.192 * 9.80665;
    m->v.acc_lsb = 15.6e-6 * 9.80665;
    m->v.acc_seed = 1;
}

/** Gathers the model parameters from the variables (fixed after initialisation). */
static void gather_parameters(Model *m)
{
    EJParams *p = &m->s.p;
    const TV800JointVars j = TV800_JOINT_VARS(&m->v);
    tv800_gather(&MODEL_INFO, m, VR_ZZR1, &j, p);
    p->gravity = m->v.gravity;
    p->friction_model = m->v.friction_model;
    p->omega_c = m->v.omega_c;
}

/** The current inputs as the model's input struct. */
static void gather_inputs(const Model *m, EJInput *in)
{
    memcpy(in->u, m->v.u, sizeof in->u);
    memcpy(in->brake, m->v.brake, sizeof in->brake);
    memcpy(in->tau_dist, m->v.tau_dist, sizeof in->tau_dist);
}

/* ---------------------------------------------------------------- the tip accelerometer */

/** The splitmix64 finaliser, a bijective mix of 64 bits: the hash of the counter-based generator. */
static uint64_t acc_mix(uint64_t z)
{
    z += 0x9E3779B97F4A7C15u;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9u;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBu;
    return z ^ (z >> 31);
}

/** Uniform number in (0, 1) from 53 bits of a hash. */
static double acc_uniform(uint64_t h) { return ((double)(h >> 11) + 0.5) * (1.0 / 9007199254740992.0); }

/**
 * Standard normal number j (0, 1, 2) of sample n of `seed`: a pure function of (seed, n, j), no
 * generator state, so every run, every master and every restored FMU state see the same noise.
 * Box-Muller on two uniforms hashed from (seed, n, pair of j).
 */
static double acc_normal(int seed, long long n, int j)
{
    const uint64_t key = acc_mix(acc_mix((uint64_t)(unsigned)seed) + (uint64_t)n);
    const uint64_t pair = (uint64_t)(j / 2);
    const double r = sqrt(-2.0 * log(acc_uniform(acc_mix(key + 2u * pair))));
    const double phi = 2.0 * PI * acc_uniform(acc_mix(key + 2u * pair + 1u));
    return (j % 2 == 0) ? r * cos(phi) : r * sin(phi);
}

/**
 * True specific force at the accelerometer in its own frame (m/s^2) at link angles q (rad), rates
 * qd (rad/s) and accelerations qdd (rad/s^2): f = R^T (a - g_vec), a the floor-frame acceleration
 * of acc_mount, g_vec = (0, 0, -gravity), R = R_06 R_6s the sensor -> floor rotation; the position
 * of acc_mount (m, floor frame) into p.
 */
static void acc_specific_force(const Model *m, const double *q, const double *qd, const double *qdd, double f[3],
                               double p[3])
{
    double a[3], R6[9], R[9];
    int i, j;
    rm_tip_frame(q, qd, qdd, m->v.acc_mount, p, a, R6);
    a[2] += m->v.gravity;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++)
            R[3 * i + j] = R6[3 * i] * m->s.acc_R6s[j] + R6[3 * i + 1] * m->s.acc_R6s[3 + j] + R6[3 * i + 2] * m->s.acc_R6s[6 + j];
    for (i = 0; i < 3; i++) f[i] = R[i] * a[0] + R[3 + i] * a[1] + R[6 + i] * a[2];
}

/**
 * One accelerometer sample at the current state, grid index n, dt (s) after the previous sample:
 * y = (1 + acc_scale_error) f + acc_bias + noise (white, PSD acc_noise_psd: variance
 * acc_noise_psd / (2 dt) per sample), into the first-order low-pass of corner acc_bandwidth
 * (exact for a held input: alpha = 1 - exp(-2 pi f dt)). dt = 0 (initialisation) starts the
 * low-pass at rest on the noise-free y. The link acceleration goes through the model's cache, so
 * the outputs computed next at this state use the same one.
 */
static fmi2Status acc_sample(FMUInstance *inst, Model *m, const EJInput *in, double dt, long long n)
{
    const double *x = m->s.st.x;
    const double sigma = dt > 0 ? sqrt(m->v.acc_noise_psd / (2.0 * dt)) : 0.0;
    const double alpha = 1.0 - exp(-2.0 * PI * m->v.acc_bandwidth * dt);
    double dx[NX], s[NJ], f[3];
    int lock[NJ], stuck[NJ], i, r;
    memcpy(stuck, m->s.st.stuck, sizeof stuck);
    ej_friction_modes(&m->s.p, in, x, stuck, lock, s);
    r = ej_rhs_cached(&m->s.p, in, x, lock, s, dx, &m->s.st.link);
    if (r != 0) return tv800_substep_failed(inst, r, m->s.p.pi, x + XL, "accelerometer", inst->time);
    acc_specific_force(m, x + XL, x + WL, dx + WL, f, m->s.acc_p);
    for (i = 0; i < 3; i++) {
        double y = (1.0 + m->v.acc_scale_error[i]) * f[i] + m->v.acc_bias[i];
        if (sigma > 0) y += sigma * acc_normal(m->v.acc_seed, n, i);
        m->s.acc_lp[i] = dt > 0 ? m->s.acc_lp[i] + alpha * (y - m->s.acc_lp[i]) : y;
    }
    return fmi2OK;
}

/** The ADC: the low-pass state clipped to +-acc_range and rounded to the quantum acc_lsb. */
static double acc_adc(const Model *m, double y)
{
    const double r = m->v.acc_range;
    y = y > r ? r : (y < -r ? -r : y);
    if (m->v.acc_lsb > 0) y = m->v.acc_lsb * floor(y / m->v.acc_lsb + 0.5);
    return y;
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
        if (m->v.q0[i] < RM_JOINT_LIMITS[i][0] || m->v.q0[i] > RM_JOINT_LIMITS[i][1])
            return fmu_error(inst, "q0[%d] = %g deg is outside the joint limits [%g, %g] deg", i + 1,
                             m->v.q0[i] * 180 / PI, RM_JOINT_LIMITS[i][0] * 180 / PI, RM_JOINT_LIMITS[i][1] * 180 / PI);
    }
    if (!(m->v.omega_M_max > 0) || !(m->v.omega_L_max > 0))
        return fmu_error(inst, "omega_M_max and omega_L_max must be > 0");
    return fmi2OK;
}

/** Static equilibrium of the sagged links (SPEC 3.3), into the link part of the state. */
static fmi2Status static_equilibrium(FMUInstance *inst, Model *m)
{
    double r;
    int it = ej_static_equilibrium(&m->s.p, m->v.q0, m->s.st.x + XL, &r);
    if (!(r < 1e-9)) return fmu_error(inst, "static equilibrium not found (residual %g N m)", r);
    fmu_log(inst, FMU_LOG_EVENTS, "static equilibrium after %d Newton iterations, residual %.3g N m, sag of joint 2 %.4g mrad",
            it, r, (m->v.q0[1] - m->s.st.x[XL + 1]) * 1e3);
    return fmi2OK;
}

/** fmi2ExitInitializationMode: checks the parameters, sets the sagged rest state (SPEC 3.3). */
static fmi2Status model_initialize(FMUInstance *inst, void *mem, double t0)
{
    Model *m = (Model *)mem;
    int i;
    fmu_grid_init(&m->s.grid, t0, 0.0); /* the grid step is the master's first communication step */
    if (check_parameters(inst, m) != fmi2OK) return fmi2Error;
    gather_parameters(m);
    memset(&m->s.st, 0, sizeof m->s.st);
    m->s.u_stamp_applied = TV800_NO_STAMP;
    if (m->v.check_workspace && tv800_check_workspace(inst, m->s.p.pi) != fmi2OK) return fmi2Error;
    if (static_equilibrium(inst, m) != fmi2OK) return fmi2Error;
    if (tv800_check_pd(inst, m->s.p.pi, m->s.st.x + XL, "initialisation") != fmi2OK) return fmi2Error;
    for (i = 0; i < NJ; i++) {
        m->s.st.x[XM + i] = m->v.q0[i] / m->v.n_G[i];
        m->s.st.stuck[i] = 1; /* motors at rest */
    }
    rm_rpy_matrix(m->v.acc_rpy, m->s.acc_R6s);
    {
        EJInput in;
        gather_inputs(m, &in);
        return acc_sample(inst, m, &in, 0.0, 0);
    }
}

/* ---------------------------------------------------------------- stepping and outputs */

/** Checks the state after a sub-step: finite and within the speed bounds, else an error. */
static fmi2Status check_state(FMUInstance *inst, const Model *m, double t)
{
    int i;
    const double *x = m->s.st.x;
    for (i = 0; i < NX; i++)
        if (!isfinite(x[i]))
            return fmu_error(inst, "t = %.6f s: the state diverged: %s[%d] = %g is not finite", t, STATE_NAME[i / NJ],
                             i % NJ + 1, x[i]);
    for (i = 0; i < NJ; i++) {
        if (fabs(x[WM + i]) > m->v.omega_M_max)
            return fmu_error(inst, "t = %.6f s: the state diverged: |omega_M[%d]| = %g > omega_M_max = %g rad/s", t, i + 1,
                             fabs(x[WM + i]), m->v.omega_M_max);
        if (fabs(x[WL + i]) > m->v.omega_L_max)
            return fmu_error(inst, "t = %.6f s: the state diverged: |omega_L[%d]| = %g > omega_L_max = %g rad/s", t, i + 1,
                             fabs(x[WL + i]), m->v.omega_L_max);
    }
    return fmi2OK;
}

/**
 * fmi2DoStep: integrates [t, t + h] with n_substeps sub-steps, inputs held constant. t and h are
 * snapped to the communication grid: the step integrated is k grid steps, computed from the grid,
 * so the ns clock's steps t_{k+1} - t_k (which differ from h in the last bits) integrate the same.
 */
static fmi2Status model_do_step(FMUInstance *inst, void *mem, double t, double h)
{
    Model *m = (Model *)mem;
    const int n = m->v.n_substeps;
    double dt, t_start;
    long long steps;
    EJInput in;
    int k;
    if (fmu_grid_step(inst, &m->s.grid, t, h, "the communication grid step", &steps) != fmi2OK) return fmi2Error;
    dt = fmu_grid_span(&m->s.grid, steps) / n;
    t_start = fmu_grid_time(&m->s.grid, m->s.grid.n);
    gather_inputs(m, &in);
    for (k = 0; k < n; k++) {
        double tk = t_start + k * dt;
        int r = ej_substep_events(&m->s.p, &in, &m->s.st, dt, 1);
        if (r != 0) return tv800_substep_failed(inst, r, m->s.p.pi, m->s.st.x + XL, "fmi2DoStep", tk);
        if (check_state(inst, m, tk + dt) != fmi2OK) return fmi2Error;
    }
    m->s.u_stamp_applied = m->v.u_stamp; /* the command's stamp over [t, t + h] (timing_stamps.h) */
    m->s.grid.n += steps;
    return acc_sample(inst, m, &in, fmu_grid_span(&m->s.grid, steps), m->s.grid.n);
}

/**
 * Checks a restored state (ModelInfo.validate_state; the framework has checked every variable
 * against its table row). Before initialisation nothing internal is used yet (fmi2ExitInitialization-
 * Mode computes it), and in the Error state nothing is computed: there only the table checks apply.
 * Initialised: the parameters pass the initialisation checks (and the workspace check if
 * check_workspace), the gathered model parameters are those of the variables, the state is finite
 * and within the speed bounds, the friction modes are 0 or 1, and M_L is positive definite at it.
 */
static fmi2Status model_validate_state(FMUInstance *inst, const void *mem, int phase)
{
    const Model *m = (const Model *)mem;
    Model g;
    int i;
    if (phase != FMU_STEP_COMPLETE && phase != FMU_TERMINATED) return fmi2OK;
    if (check_parameters(inst, m) != fmi2OK) return fmi2Error;
    g = *m;
    gather_parameters(&g);
    if (memcmp(&g.s.p, &m->s.p, sizeof g.s.p) != 0)
        return fmu_error(inst, "restored state: the model parameters in use differ from the parameter variables");
    for (i = 0; i < NX; i++)
        if (!isfinite(m->s.st.x[i]))
            return fmu_error(inst, "restored state: %s[%d] = %g is not finite", STATE_NAME[i / NJ], i % NJ + 1, m->s.st.x[i]);
    for (i = 0; i < NJ; i++) {
        if (fabs(m->s.st.x[WM + i]) > m->v.omega_M_max || fabs(m->s.st.x[WL + i]) > m->v.omega_L_max)
            return fmu_error(inst, "restored state: omega_M[%d] = %g or omega_L[%d] = %g rad/s beyond omega_M_max / omega_L_max",
                             i + 1, m->s.st.x[WM + i], i + 1, m->s.st.x[WL + i]);
        if (m->s.st.stuck[i] != 0 && m->s.st.stuck[i] != 1)
            return fmu_error(inst, "restored state: friction mode of motor %d = %d, must be 0 or 1", i + 1, m->s.st.stuck[i]);
    }
    if (m->s.st.n_events < 0) return fmu_error(inst, "restored state: friction event count %lld < 0", m->s.st.n_events);
    if (fmu_grid_check(inst, &m->s.grid, 0.0) != fmi2OK) return fmi2Error;
    if (!(m->s.u_stamp_applied >= TV800_NO_STAMP && m->s.u_stamp_applied <= TV800_STAMP_MAX))
        return fmu_error(inst, "restored state: u_stamp_applied = %g s is outside [%g, %g] s", m->s.u_stamp_applied,
                         TV800_NO_STAMP, TV800_STAMP_MAX);
    for (i = 0; i < 3; i++)
        if (!isfinite(m->s.acc_lp[i]))
            return fmu_error(inst, "restored state: accelerometer low-pass state %d = %g is not finite", i + 1, m->s.acc_lp[i]);
    {
        double R6s[9], p[3];
        rm_rpy_matrix(m->v.acc_rpy, R6s);
        if (memcmp(R6s, m->s.acc_R6s, sizeof R6s) != 0)
            return fmu_error(inst, "restored state: the accelerometer orientation in use differs from acc_rpy");
        rm_tip_position(m->s.st.x + XL, m->v.acc_mount, p);
        for (i = 0; i < 3; i++)
            if (!(fabs(m->s.acc_p[i] - p[i]) <= 1e-9))
                return fmu_error(inst, "restored state: the accelerometer position %d = %g m is not that of the state (%g m)",
                                 i + 1, m->s.acc_p[i], p[i]);
    }
    if (m->s.st.link.valid != 0) { /* the link-acceleration cache must be what the model computes there */
        const EJLinkCache *c = &m->s.st.link;
        EJInput in0;
        double dx[NX], s0[NJ] = {0};
        int lock[NJ] = {0};
        memset(&in0, 0, sizeof in0);
        memcpy(in0.tau_dist, c->tau_dist, sizeof in0.tau_dist);
        if (c->valid != 1 || ej_rhs(&m->s.p, &in0, c->x, lock, s0, dx) != 0 || memcmp(dx + WL, c->acc, sizeof c->acc) != 0)
            return fmu_error(inst, "restored state: the link-acceleration cache does not match the model at its state");
    }
    if (m->v.check_workspace && tv800_check_workspace(inst, m->s.p.pi) != fmi2OK) return fmi2Error;
    return tv800_check_pd(inst, m->s.p.pi, m->s.st.x + XL, "restored state");
}

/** Computes the outputs from the state and the current inputs. */
static fmi2Status model_update_outputs(FMUInstance *inst, void *mem)
{
    Model *m = (Model *)mem;
    const double *x = m->s.st.x;
    double dx[NX], tauG[NJ], s[NJ], qm[NJ];
    int lock[NJ], stuck[NJ], i;
    EJInput in;
    gather_inputs(m, &in);
    memcpy(stuck, m->s.st.stuck, sizeof stuck);
    ej_friction_modes(&m->s.p, &in, x, stuck, lock, s);
    {
        const int r = ej_rhs_cached(&m->s.p, &in, x, lock, s, dx, &m->s.st.link);
        if (r != 0) return tv800_substep_failed(inst, r, m->s.p.pi, x + XL, "outputs", inst->time);
    }
    ej_gear_torque(&m->s.p, x, tauG);
    for (i = 0; i < NJ; i++) {
        double th = x[XM + i];
        if (m->v.encoder_counts > 0) {
            double res = 2.0 * PI / m->v.encoder_counts;
            th = res * floor(th / res);
        }
        m->v.theta_M[i] = th;
        m->v.omega_M[i] = lock[i] ? 0.0 : x[WM + i];
        m->v.theta_L[i] = x[XL + i];
        m->v.omega_L[i] = x[WL + i];
        m->v.torsion[i] = m->v.n_G[i] * x[XM + i] - x[XL + i];
        m->v.tau_G[i] = tauG[i];
        m->v.motor_stuck[i] = lock[i];
        qm[i] = m->v.n_G[i] * x[XM + i];
    }
    rm_tip(x + XL, x + WL, dx + WL, m->v.tcp, m->v.p_tip, m->v.v_tip, m->v.a_tip);
    rm_tip_position(qm, m->v.tcp, m->v.p_motor_tip);
    m->v.t_meas = fmu_grid_time(&m->s.grid, m->s.grid.n);
    m->v.u_stamp_applied = m->s.u_stamp_applied;
    for (i = 0; i < 3; i++) {
        m->v.acc[i] = acc_adc(m, m->s.acc_lp[i]);
        m->v.p_acc[i] = m->s.acc_p[i];
    }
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
    2.1, /* DefaultExperiment stopTime (s): the PTP.ssd experiment, t_start + 2 (T_move + T_dwell) */
    TV800_TS, /* DefaultExperiment stepSize (s): the control period */
    model_set_defaults,
    model_initialize,
    model_do_step,
    model_update_outputs,
    PLANT_MAX_STEP,
    model_validate_state,
};
