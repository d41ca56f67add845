/*
 * model.c — MotionController: the TV800 motion controller of Oaki's paper (SPEC section 4).
 *
 * Every control interval Ts, from the link-side references and the measured motor angles:
 *
 *   th'_M   backward difference of theta_M (0 at the first sample), or the omega_M input
 *   FF-I-P velocity servo with outer P position loop                                     (6)
 *     v_MR = k_PP (th_MR - th_M),  th_MR = q_ref / n_G  (or with static deflection compensation)
 *     u_servo = k_PV [k_FV v_MR + (1/t_IV) int (v_MR - th'_M) dt - th'_M]
 *   nonlinear observer: the elastic-joint model (1)-(2) driven by                        (8)-(10)
 *     tau = K_PV [(th'_M - th^'_M) + t_IV^-1 int (th'_M - th^'_M) dt] + u
 *   torsion-angular-velocity feedback                                                    (11)
 *     tau_TVFB = -k_TV (om^_L / n_G - om^_M)
 *   feedforward                                                                          (12)
 *     tau_FF1 = K_PV [th'_MR + t_IV^-1 int th'_MR dt]
 *     tau_FF2 = E^-1 {N_G [M(q_ref) q''_ref + c_L + g_L + D q'_ref] + f_M sgn(th'_MR)}      (3)-(5)
 *   u = u_servo + tau_TVFB + tau_FF1 + tau_FF2, then u_5 <- LPF(u_5), then saturation.
 *
 * Elastic-joint feedforward (ff_model = 1; elastic_reference below): along q_ref the
 * link torque tau_G = M_L q'' + c_L + g_L + D_L q' and its derivatives tau_G', tau_G'' (generated
 * by forward-mode AD, rnea_derivatives.h); the gear deflection delta = n_G th_M - th_L from
 * D_G delta' + K_G delta = tau_G by its particular solution (exact for a start at rest in
 * equilibrium), truncated after tau_G''' (a backward difference); th_MR = (q_ref + delta) / n_G; the motor
 * torque of (1) for th_MR as the command. The servo, tau_FF1 and TVFB then act on the deviations
 * from this motion only. Timing: the command is evaluated at the middle of the interval over which
 * it is held (the zero-order hold), the servo reference at the measurement instant t, both by
 * Taylor series of the reference. Where the references were computed for, when the measurement
 * was taken and when the plant applies the command, the controller finds from the timing stamps
 * (timing_stamps.h, sample_timing; else the parameters ref_lead and u_delay), so its result does
 * not depend on the master's ordering. From a rest the servo would not hold (links sagged, motors
 * in their friction band) the soft start and the windup release make the first move as exact as
 * the others (soft_start_add; the servo in sample).
 *
 * Timing: the command computed from the inputs sampled at t is the output held over [t, t+Ts).
 * fmi2DoStep(t, h) with h = k Ts runs k samples with the inputs held; afterwards the outputs are
 * those of the last sample. The samples lie on the grid t0 + n Ts, to which each communication
 * point is snapped (fmu_grid_step), so the master's way of counting time does not matter. Before
 * the first sample the outputs are a preview of it (computed on a copy of the state, which is
 * left untouched), so the master can read u before the first step; fmi2DoStep(t0, Ts) with the
 * same inputs then reproduces it exactly.
 *
 * Steady start (SPEC 4.5): the initial state is taken from the inputs at initialisation
 * (theta_M, q_ref); if theta_M has changed when the first sample is computed (a master that does
 * not propagate initial values in initialization mode), it is taken again from the current inputs.
 * The observer starts at rest in the sagged static equilibrium of its own model
 * with its gear input side at n_G theta_M; the velocity integrator starts so that the first
 * command equals the torque that holds the controller model's sagged links, n_G K_G (n_G th_M -
 * th_L) / e, exactly (the part the feedforward's gravity term does not already supply); the
 * observer's integrator starts so that its motors are in exact torque balance too.
 *
 * The observer uses the elastic-joint model written once in robot_model/elastic_joint.c (the
 * plant's equations): RK4 sub-steps with stick-slip Coulomb friction stop events.
 */
#include <math.h>
#include <string.h>

#include "elastic_joint.h"
#include "model_checks.h"
#include "model_parameters.h"
#include "fmu_framework.h"
#include "rnea_derivatives.h"
#include "linalg.h"
#include "profiles.h"
#include "robot_model.h"
#include "tv800_constants_gen.h"
#include "variables.h"

FMU_DECLARE_VARIABLES(MOTION_CONTROLLER_VARIABLES);
FMU_VARIABLE_TABLE(MOTION_CONTROLLER_VARIABLES, VARIABLES);

/** Number of joints. */
#define NJ EJ_NJ
#define XM EJ_XM /* offset of the motor angles in the observer state (rad) */
#define WM EJ_WM /* offset of the motor velocities (rad/s) */
#define XL EJ_XL /* offset of the link angles (rad) */
#define WL EJ_WL /* offset of the link velocities (rad/s) */
/** Index of joint 5, whose command is low-pass filtered (0-based). */
#define J5 4
/** Largest communication step per fmi2DoStep (s; 4000 samples at the paper's Ts = 0.25 ms). */
#define MC_MAX_STEP 1.0
/** Most control samples one fmi2DoStep runs (h / Ts), whatever Ts is. */
#define MC_MAX_SAMPLES_PER_STEP 10000
/** Most observer RK4 sub-steps one fmi2DoStep runs (samples x observer_substeps): the bound on its work. */
#define MC_MAX_SUBSTEPS_PER_STEP 40000
/** Largest lead of the references, delay of the command and offset of the measurement the stamps may
 *  give (control intervals): a stamp beyond it is ignored, never used to extrapolate far. */
#define MC_MAX_TIMING 16
/** Largest distance of a stamp from the control grid (control intervals): farther is off the grid. */
#define MC_STAMP_TOL 1e-3
/** Soft-start link offsets at or below this (rad; 10 urad, about 10 um at the tool) are left to the servo, as are
 *  a few encoder counts of a quantised measurement (a 17-bit encoder: 0.4 urad at the link): no soft start. */
#define MC_SOFT_MIN 1e-5
/** The three stamp inputs, in the order of CtrlState.stamp_prev and the Timing checks. */
enum { ST_REF = 0, ST_MEAS = 1, ST_APPLIED = 2, ST_N = 3 };

/** Internal state of the controller (after the variables in model memory; plain data, no pointers). */
typedef struct CtrlState {
    EJParams pm;              /**< controller model with gravity: feedforward, deflection, hold torque */
    EJParams po;              /**< observer model (gravity per observer_gravity, friction per observer_friction) */
    EJState obs;              /**< observer state th^_M (rad), om^_M (rad/s), th^_L (rad), om^_L (rad/s) at the next sample */
    double I_v[NJ];           /**< servo integral int (v_MR - th'_M) dt (rad), eq. 6 */
    double I_obs[NJ];         /**< observer integral int (th'_M - om^_M) dt (rad), eq. 10 */
    double I_ff[NJ];          /**< feedforward integral int th'_MR dt since t0 (rad, trapezoidal), eq. 12 */
    double omega_MR_prev[NJ]; /**< motor velocity reference th'_MR at the previous sample (rad/s) */
    double theta_M_prev[NJ];  /**< measured motor angle at the previous sample (rad) */
    double theta_M_init[NJ];  /**< measured motor angle at initialisation: the steady start's (rad) */
    double lpf_u5;            /**< joint-5 command filter output at the previous sample (V) */
    double lpf_obs5;          /**< joint-5 filter of the observer's PI correction, previous output (V) */
    double lpf_a;             /**< discrete filter pole a = exp(-2 pi lpf5_fc Ts) (1; 0: no filter) */
    double thMR_prev[NJ];     /**< elastic FF: motor angle reference th_MR at the previous sample (rad) */
    double thMR0[NJ];         /**< elastic FF: th_MR at the first sample, the origin of int th'_MR dt (rad) */
    double q4_prev[NJ];       /**< elastic FF: the snap input qdddd_ref of the previous sample (rad/s^4) */
    double tau2_prev[NJ];     /**< elastic FF: tau_G'' of the previous sample's command (N m/s^2) */
    double ff5_prev;          /**< elastic FF: joint-5 model command tau_FF2 of the previous sample, the
                                   state of the filter's exact inverse (V) */
    double u_hist[MC_MAX_TIMING][NJ]; /**< the commands u of the previous samples, u_hist[0] the last (V): the
                                           observer's input when the command acts whole samples late */
    double stamp_prev[ST_N];  /**< t_ref, t_meas, u_stamp_applied at the previous sample (s; TV800_NO_STAMP: none) */
    int stamp_log;            /**< bit k: stamp k's fall-back was logged; bit ST_N + k: stamp k was ignored (logged) */
    double soft_d0[NJ];       /**< soft start: link offset th_L(t0) - q_ref(t0) of the rest at initialisation (rad) */
    double w_prev[NJ];        /**< measured motor velocity th'_M of the previous sample (rad/s) */
    double I_v_rest[NJ];      /**< elastic FF: the servo integral I_v when the motor last came to rest (rad) */
    long long n_samples;      /**< samples computed since initialisation */
    FMUGrid grid;             /**< sampling grid t0 + n Ts: the communication points snapped to it (fmu_grid_step) */
} CtrlState;

/** The model memory: variables at offset 0 (as the framework requires), then the state. */
typedef struct Model {
    ModelVariables v; /**< the FMI variables */
    CtrlState s;      /**< internal state */
} Model;

/* ---------------------------------------------------------------- defaults */

/** Sets every variable to its default: Table 2 gains, nominal model, at rest at the PTP start q_A. */
static void model_set_defaults(void *mem)
{
    Model *m = (Model *)mem;
    const TV800JointVars j = TV800_JOINT_VARS(&m->v);
    static const double qA[NJ] = TV800_Q_A_INIT;   /* the PTP start posture q_A (rad) */
    static const double kPP[NJ] = TV800_K_PP_INIT; /* Table 2 (1/s) */
    static const double kFV[NJ] = TV800_K_FV_INIT; /* Table 2 (1) */
    static const double tIV[NJ] = TV800_T_IV_INIT; /* Table 2 (s) */
    static const double kPV[NJ] = TV800_K_PV_INIT; /* Table 2 (V s/rad) */
    static const double kTV[NJ] = TV800_K_TV_INIT; /* Table 2 (V s/rad) */
    int i;
    tv800_set_nominal(&MODEL_INFO, m, VR_ZZR1, &j);
    for (i = 0; i < NJ; i++) { /* inputs: the PTP start posture q_A = [0, 90, 0, 0, 0, 0] deg at rest */
        m->v.q_ref[i] = qA[i];
        m->v.qd_ref[i] = m->v.qdd_ref[i] = m->v.qddd_ref[i] = m->v.qdddd_ref[i] = 0.0;
        m->v.theta_M[i] = m->v.q_ref[i] / m->v.n_G[i];
        m->v.omega_M[i] = 0.0;
    }
    m->v.Ts = TV800_TS;
    for (i = 0; i < NJ; i++) {
        m->v.k_PP[i] = kPP[i];
        m->v.k_FV[i] = kFV[i];
        m->v.t_IV[i] = tIV[i];
        m->v.k_PV[i] = kPV[i];
        m->v.k_TV[i] = kTV[i];
        m->v.u_max[i] = 1.0e6;
    }
    m->v.enable_TVFB = 1;
    m->v.enable_FF = 1;
    m->v.enable_FF1 = 1;
    m->v.enable_FF2 = 1;
    m->v.lpf5_fc = TV800_LPF5_FC;
    m->v.lpf5_in_observer = 1;
    m->v.deflection_compensation = 0;
    m->v.use_omega_M = 0;
    m->v.observer_gravity = 1;
    m->v.observer_substeps = 1;
    m->v.observer_friction = 1;
    m->v.observer_omega_c = 0.03;
    m->v.omega_M_max = 1.0e4;
    m->v.omega_L_max = 100.0;
    m->v.check_workspace = 1;
    m->v.gravity = TV800_GRAVITY;
    m->v.ff_model = 0;
    m->v.ref_lead = 1.0;
    m->v.u_delay = 0.0;
    m->v.t_ref = m->v.t_meas = m->v.u_stamp_applied = TV800_NO_STAMP; /* not connected */
    m->v.release_windup = 1;
    m->v.soft_start = 0.08; /* within the PTP and CP experiments' initial hold of 0.1 s */
}

/* ---------------------------------------------------------------- parameters */

/** Gathers the controller model (pm) and the observer model (po) from the variables. */
static void gather_parameters(Model *m)
{
    EJParams *p = &m->s.pm;
    const TV800JointVars j = TV800_JOINT_VARS(&m->v);
    int i;
    tv800_gather(&MODEL_INFO, m, VR_ZZR1, &j, p);
    p->gravity = m->v.gravity;
    p->friction_model = 1;
    p->omega_c = m->v.observer_omega_c;
    m->s.po = *p; /* the observer: same model, with its own gravity and friction options */
    if (!m->v.observer_gravity) m->s.po.gravity = 0.0;
    if (m->v.observer_friction == 0)
        for (i = 0; i < NJ; i++) m->s.po.f_M[i] = 0.0;
    m->s.po.friction_model = m->v.observer_friction == 2 ? 2 : 1;
}

/** Checks that the parameters are physical; names the first offending variable. */
static fmi2Status check_parameters(FMUInstance *inst, const Model *m)
{
    const ModelVariables *v = &m->v;
    int i;
    if (!(v->Ts > 0)) return fmu_error(inst, "Ts = %g: the control interval must be > 0 s", v->Ts);
    for (i = 0; i < NJ; i++) {
        if (!(v->t_IV[i] > 0))
            return fmu_error(inst, "t_IV[%d] = %g: the integral time constant must be > 0 s", i + 1, v->t_IV[i]);
        if (!(v->k_PV[i] >= 0))
            return fmu_error(inst, "k_PV[%d] = %g: the velocity gain must be >= 0 V s/rad", i + 1, v->k_PV[i]);
        if (!(v->k_PP[i] >= 0)) return fmu_error(inst, "k_PP[%d] = %g: the position gain must be >= 0 1/s", i + 1, v->k_PP[i]);
        if (!(v->k_FV[i] >= 0)) return fmu_error(inst, "k_FV[%d] = %g: must be >= 0", i + 1, v->k_FV[i]);
        if (!(v->u_max[i] > 0)) return fmu_error(inst, "u_max[%d] = %g: the saturation must be > 0 V", i + 1, v->u_max[i]);
        if (!(v->m_M[i] > 0)) return fmu_error(inst, "m_M[%d] = %g: motor inertia must be > 0", i + 1, v->m_M[i]);
        if (!(v->k_G[i] > 0)) return fmu_error(inst, "k_G[%d] = %g: gear stiffness must be > 0", i + 1, v->k_G[i]);
        if (!(v->n_G[i] > 0)) return fmu_error(inst, "n_G[%d] = %g: gear ratio must be in (0, 1]", i + 1, v->n_G[i]);
        if (!(v->e[i] > 0)) return fmu_error(inst, "e[%d] = %g: torque coefficient must be > 0", i + 1, v->e[i]);
    }
    if (!(v->lpf5_fc >= 0)) return fmu_error(inst, "lpf5_fc = %g: the cut-off must be >= 0 Hz (0: off)", v->lpf5_fc);
    if (!(v->omega_M_max > 0) || !(v->omega_L_max > 0))
        return fmu_error(inst, "omega_M_max and omega_L_max must be > 0");
    if (v->ff_model != 0 && v->ff_model != 1) return fmu_error(inst, "ff_model = %d: must be 0 (rigid) or 1 (elastic)", v->ff_model);
    if (!isfinite(v->ref_lead)) return fmu_error(inst, "ref_lead = %g: must be finite (control intervals)", v->ref_lead);
    if (!(v->u_delay >= 0) || !isfinite(v->u_delay))
        return fmu_error(inst, "u_delay = %g: must be finite and >= 0 (control intervals)", v->u_delay);
    if (v->ff_model == 1)
        for (i = 0; i < NJ; i++)
            if (!(v->d_G[i] >= 0) || !isfinite(v->d_G[i]))
                return fmu_error(inst, "d_G[%d] = %g: the gear damping must be finite and >= 0 for the elastic "
                                       "feedforward", i + 1, v->d_G[i]);
    return fmi2OK;
}


/* ---------------------------------------------------------------- one control sample */

/** Sign function with sgn(0) = 0. */
static double sgn(double x) { return x > 0 ? 1.0 : (x < 0 ? -1.0 : 0.0); }

/** Motor-angle reference th_MR (rad) and its rate th'_MR (rad/s) from the link references q[0], q[1] (read only). */
static void motor_reference(const Model *m, double q[5][NJ], double thMR[NJ], double wMR[NJ])
{
    const ModelVariables *v = &m->v;
    const EJParams *p = &m->s.pm;
    double thLR[NJ], wLR[NJ];
    int i, j;
    memcpy(thLR, q[0], sizeof thLR);
    memcpy(wLR, q[1], sizeof wLR);
    if (v->deflection_compensation) {
        /* SPEC 4.6: th_MR = N_G^-1 (q_ref + K_G^-1 g_L(q_ref)), differentiated along q'_ref */
        double gL[NJ], J[NJ * NJ];
        rm_gravity(q[0], p->pi, p->gravity, gL);
        rm_gravity_jacobian(q[0], p->pi, p->gravity, J);
        for (i = 0; i < NJ; i++) {
            double dg = 0.0;
            for (j = 0; j < NJ; j++) dg += J[i * NJ + j] * q[1][j];
            thLR[i] += gL[i] / p->k_G[i];
            wLR[i] += dg / p->k_G[i];
        }
    }
    for (i = 0; i < NJ; i++) { /* th_MR = N_G^-1 th_LR */
        thMR[i] = thLR[i] / p->n_G[i];
        wMR[i] = wLR[i] / p->n_G[i];
    }
}

/** Rigid-joint-model feedforward tau_FF2 (V) along the reference q[0..2], eqs. (3)-(5) and (12). */
static void rigid_feedforward(const Model *m, double q[5][NJ], const double wMR[NJ], double ff2[NJ])
{
    const EJParams *p = &m->s.pm;
    double tauL[NJ];
    int i;
    /* link side of (3): M_L(q_ref) q''_ref + c_L(q'_ref, q_ref) + g_L(q_ref) */
    rm_rnea(q[0], q[1], q[2], p->pi, p->gravity, tauL);
    for (i = 0; i < NJ; i++) {
        const double n = p->n_G[i];
        /* (4) motor inertia m_M / n_G^2 on the diagonal of M; (5) D = d_L + d_M / n_G^2 */
        const double tau = tauL[i] + p->m_M[i] / (n * n) * q[2][i] + (p->d_L[i] + p->d_M[i] / (n * n)) * q[1][i];
        /* (12): tau_FF2 = E^-1 {N_G [...] + f_M sgn(th'_MR)} */
        ff2[i] = (n * tau + p->f_M[i] * sgn(wMR[i])) / p->e[i];
    }
}

/** The elastic-joint reference of one sample: servo reference at t, command over the hold interval. */
typedef struct ElasticRef {
    double thMR[NJ];  /**< motor angle reference th_MR at the sample time t (rad) */
    double wMR[NJ];   /**< its rate th'_MR at t (rad/s) */
    double delta[NJ]; /**< gear deflection reference delta at t (rad) */
    double ddel[NJ];  /**< its rate delta' at t (rad/s): the torsion rate TVFB leaves alone */
    double ff2[NJ];   /**< motor command of the model for the hold interval, eq. (1) (V) */
} ElasticRef;

/**
 * The reference's derivatives out[k][i] = q_i^(k)(t_r + dt), k = 0..4, from those at t_r (the
 * inputs) and the 5th derivative q5 (rad/s^5) by their Taylor series (rad .. rad/s^4; dt in s).
 */
static void taylor_shift(const ModelVariables *v, const double q5[NJ], double dt, double out[5][NJ])
{
    const double *d[6];
    double c[6]; /* c[j] = dt^j / j!, built by the same products as term by term (bit-identical), once */
    int i, k, j;
    c[0] = 1.0;
    for (j = 0; j < 5; j++) c[j + 1] = c[j] * (dt / (j + 1));
    d[0] = v->q_ref;
    d[1] = v->qd_ref;
    d[2] = v->qdd_ref;
    d[3] = v->qddd_ref;
    d[4] = v->qdddd_ref;
    d[5] = q5;
    for (k = 0; k < 5; k++) { /* out[k] = sum_j q^(k+j) dt^j / j!, summed in the order of j for every joint */
        double sum[NJ] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
        for (j = 0; k + j < 6; j++)
            for (i = 0; i < NJ; i++) sum[i] += d[k + j][i] * c[j];
        memcpy(out[k], sum, sizeof sum);
    }
}

/* ---------------------------------------------------------------- timing (docs/spec.md 7.1) */

/**
 * The timing of one sample, found from the stamps where they are connected (timing_stamps.h), else
 * from the parameters ref_lead and u_delay. Times are counted from the measurement: the servo
 * compares the reference with theta_M at the time theta_M was measured, and the command acts over
 * an interval that starts `delay` control intervals after it.
 */
typedef struct Timing {
    double t_m;   /**< the measurement time: the t_meas stamp (snapped to the control grid), else the sample time (s) */
    double lead;  /**< (t_ref - t_m) / Ts: control intervals by which the reference inputs lead the measurement */
    double delay; /**< control intervals from t_m to the start of the interval over which this sample's command acts */
    int d_obs;    /**< delay in whole samples, 0 .. MC_MAX_TIMING: the past command the observer is driven with */
} Timing;

/** Names of the stamp inputs, by ST_REF, ST_MEAS, ST_APPLIED. */
static const char *const STAMP_NAME[ST_N] = {"t_ref", "t_meas", "u_stamp_applied"};

/**
 * The whole number k of control intervals r (the time from stamp `which` = x (s) to its reference point,
 * in intervals) if x is a usable stamp: r within [lo, hi], on the control grid to MC_STAMP_TOL, and x
 * not earlier than the previous sample's stamp. Else 0 with *why set (the stamp is then ignored).
 * r is finite (stamps and sample times lie within +-2e9 s, Ts >= 1e-6 s) and its range is checked
 * before it is rounded; k stays a double (a whole number), converted by the caller within range.
 */
static int stamp_intervals(const CtrlState *s, int which, double x, double r, double Ts, double lo, double hi,
                           double *k, const char **why)
{
    if (s->stamp_prev[which] != TV800_NO_STAMP && x < s->stamp_prev[which] - MC_STAMP_TOL * Ts) {
        *why = "it went back from the previous sample's stamp";
        return 0;
    }
    if (!(r >= lo - MC_STAMP_TOL && r <= hi + MC_STAMP_TOL)) {
        *why = "it is farther from the sample than the accepted range";
        return 0;
    }
    *k = floor(r + 0.5);
    if (!(fabs(r - *k) <= MC_STAMP_TOL)) {
        *why = "it is off the control grid";
        return 0;
    }
    return 1;
}

/** Logs, once per stamp and kind (bit `bit` of stamp_log), why stamp `which` is not used. */
static void stamp_note(FMUInstance *inst, const Model *m, CtrlState *s, int quiet, int which, int bit, double x,
                       double t, const char *why, const char *fallback)
{
    const int cat = bit >= ST_N || m->v.ff_model == 1 ? FMU_LOG_WARNING : FMU_LOG_EVENTS;
    if (quiet || (s->stamp_log & (1 << bit))) return;
    s->stamp_log |= 1 << bit;
    if (bit < ST_N)
        fmu_log(inst, cat, "t = %.6f s: %s is not connected (%g s): the feedforward timing uses %s", t,
                STAMP_NAME[which], x, fallback);
    else
        fmu_log(inst, cat, "t = %.6f s: the stamp %s = %.17g s is ignored (%s; at most %d control intervals): the "
                "feedforward timing uses %s", t, STAMP_NAME[which], x, why, MC_MAX_TIMING, fallback);
}

/**
 * Stamp `which` = x (s) in use, r (control intervals from its reference point) its reading: 1 with
 * the whole number in *k if it is usable (stamp_intervals); else 0, logged once as not connected
 * (x at its start value; only if `missing_said`) or as ignored, the fall-back named in the message.
 */
static int use_stamp(FMUInstance *inst, const Model *m, CtrlState *s, int quiet, int which, double x, double r,
                     double lo, double hi, double t, int missing_said, const char *fallback, double *k)
{
    const char *why = "";
    if (x == TV800_NO_STAMP) {
        if (missing_said) stamp_note(inst, m, s, quiet, which, which, x, t, why, fallback);
        return 0;
    }
    if (stamp_intervals(s, which, x, r, m->v.Ts, lo, hi, k, &why)) return 1;
    stamp_note(inst, m, s, quiet, which, ST_N + which, x, t, why, fallback);
    return 0;
}

/**
 * The timing of the samples of one fmi2DoStep from the stamp inputs (held over the step; n_step the
 * grid index of its first sample), with the sample-0 rule for u_stamp_applied: before the plant's
 * first step it has none, which is no sign of a missing connection. quiet: do not log (preview).
 */
static void sample_timing(FMUInstance *inst, const Model *m, CtrlState *s, long long n_step, int quiet, Timing *tm)
{
    const ModelVariables *v = &m->v;
    const double Ts = v->Ts, t = fmu_grid_time(&s->grid, n_step);
    const double x[ST_N] = {v->t_ref, v->t_meas, v->u_stamp_applied};
    double k;
    /* the measurement time: whole control intervals from the sample time */
    tm->t_m = t;
    if (use_stamp(inst, m, s, quiet, ST_MEAS, x[ST_MEAS], (x[ST_MEAS] - t) / Ts, -MC_MAX_TIMING, MC_MAX_TIMING, t, 1,
                  "the sample time", &k))
        tm->t_m = fmu_grid_time(&s->grid, n_step + (long long)k);
    /* the references' lead over the measurement */
    tm->lead = use_stamp(inst, m, s, quiet, ST_REF, x[ST_REF], (x[ST_REF] - tm->t_m) / Ts, -MC_MAX_TIMING,
                         MC_MAX_TIMING, t, 1, "ref_lead", &k) ? k : v->ref_lead;
    /* the command's delay: the plant held the command stamped x over [t_m - Ts, t_m], delay t_m - Ts - x */
    tm->delay = use_stamp(inst, m, s, quiet, ST_APPLIED, x[ST_APPLIED], (tm->t_m - x[ST_APPLIED]) / Ts - 1.0, 0.0,
                          MC_MAX_TIMING, t, s->n_samples > 0, "u_delay", &k) ? k : v->u_delay;
    tm->d_obs = (int)floor(tm->delay + 0.5); /* delay in [0, MC_MAX_TIMING]: u_delay's range, or the stamp's */
    memcpy(s->stamp_prev, x, sizeof x);
}

/**
 * Adds the soft start's link offset to the reference derivatives q[k] at time t (s): the offset
 * d0 (1 - s9(x)), x = (t - t0) / soft_start, and its derivatives -d0 s9^(k)(x) / soft_start^k, where
 * d0 = th_L(t0) - q_ref(t0) is the rest posture the links were measured at (the controller model's
 * static equilibrium for the measured motor angles). Starting there, the elastic feedforward
 * lifts the sagged arm onto the reference along a path it inverts exactly, instead of a reference
 * step that the servo would pull through the gear modes and the motors' friction band.
 */
static void soft_start_add(const Model *m, const CtrlState *s, double t, double q[5][NJ])
{
    const double T = m->v.soft_start;
    double d[TG_ND], x, c = 1.0;
    int i, k;
    if (!(T > 0.0)) return;
    for (i = 0; i < NJ && s->soft_d0[i] == 0.0; i++) continue;
    if (i == NJ) return; /* no offset: the reference as received */
    x = (t - s->grid.t0) / T;
    if (x >= 1.0) return;
    tg_rest_to_rest(9, x, d);
    d[0] = d[0] - 1.0; /* 1 - s9 = -(s9 - 1): the offset is -d0 (s9 - 1) */
    for (k = 0; k < TG_ND; k++) {
        for (i = 0; i < NJ; i++) q[k][i] -= s->soft_d0[i] * d[k] * c;
        c /= T;
    }
}

/**
 * Elastic-joint inverse dynamics along q_ref (ff_model = 1). The command computed from the
 * measurement at t (= Timing.t_m) is held over [t + delay Ts, t + (delay + 1) Ts); it is evaluated
 * at the middle of that interval, t_c = t + (delay + 1/2) Ts, which makes the hold's error second
 * order in Ts. The references arrive for t + lead Ts and are moved to t_c and t by their Taylor
 * series (lead and delay from the stamps, else ref_lead and u_delay: sample_timing); the soft
 * start's offset is added at both times.
 *
 *   tau_G = M_L(q) q'' + c_L(q, q') + g_L(q) + D_L q'  and  tau_G', tau_G''  along q_ref    (2)
 *   D_G delta' + K_G delta = tau_G,  T = D_G / K_G:  particular solution (the homogeneous part is
 *     zero for a start at rest in equilibrium, delta(t0) = g_L / K_G)
 *       delta = (tau_G - T tau_G' + T^2 tau_G'' - T^3 tau_G''' + ...) / K_G
 *     truncated after tau_G''': delta to O(T^4 tau_G''''), delta' = (tau_G' - T tau_G'' +
 *     T^2 tau_G''') / K_G to O(T^3 tau_G''''), delta'' = (tau_G'' - T tau_G''') / K_G to
 *     O(T^2 tau_G'''') (T <= 3.5e-4 s nominally: the series converges for trajectory frequencies
 *     below 1 / T). D_G -> 0 is the limit T = 0: delta = tau_G / K_G, delta'' = tau_G'' / K_G,
 *     which needs q''' and q'''' (the inputs) only.
 *     The reference carries derivatives up to the 4th; the next ones enter through backward
 *     differences over one sample: q^(5) = (q''''(t_r) - q''''(t_r - Ts)) / Ts for the Taylor
 *     series (exact to O(Ts^2) at t_r - Ts/2, where the fmpy master's command is evaluated), and
 *     tau_G''' = (tau_G''(t_c) - tau_G''(t_c - Ts)) / Ts (both 0 at the first sample, a start at
 *     rest). One sample per communication step is assumed (h = Ts): with h = k Ts the inputs are
 *     held over k samples and these differences and ref_lead refer to the step, not the sample.
 *   th_MR = (q + delta) / n_G, th'_MR, th''_MR likewise
 *   e u_FF = m_M th''_MR + d_M th'_MR + f_M s + n_G tau_G                                  (1)
 *     s: sgn(th'_MR) averaged over the hold interval with th'_MR linear on it,
 *     s = (w_a + w_b) / (|w_a| + |w_b|) of its values w_a, w_b at the interval's ends (0 if both
 *     are 0): sgn where th'_MR keeps its sign, the time-weighted mean where it crosses zero.
 */
static void elastic_reference(const Model *m, CtrlState *s, const Timing *tm, const double q5[NJ], ElasticRef *r)
{
    const ModelVariables *v = &m->v;
    const EJParams *p = &s->pm;
    const double Ts = v->Ts;
    const double hc = (tm->delay + 0.5) * Ts; /* t_c - t (s) */
    const int first = s->n_samples == 0;
    double qc[5][NJ], qt[5][NJ], tau[NJ], tau1[NJ], tau2[NJ];
    int i;
    taylor_shift(v, q5, hc - tm->lead * Ts, qc);
    taylor_shift(v, q5, -tm->lead * Ts, qt);
    soft_start_add(m, s, tm->t_m + hc, qc);
    soft_start_add(m, s, tm->t_m, qt);
    rm_rnea_derivatives(qc[0], qc[1], qc[2], qc[3], qc[4], p->pi, p->gravity, tau, tau1, tau2);
    for (i = 0; i < NJ; i++) {
        const double n = p->n_G[i], K = p->k_G[i], T = p->d_G[i] / K;
        /* (2) along q_ref, with the link viscous friction */
        const double tg = tau[i] + p->d_L[i] * qc[1][i];
        const double tg1 = tau1[i] + p->d_L[i] * qc[2][i];
        const double tg2 = tau2[i] + p->d_L[i] * qc[3][i];
        const double tg3 = first ? 0.0 : (tg2 - s->tau2_prev[i]) / Ts;
        /* the gear's inverse: delta and its rates at t_c */
        const double del = (tg - T * (tg1 - T * (tg2 - T * tg3))) / K;
        const double del1 = (tg1 - T * (tg2 - T * tg3)) / K, del2 = (tg2 - T * tg3) / K;
        /* motor reference rate and acceleration at t_c */
        const double w = (qc[1][i] + del1) / n, a = (qc[2][i] + del2) / n;
        const double wa = w - 0.5 * Ts * a, wb = w + 0.5 * Ts * a, den = fabs(wa) + fabs(wb);
        const double sg = den > 0.0 ? (wa + wb) / den : 0.0;
        /* delta at the sample t: back from t_c by its Taylor series (delta''' neglected) */
        r->delta[i] = del - hc * del1 + 0.5 * hc * hc * del2;
        r->ddel[i] = del1 - hc * del2;
        r->thMR[i] = (qt[0][i] + r->delta[i]) / n;
        r->wMR[i] = (qt[1][i] + r->ddel[i]) / n;
        /* (1): the motor torque that moves the motor along th_MR against the gear torque */
        r->ff2[i] = (p->m_M[i] * a + p->d_M[i] * w + p->f_M[i] * sg + n * tg) / p->e[i];
        s->tau2_prev[i] = tg2;
    }
}

/** Checks the observer state after a sub-step: finite and within the speed bounds, else an error. */
static fmi2Status check_observer(FMUInstance *inst, const Model *m, const CtrlState *s, double t)
{
    const double *x = s->obs.x;
    int i;
    for (i = 0; i < EJ_NX; i++)
        if (!isfinite(x[i])) return fmu_error(inst, "t = %.6f s: the observer diverged (non-finite state)", t);
    for (i = 0; i < NJ; i++) {
        if (fabs(x[WM + i]) > m->v.omega_M_max)
            return fmu_error(inst, "t = %.6f s: the observer diverged: |omega_M_hat[%d]| = %g > omega_M_max = %g rad/s", t,
                             i + 1, fabs(x[WM + i]), m->v.omega_M_max);
        if (fabs(x[WL + i]) > m->v.omega_L_max)
            return fmu_error(inst, "t = %.6f s: the observer diverged: |omega_L_hat[%d]| = %g > omega_L_max = %g rad/s", t,
                             i + 1, fabs(x[WL + i]), m->v.omega_L_max);
    }
    return fmi2OK;
}

/**
 * One control sample at time t (s) from the current inputs, with the timing tm: computes the
 * command and the observer's estimates at the measurement, writes them to the outputs, and
 * advances the state s by Ts.
 */
static fmi2Status sample(FMUInstance *inst, Model *m, CtrlState *s, double t, const Timing *tm)
{
    ModelVariables *v = &m->v;
    const EJParams *p = &s->pm;
    const double Ts = v->Ts;
    const int ff1 = v->enable_FF && v->enable_FF1, ff2 = v->enable_FF && v->enable_FF2;
    const int elastic = v->ff_model == 1;
    double w[NJ], thMR[NJ], wMR[NJ], tauFF2[NJ], corr[NJ], q5[NJ];
    ElasticRef er;
    EJInput in;
    int i, k;

    /* measured motor velocity th'_M: backward difference of the encoder (0 at the first sample) */
    for (i = 0; i < NJ; i++)
        w[i] = v->use_omega_M ? v->omega_M[i] : (s->n_samples == 0 ? 0.0 : (v->theta_M[i] - s->theta_M_prev[i]) / Ts);
    /* the reference's 5th derivative: backward difference of the snap input (0 at the first sample) */
    for (i = 0; i < NJ; i++) q5[i] = s->n_samples == 0 ? 0.0 : (v->qdddd_ref[i] - s->q4_prev[i]) / Ts;
    if (elastic) {
        elastic_reference(m, s, tm, q5, &er);
        memcpy(thMR, er.thMR, sizeof thMR);
        memcpy(wMR, er.wMR, sizeof wMR);
        memcpy(tauFF2, er.ff2, sizeof tauFF2);
        if (s->n_samples == 0) { /* the origin of int th'_MR dt and of its backward difference */
            memcpy(s->thMR0, thMR, sizeof thMR);
            memcpy(s->thMR_prev, thMR, sizeof thMR);
        }
    } else {
        /* rigid FF: the reference at the end of the interval over which the command is held,
         * t + (delay + 1) Ts, where it is the trajectory generator's latest point in the
         * Gauss-Seidel master that steps it first (shift 0: the inputs as they are) */
        double qr[5][NJ];
        const double shift = (tm->delay + 1.0 - tm->lead) * Ts;
        if (shift == 0.0) {
            memcpy(qr[0], v->q_ref, sizeof qr[0]);
            memcpy(qr[1], v->qd_ref, sizeof qr[1]);
            memcpy(qr[2], v->qdd_ref, sizeof qr[2]);
        } else
            taylor_shift(v, q5, shift, qr);
        motor_reference(m, qr, thMR, wMR);
        if (ff2) rigid_feedforward(m, qr, wMR, tauFF2);
    }

    for (i = 0; i < NJ; i++) {
        const double *x = s->obs.x;
        double vMR, us, tv, f1, f2, ur;
        /* elastic FF, a motor at rest by static friction: the servo integral when it came to rest,
         * and when its reference starts to move from rest the windup since then released (the
         * torque the integral wound up against static friction, which the friction no longer holds
         * once the motor slides; the feedforward supplies the sliding friction) */
        if (elastic && v->release_windup && w[i] == 0.0) {
            if (s->n_samples == 0 || s->w_prev[i] != 0.0) s->I_v_rest[i] = s->I_v[i];
            if (s->omega_MR_prev[i] == 0.0 && wMR[i] != 0.0) s->I_v[i] = s->I_v_rest[i];
        }
        /* (6) FF-I-P servo: v_MR = k_PP (th_MR - th_M); integral by rectangles incl. this sample */
        vMR = v->k_PP[i] * (thMR[i] - v->theta_M[i]);
        s->I_v[i] += Ts * (vMR - w[i]);
        us = v->k_PV[i] * (v->k_FV[i] * vMR + s->I_v[i] / v->t_IV[i] - w[i]);
        /* (11) TVFB from the observer's estimates at t; elastic FF: on the torsion rate's deviation
         * from the reference's, (om_L - n_G om_M) / n_G = -delta' / n_G */
        tv = v->enable_TVFB ? -v->k_TV[i] * (x[WL + i] / p->n_G[i] - x[WM + i] + (elastic ? er.ddel[i] / p->n_G[i] : 0.0))
                            : 0.0;
        /* (12) tau_FF1 = K_PV [th'_MR + t_IV^-1 int th'_MR dt], integral by trapezoids from t0;
         * elastic FF: the servo's own discrete operators on th_MR (backward difference, the
         * rectangle sum int = th_MR - th_MR(t0)), so that it cancels the servo's reaction exactly
         * when th_M = th_MR at the samples */
        if (s->n_samples > 0) s->I_ff[i] += 0.5 * Ts * (wMR[i] + s->omega_MR_prev[i]);
        if (elastic)
            f1 = ff1 ? v->k_PV[i] * ((thMR[i] - s->thMR_prev[i]) / Ts + (thMR[i] - s->thMR0[i]) / v->t_IV[i]) : 0.0;
        else
            f1 = ff1 ? v->k_PV[i] * (wMR[i] + s->I_ff[i] / v->t_IV[i]) : 0.0;
        f2 = ff2 ? tauFF2[i] : 0.0;
        /* command (SPEC 4.5): sum, joint-5 first-order low-pass (step invariant), saturation */
        ur = us + tv + f1 + f2;
        if (elastic && i == J5 && v->lpf5_fc > 0) {
            /* the filter y_k = a y_k-1 + (1 - a) x_k is linear: its exact discrete inverse
             * x_k = (d_k - a d_k-1) / (1 - a) on the model command d makes the filter deliver d */
            ur += (f2 - s->lpf_a * s->ff5_prev) / (1.0 - s->lpf_a) - f2;
            s->ff5_prev = f2;
        }
        v->u_raw[i] = ur;
        if (i == J5 && v->lpf5_fc > 0) {
            s->lpf_u5 = s->lpf_a * s->lpf_u5 + (1.0 - s->lpf_a) * ur;
            ur = s->lpf_u5;
        }
        v->u[i] = fmax(-v->u_max[i], fmin(v->u_max[i], ur));
        v->u_servo[i] = us;
        v->tau_TVFB[i] = tv;
        v->tau_FF1[i] = f1;
        v->tau_FF2[i] = f2;
        v->tau_FF[i] = f1 + f2;
        v->theta_MR[i] = thMR[i];
        v->omega_MR[i] = wMR[i];
        v->delta_ref[i] = elastic ? er.delta[i] : 0.0;
        v->omega_M_meas[i] = w[i];
        /* the observer's estimates at t (the ones TVFB used) */
        v->theta_M_hat[i] = x[XM + i];
        v->omega_M_hat[i] = x[WM + i];
        v->theta_L_hat[i] = x[XL + i];
        v->omega_L_hat[i] = x[WL + i];
        if (!isfinite(v->u[i])) return fmu_error(inst, "t = %.6f s: u[%d] is not finite", t, i + 1);
    }
    v->u_stamp = tm->t_m;
    v->ref_lead_used = tm->lead;
    v->u_delay_used = tm->delay;
    if (s->n_samples == 0) /* before the first sample, the command the plant holds is this one */
        for (k = 0; k < MC_MAX_TIMING; k++) memcpy(s->u_hist[k], v->u, sizeof s->u_hist[k]);

    /* (10) observer input: PI correction on the motor-velocity error plus the command sent.
     * Elastic FF: the measured th'_M is the backward difference over [t - Ts, t], which differs from
     * th'_M(t) by about th''_M Ts / 2 during a move even for a perfect observer; the reference's
     * share of that difference, (th_MR(t) - th_MR(t - Ts)) / Ts - th'_MR(t), is known and taken
     * out. It is an input from the reference only: the loop's dynamics (closed_loop.py) are those
     * of the rigid mode */
    for (i = 0; i < NJ; i++) {
        const double bias = elastic ? (thMR[i] - s->thMR_prev[i]) / Ts - wMR[i] : 0.0;
        const double err = w[i] - s->obs.x[WM + i] - bias;
        s->I_obs[i] += Ts * err;
        corr[i] = v->k_PV[i] * (err + s->I_obs[i] / v->t_IV[i]);
    }
    if (v->lpf5_in_observer && v->lpf5_fc > 0) { /* the joint-5 filter sits in the observer's current reference too */
        s->lpf_obs5 = s->lpf_a * s->lpf_obs5 + (1.0 - s->lpf_a) * corr[J5];
        corr[J5] = s->lpf_obs5;
    }
    for (i = 0; i < NJ; i++) { /* the command the plant holds over [t, t + Ts]: d_obs samples old */
        in.u[i] = corr[i] + (tm->d_obs == 0 ? v->u[i] : s->u_hist[tm->d_obs - 1][i]);
        in.brake[i] = 0;
        in.tau_dist[i] = 0.0;
        v->tau_obs[i] = in.u[i];
    }
    /* (8)-(9): the elastic-joint model over [t, t + Ts] in observer_substeps RK4 sub-steps */
    for (k = 0; k < v->observer_substeps; k++) {
        const double dt = Ts / v->observer_substeps;
        const int r = ej_substep(&s->po, &in, &s->obs, dt);
        if (r != 0) return tv800_substep_failed(inst, r, m->s.po.pi, s->obs.x + XL, "observer", t + k * dt);
        if (check_observer(inst, m, s, t + (k + 1) * dt) != fmi2OK) return fmi2Error;
    }
    memcpy(s->theta_M_prev, v->theta_M, sizeof s->theta_M_prev);
    memcpy(s->omega_MR_prev, wMR, sizeof s->omega_MR_prev);
    memcpy(s->thMR_prev, thMR, sizeof s->thMR_prev);
    memcpy(s->q4_prev, v->qdddd_ref, sizeof s->q4_prev);
    memcpy(s->w_prev, w, sizeof s->w_prev);
    memmove(s->u_hist[1], s->u_hist[0], (MC_MAX_TIMING - 1) * sizeof s->u_hist[0]);
    memcpy(s->u_hist[0], v->u, sizeof s->u_hist[0]);
    s->n_samples++;
    return fmi2OK;
}

/* ---------------------------------------------------------------- initialisation */

/** Static equilibrium of model p's links with the gear input side at q0 (rad), into thL. */
static fmi2Status equilibrium(FMUInstance *inst, const EJParams *p, const double q0[NJ], double thL[NJ], const char *what)
{
    double r;
    int it = ej_static_equilibrium(p, q0, thL, &r);
    if (!(r < 1e-9)) return fmu_error(inst, "%s: static equilibrium not found (residual %g N m)", what, r);
    fmu_log(inst, FMU_LOG_EVENTS, "%s: static equilibrium after %d Newton iterations, residual %.3g N m", what, it, r);
    return fmi2OK;
}

/**
 * Steady start (SPEC 4.5): the state in which, with the plant at rest in its sagged equilibrium
 * around the measured motor angles, nothing moves until the reference does.
 */
static fmi2Status steady_start(FMUInstance *inst, Model *m)
{
    CtrlState *s = &m->s;
    const ModelVariables *v = &m->v;
    const EJParams *p = &s->pm;
    double q0[NJ], thL[NJ], thLo[NJ], gR[NJ], uhold[NJ];
    int i;
    for (i = 0; i < NJ; i++) q0[i] = p->n_G[i] * v->theta_M[i];
    /* the plant's start state, as the controller's model sees it: K_G (q0 - th_L) = g_L(th_L) */
    if (equilibrium(inst, p, q0, thL, "controller model") != fmi2OK) return fmi2Error;
    if (s->po.gravity == p->gravity) memcpy(thLo, thL, sizeof thL);
    else if (equilibrium(inst, &s->po, q0, thLo, "observer model") != fmi2OK) return fmi2Error;
    if (tv800_check_pd(inst, m->s.po.pi, thLo, "initialisation") != fmi2OK) return fmi2Error;
    /* the observer at rest in its own equilibrium, motors stuck */
    memset(&s->obs, 0, sizeof s->obs);
    for (i = 0; i < NJ; i++) {
        s->obs.x[XM + i] = v->theta_M[i];
        s->obs.x[XL + i] = thLo[i];
        s->obs.stuck[i] = 1;
    }
    /* gravity part of tau_FF2 at the initial reference (what the feedforward already holds) */
    if (v->enable_FF && v->enable_FF2) rm_gravity(v->q_ref, p->pi, p->gravity, gR);
    else memset(gR, 0, sizeof gR);
    for (i = 0; i < NJ; i++) {
        const double tauG = p->k_G[i] * (q0[i] - thL[i]);   /* gear torque holding the sagged links (N m) */
        const double tauGo = p->k_G[i] * (q0[i] - thLo[i]); /* the same in the observer's model (N m) */
        const double kI = v->k_PV[i] / v->t_IV[i];          /* integral gain (V/rad) */
        uhold[i] = p->n_G[i] * tauG / p->e[i];               /* (1) at rest: e u = n_G tau_G */
        /* (6): k_PV / t_IV I_v = u_hold - tau_FF2,static */
        s->I_v[i] = kI > 0 ? (uhold[i] - p->n_G[i] * gR[i] / p->e[i]) / kI : 0.0;
        /* (8), (10): e (u_hold + K_PV / t_IV I_obs) = n_G tau^_G */
        s->I_obs[i] = kI > 0 ? (p->n_G[i] * tauGo / p->e[i] - uhold[i]) / kI : 0.0;
        s->I_ff[i] = 0.0;
        s->omega_MR_prev[i] = 0.0;
    }
    s->lpf_a = v->lpf5_fc > 0 ? exp(-2.0 * PI * v->lpf5_fc * v->Ts) : 0.0;
    s->lpf_u5 = uhold[J5];
    s->ff5_prev = p->n_G[J5] * gR[J5] / p->e[J5]; /* the static model command (elastic FF: at rest) */
    memset(s->thMR0, 0, sizeof s->thMR0);
    memset(s->thMR_prev, 0, sizeof s->thMR_prev);
    memset(s->q4_prev, 0, sizeof s->q4_prev);
    memset(s->u_hist, 0, sizeof s->u_hist);
    memset(s->w_prev, 0, sizeof s->w_prev);
    memcpy(s->I_v_rest, s->I_v, sizeof s->I_v_rest);
    for (i = 0; i < ST_N; i++) s->stamp_prev[i] = TV800_NO_STAMP;
    /* the soft start (elastic FF): the links rest at thL, the reference starts at q_ref */
    memset(s->soft_d0, 0, sizeof s->soft_d0);
    if (v->ff_model == 1 && v->soft_start > 0) {
        double dmax = 0.0;
        for (i = 0; i < NJ; i++) dmax = fmax(dmax, fabs(thL[i] - v->q_ref[i]));
        if (dmax > MC_SOFT_MIN) {
            for (i = 0; i < NJ; i++) s->soft_d0[i] = thL[i] - v->q_ref[i];
            fmu_log(inst, FMU_LOG_EVENTS, "soft start: the links rest up to %.4g mrad from q_ref; the reference blends "
                    "into q_ref over %g s", dmax * 1e3, v->soft_start);
        }
    }
    if (v->ff_model == 1 && v->deflection_compensation)
        fmu_log(inst, FMU_LOG_WARNING, "deflection_compensation is part of the elastic feedforward (ff_model = 1), "
                                       "whose deflection includes K_G^-1 g_L: the flag has no further effect");
    s->lpf_obs5 = v->k_PV[J5] / v->t_IV[J5] * s->I_obs[J5];
    memcpy(s->theta_M_prev, v->theta_M, sizeof s->theta_M_prev);
    memcpy(s->theta_M_init, v->theta_M, sizeof s->theta_M_init);
    s->n_samples = 0;
    fmu_log(inst, FMU_LOG_EVENTS, "steady start: joint-2 torsion n_G theta_M - theta_L = %.4g mrad, hold command u[2] = %.6g V",
            (q0[1] - thL[1]) * 1e3, uhold[1]);
    return fmi2OK;
}

/**
 * fmi2ExitInitializationMode (and gets in initialization mode): checks the parameters, sets the
 * steady-start state from the current inputs and the sampling grid t0 + n Ts. The framework calls
 * model_update_outputs right after it, which publishes the preview of the sample at t0.
 */
static fmi2Status model_initialize(FMUInstance *inst, void *mem, double t0)
{
    Model *m = (Model *)mem;
    if (check_parameters(inst, m) != fmi2OK) return fmi2Error;
    gather_parameters(m);
    if (m->v.check_workspace && tv800_check_workspace(inst, m->s.pm.pi) != fmi2OK) return fmi2Error;
    fmu_grid_init(&m->s.grid, t0, m->v.Ts);
    return steady_start(inst, m);
}

/**
 * Steady start without initial-value propagation: before the first sample, if the measured
 * theta_M differs from the value the steady start was computed from at initialisation (a master
 * that did not set the inputs in initialization mode, e.g. one that sets them only before the first
 * fmi2DoStep), the steady start is computed again from the current inputs (theta_M, q_ref). The
 * first command is then the hold command of the measured posture, not the command that would
 * pull the motors to the start values (hundreds of volts).
 */
static fmi2Status restart_from_inputs(FMUInstance *inst, Model *m)
{
    int i;
    if (m->s.n_samples != 0) return fmi2OK;
    for (i = 0; i < NJ; i++)
        if (m->v.theta_M[i] != m->s.theta_M_init[i]) break;
    if (i == NJ) return fmi2OK;
    fmu_log(inst, FMU_LOG_EVENTS,
            "theta_M[%d] before the first sample (%.17g rad) differs from its value at initialisation (%.17g rad): "
            "the inputs were not set in initialization mode; steady start recomputed from the current inputs",
            i + 1, m->v.theta_M[i], m->s.theta_M_init[i]);
    return steady_start(inst, m);
}

/* ---------------------------------------------------------------- stepping and outputs */

/**
 * fmi2DoStep: h must be k Ts (k >= 1); runs k samples with the inputs held. The communication
 * point is snapped to the sampling grid t0 + n Ts (fmu_grid_step); the sample times are those of
 * the grid, whatever clock the master uses.
 */
static fmi2Status model_do_step(FMUInstance *inst, void *mem, double t, double h)
{
    Model *m = (Model *)mem;
    long long k, j;
    Timing tm;
    if (fmu_grid_step(inst, &m->s.grid, t, h, "the control interval Ts", &k) != fmi2OK) return fmi2Error;
    if (k > MC_MAX_SAMPLES_PER_STEP || k * m->v.observer_substeps > MC_MAX_SUBSTEPS_PER_STEP)
        return fmu_error(inst, "fmi2DoStep: the communication step h = %.17g s is %lld control samples of %d observer "
                               "sub-steps: more than the %d samples and %d sub-steps one call may run (split the step)",
                         h, k, m->v.observer_substeps, MC_MAX_SAMPLES_PER_STEP, MC_MAX_SUBSTEPS_PER_STEP);
    if (restart_from_inputs(inst, m) != fmi2OK) return fmi2Error;
    sample_timing(inst, m, &m->s, m->s.grid.n, 0, &tm); /* the stamps describe the step: its first sample */
    for (j = 0; j < k; j++) {
        Timing tj = tm;
        tj.t_m = tm.t_m + (double)j * m->v.Ts; /* the samples after the first: with the inputs held */
        if (sample(inst, m, &m->s, fmu_grid_time(&m->s.grid, m->s.grid.n + j), &tj) != fmi2OK) return fmi2Error;
    }
    m->s.grid.n += k;
    return fmi2OK;
}

/** Names of the four blocks of the observer state, for messages. */
static const char *const OBS_NAME[4] = {"theta_M_hat", "omega_M_hat", "theta_L_hat", "omega_L_hat"};

/**
 * Checks a restored state (ModelInfo.validate_state; the framework has checked every variable
 * against its table row). Before initialisation nothing internal is used yet, and in the Error
 * state nothing is computed: there only the table checks apply. Initialised: the parameters pass
 * the initialisation checks (and the workspace check if check_workspace), both internal models
 * are those the variables give, the observer state is finite and within its speed bounds with
 * friction modes 0 or 1 and M_L positive definite, every integrator and filter value is finite,
 * the filter pole is the one of lpf5_fc and Ts, and the sample count is not negative.
 */
static fmi2Status model_validate_state(FMUInstance *inst, const void *mem, int phase)
{
    const Model *m = (const Model *)mem;
    const CtrlState *s = &m->s;
    const double *arrays[7] = {s->I_v, s->I_obs, s->I_ff, s->omega_MR_prev, s->theta_M_prev, s->theta_M_init, NULL};
    static const char *const names[6] = {"I_v", "I_obs", "I_ff", "omega_MR_prev", "theta_M_prev", "theta_M_init"};
    Model g;
    int i, a;
    if (phase != FMU_STEP_COMPLETE && phase != FMU_TERMINATED) return fmi2OK;
    if (check_parameters(inst, m) != fmi2OK) return fmi2Error;
    g = *m;
    gather_parameters(&g);
    if (memcmp(&g.s.pm, &s->pm, sizeof s->pm) != 0 || memcmp(&g.s.po, &s->po, sizeof s->po) != 0)
        return fmu_error(inst, "restored state: the controller or observer model differs from the parameter variables");
    for (i = 0; i < EJ_NX; i++)
        if (!isfinite(s->obs.x[i]))
            return fmu_error(inst, "restored state: %s[%d] = %g is not finite", OBS_NAME[i / NJ], i % NJ + 1, s->obs.x[i]);
    for (i = 0; i < NJ; i++) {
        if (fabs(s->obs.x[WM + i]) > m->v.omega_M_max || fabs(s->obs.x[WL + i]) > m->v.omega_L_max)
            return fmu_error(inst, "restored state: observer speed of joint %d beyond omega_M_max / omega_L_max", i + 1);
        if (s->obs.stuck[i] != 0 && s->obs.stuck[i] != 1)
            return fmu_error(inst, "restored state: observer friction mode of motor %d = %d, must be 0 or 1", i + 1,
                             s->obs.stuck[i]);
    }
    for (a = 0; arrays[a]; a++)
        for (i = 0; i < NJ; i++)
            if (!isfinite(arrays[a][i]))
                return fmu_error(inst, "restored state: %s[%d] = %g is not finite", names[a], i + 1, arrays[a][i]);
    for (a = 0; a < MC_MAX_TIMING; a++)
        for (i = 0; i < NJ; i++)
            if (!isfinite(s->u_hist[a][i]))
                return fmu_error(inst, "restored state: u_hist[%d][%d] = %g is not finite", a + 1, i + 1, s->u_hist[a][i]);
    for (i = 0; i < NJ; i++)
        if (!isfinite(s->soft_d0[i]) || !isfinite(s->q4_prev[i]) || !isfinite(s->tau2_prev[i]) ||
            !isfinite(s->thMR_prev[i]) || !isfinite(s->thMR0[i]) || !isfinite(s->w_prev[i]) ||
            !isfinite(s->I_v_rest[i]))
            return fmu_error(inst, "restored state: joint %d's soft-start offset (%g rad) or elastic FF history "
                                   "is not finite", i + 1, s->soft_d0[i]);
    for (i = 0; i < ST_N; i++)
        if (!(s->stamp_prev[i] >= TV800_NO_STAMP && s->stamp_prev[i] <= TV800_STAMP_MAX))
            return fmu_error(inst, "restored state: the previous %s = %g s is outside [%g, %g] s", STAMP_NAME[i],
                             s->stamp_prev[i], TV800_NO_STAMP, TV800_STAMP_MAX);
    if (s->stamp_log < 0 || s->stamp_log >= (1 << (2 * ST_N)))
        return fmu_error(inst, "restored state: stamp log flags %d out of range", s->stamp_log);
    if (!isfinite(s->lpf_u5) || !isfinite(s->lpf_obs5))
        return fmu_error(inst, "restored state: a joint-5 filter value is not finite (%g, %g)", s->lpf_u5, s->lpf_obs5);
    if (s->lpf_a != (m->v.lpf5_fc > 0 ? exp(-2.0 * PI * m->v.lpf5_fc * m->v.Ts) : 0.0))
        return fmu_error(inst, "restored state: the joint-5 filter pole %g is not that of lpf5_fc and Ts", s->lpf_a);
    if (s->obs.n_events < 0 || s->n_samples < 0)
        return fmu_error(inst, "restored state: negative count (friction events %lld, samples %lld)", s->obs.n_events,
                         s->n_samples);
    if (fmu_grid_check(inst, &s->grid, m->v.Ts) != fmi2OK) return fmi2Error;
    if (m->v.check_workspace && tv800_check_workspace(inst, s->pm.pi) != fmi2OK) return fmi2Error;
    return tv800_check_pd(inst, s->po.pi, s->obs.x + XL, "restored state (observer)");
}

/**
 * The outputs are written by each sample (they are held between samples). Before the first
 * sample they are a preview of it, computed on a copy of the state from the current inputs (after
 * a steady restart if they were not set in initialization mode): the master can read u at t0, and
 * the first fmi2DoStep with the same inputs reproduces it exactly.
 */
static fmi2Status model_update_outputs(FMUInstance *inst, void *mem)
{
    Model *m = (Model *)mem;
    CtrlState preview;
    Timing tm;
    if (m->s.n_samples != 0) return fmi2OK;
    if (restart_from_inputs(inst, m) != fmi2OK) return fmi2Error;
    preview = m->s;
    sample_timing(inst, m, &preview, preview.grid.n, 1, &tm);
    return sample(inst, m, &preview, m->s.grid.t0, &tm);
}

const ModelInfo MODEL_INFO = {
    "MotionController",
    "Motion controller of the TV800 (Oaki): P position + FF-I-P velocity servos (eq. 6), nonlinear state observer "
    "on the elastic-joint model (eqs. 8-10), torsion-angular-velocity feedback TVFB (eq. 11), rigid-joint-model "
    "feedforward (eq. 12), 100 Hz low-pass filter on joint 5, saturation. Sampled at Ts = 0.25 ms: the command "
    "computed from the inputs at t is the output held over [t, t + Ts); steps must be whole multiples of Ts. "
    "Inputs: link-side references and the measured motor angles; output: the motor current references u (V).",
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
    MC_MAX_STEP,
    model_validate_state,
};
