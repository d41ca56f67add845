/*
 * model.c — TrajectoryGenerator: link-side joint references q_ref and their derivatives up to the
 * 4th for the TV800 (SPEC section 5), as functions of the communication-point time t and the
 * parameters only (no inputs, no integration): tau = n h on the FMU's communication grid (fmu_grid_step:
 * the master's communication point snapped to t0 + n h, so every way of counting time gives the same tau).
 *
 *  mode 1  PTP reciprocal motion (Fig. 8): hold q_A for t_start, then A -> B in T_move, dwell
 *          T_dwell, B -> A, dwell, repeated; all joints synchronised on one rest-to-rest polynomial
 *          s(x) of order 7 or 9 (profiles.h):  q = (1 - s) q_s + s q_e,  q^(k) = s^(k) / T_move^k (q_e - q_s).
 *  mode 2  CP square (Fig. 11): a horizontal square, tool vertical-down, corners P1..P4, straight
 *          edges, stop at each corner; along each edge the speed ramps up to v_path and down again
 *          in T_acc with a 9th-order smoothstep. Joint references by the analytic inverse kinematics
 *          of the spherical-wrist arm (kinematics.c), evaluated on the Taylor series of the path so
 *          that it also returns the exact 3rd and 4th derivatives; qd = J^-1 v and
 *          qdd = J^-1 (a - Jdot qd) from the geometric Jacobian.
 *  mode 3  motor-velocity step on joint step_joint (identification step 4, Fig. 6): q_ref ramps at
 *          n_G step_velocity for step_duration from q_A (qd_ref a step; qdd_ref ... 0, the Dirac
 *          impulses of a step are not output).
 *  mode 4  Fourier excitation (identification step 2): q = q_A + w(tau') f(tau'),
 *          f_i = sum_k a_ik sin(k w0 tau') + b_ik cos(k w0 tau'), w a 9th-order fade-in over exc_ramp.
 *
 * p_ref, v_ref, a_ref are the forward kinematics of q_ref (robot_model's rm_tip, the plant's own
 * function with the same tcp), so p_ref and the plant's p_tip are the same point.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmu_framework.h"
#include "kinematics.h"
#include "linalg.h"
#include "model_checks.h"
#include "nominal_parameters_gen.h"
#include "profiles.h"
#include "robot_model.h"
#include "tv800_constants_gen.h"
#include "variables.h"

FMU_DECLARE_VARIABLES(TRAJECTORY_GENERATOR_VARIABLES);
FMU_VARIABLE_TABLE(TRAJECTORY_GENERATOR_VARIABLES, VARIABLES);

/** Number of joints. */
#define NJ TG_NJ
/** Degrees per radian. */
#define DEG (180.0 / PI)
/** x degrees in rad (rounded as numpy.radians does). */
#define RAD(x) ((x) * (PI / 180.0))
/** Samples per edge for the reachability/singularity check of the CP square at initialisation. */
#define CP_CHECK_SAMPLES 200
/** Largest change of a joint angle between two check samples before the IK is declared discontinuous (rad). */
#define CP_MAX_JUMP 0.2
/** Largest communication step per fmi2DoStep (s); a step's work does not depend on h. */
#define TG_MAX_STEP 1.0e4

/** Internal state (after the variables in model memory; plain data, no pointers). */
typedef struct ModelState {
    FMUGrid grid;         /**< communication grid t0 + n h: the outputs are those of grid point n (fmu_grid_step) */
    TGArmConfig arm;      /**< CP: IK configuration, tool, and the P1 posture as unwrapping reference */
    double corner[4][3];  /**< CP: corners P1..P4 in the floor frame (m) */
    double T_edge;        /**< CP: duration of one edge, T_acc + square_side / v_path (s) */
} ModelState;

/** The model memory: variables at offset 0 (as the framework requires), then the state. */
typedef struct Model {
    ModelVariables v; /**< the FMI variables */
    ModelState s;     /**< internal state */
} Model;

/** The references at one instant: d[k][i] = k-th time derivative of joint i (rad/s^k). */
typedef struct Reference {
    double d[TG_ND][NJ]; /**< q, qd, qdd, qddd, qdddd (rad, rad/s, …, rad/s^4) */
    int segment;         /**< segment number (see the `segment` output) */
} Reference;

/* ---------------------------------------------------------------- defaults */

/** Sets every variable to its default: the paper's PTP experiment (Fig. 8). */
static void model_set_defaults(void *mem)
{
    Model *m = (Model *)mem;
    /* PTP postures [0, 90, 0, 0, 0, 0] deg and [5, 95, 5, 5, 5, 5] deg */
    static const double qA[NJ] = TV800_Q_A_INIT; /* the PTP start posture q_A (rad) */
    static const double qB[NJ] = {RAD(5.0), RAD(95.0), RAD(5.0), RAD(5.0), RAD(5.0), RAD(5.0)};
    /* the paper's gear ratios (Table 2), as in the nominal set */
    static const double nG[NJ] = NOMINAL_N_G;
    /* excitation: joint totals A = [0.15 0.10 0.12 0.20 0.20 0.25] rad spread over 5 harmonics with
     * weights [0.40 0.25 0.15 0.12 0.08] and pseudo-random phases; |q - q_A| <= 0.32 rad */
    static const double ea[6 * TG_NHARM] = {
        -0.0323, 0.0374, -0.0221, -0.0024, 0.0107, 0.0353, -0.0245, -0.0119, -0.0118, 0.008,
        0.0021, -0.0296, 0.0178, 0.0138, -0.001, 0.0701, -0.05, 0.03, -0.0023, -0.0157,
        0.0784, 0.0284, -0.02, 0.007, -0.0155, -0.0349, 0.0615, 0.0161, -0.0047, 0.0113};
    static const double eb[6 * TG_NHARM] = {
        0.0506, 0.003, 0.0041, -0.0178, 0.0054, -0.0189, -0.005, -0.0091, 0.002, -0.0009,
        -0.048, -0.0049, -0.0025, -0.0042, 0.0095, -0.0386, 0.0019, -0.0009, -0.0239, 0.003,
        0.0159, 0.0412, -0.0223, 0.023, 0.0038, -0.0937, 0.0114, -0.0339, 0.0296, 0.0165};
    memcpy(m->v.q_A, qA, sizeof qA);
    memcpy(m->v.q_B, qB, sizeof qB);
    m->v.mode = 1;
    m->v.t_start = 0.1;
    m->v.tcp[0] = 0.0;
    m->v.tcp[1] = 0.0;
    m->v.tcp[2] = TV800_TCP_Z;
    m->v.T_move = 0.3;
    m->v.T_dwell = 0.7;
    m->v.ptp_order = 7;
    m->v.n_cycles = 0;
    m->v.square_side = 0.2;
    m->v.square_centre[0] = 0.65;
    m->v.square_centre[1] = 0.0;
    m->v.square_centre[2] = 0.40;
    m->v.square_angle = 0.0;
    m->v.tool_yaw = 0.0;
    m->v.v_path = 0.5;
    m->v.T_acc = 0.15;
    m->v.T_corner = 0.0;
    m->v.n_laps = 1;
    m->v.ik_back = 0;
    m->v.ik_elbow_down = 0;
    m->v.ik_wrist_flip = 0;
    m->v.singularity_margin = 0.1;
    m->v.step_joint = 1;
    m->v.step_velocity = 50.0;
    memcpy(m->v.n_G, nG, sizeof nG);
    m->v.step_time = 0.1;
    m->v.step_duration = 0.3;
    m->v.exc_f0 = 0.5;
    memcpy(m->v.exc_a, ea, sizeof ea);
    memcpy(m->v.exc_b, eb, sizeof eb);
    m->v.exc_ramp = 1.0;
}

/* ---------------------------------------------------------------- mode 1: PTP */

/** Rest-to-rest move from qs to qe over T (s) at time u in [0, T] into r (all derivatives). */
static void ptp_move(const Model *m, const double *qs, const double *qe, double u, Reference *r)
{
    const double T = m->v.T_move;
    double s[TG_ND], scale = 1.0;
    int k, i;
    tg_rest_to_rest(m->v.ptp_order, u / T, s);
    for (i = 0; i < NJ; i++) r->d[0][i] = (1.0 - s[0]) * qs[i] + s[0] * qe[i]; /* exact at both ends */
    for (k = 1; k < TG_ND; k++) {
        scale /= T;
        for (i = 0; i < NJ; i++) r->d[k][i] = s[k] * scale * (qe[i] - qs[i]);
    }
}

/** PTP reciprocal motion at experiment time tau (s). */
static void ptp_reference(const Model *m, double tau, Reference *r)
{
    const double Tm = m->v.T_move, Td = m->v.T_dwell, period = 2.0 * (Tm + Td);
    const double tp = tau - m->v.t_start;
    double cycle, ph;
    memset(r, 0, sizeof *r);
    memcpy(r->d[0], m->v.q_A, sizeof m->v.q_A);
    if (tp < 0.0) {
        r->segment = 0;
        return;
    }
    cycle = floor(tp / period);
    if (m->v.n_cycles > 0 && cycle >= m->v.n_cycles) {
        r->segment = 5;
        return;
    }
    ph = fmax(tp - cycle * period, 0.0);
    if (ph < Tm) {
        r->segment = 1;
        ptp_move(m, m->v.q_A, m->v.q_B, ph, r);
    } else if (ph < Tm + Td) {
        r->segment = 2;
        memcpy(r->d[0], m->v.q_B, sizeof m->v.q_B);
    } else if (ph < 2.0 * Tm + Td) {
        r->segment = 3;
        ptp_move(m, m->v.q_B, m->v.q_A, ph - Tm - Td, r);
    } else {
        r->segment = 4;
    }
}

/* ---------------------------------------------------------------- mode 2: CP square */

/**
 * Distance along an edge and its derivatives, s[k] = d^k s / du^k (m/s^k), at time u (s) since the
 * edge started: speed ramp up over T_acc, cruise at v_path, ramp down over T_acc, total T_edge.
 */
static void edge_profile(const Model *m, double u, double s[TG_ND])
{
    const double Ta = m->v.T_acc, v = m->v.v_path, L = m->v.square_side, Te = m->s.T_edge;
    double g[TG_ND], scale = v * Ta;
    int k;
    if (u <= Ta) {
        tg_ramp_distance(u / Ta, g);
        for (k = 0; k < TG_ND; k++, scale /= Ta) s[k] = scale * g[k];
    } else if (u < Te - Ta) {
        s[0] = 0.5 * v * Ta + v * (u - Ta);
        s[1] = v;
        s[2] = s[3] = s[4] = 0.0;
    } else {
        /* mirror image of the ramp-up: s(u) = L - g(Te - u), d^k/du^k = -(-1)^k g^(k) */
        tg_ramp_distance((Te - u) / Ta, g);
        for (k = 0; k < TG_ND; k++, scale /= Ta) s[k] = (k % 2 ? 1.0 : -1.0) * scale * g[k];
        s[0] += L;
    }
}

/** Tool-centre-point path of the CP square at experiment time tau (s) as Taylor series; returns the segment. */
static int cp_path(const Model *m, double tau, Tay p[3])
{
    const double Tleg = m->s.T_edge + m->v.T_corner, lap = 4.0 * Tleg, L = m->v.square_side;
    const double tp = tau - m->v.t_start;
    double ph, u, s[TG_ND];
    int e, i, k;
    for (i = 0; i < 3; i++) p[i] = tay_const(m->s.corner[0][i]);
    if (tp < 0.0) return 0;
    if (tp >= m->v.n_laps * lap) return 5;
    ph = fmax(tp - floor(tp / lap) * lap, 0.0);
    e = fmu_floor_clamped(ph / Tleg, 0, 3);
    u = ph - e * Tleg;
    if (u >= m->s.T_edge) { /* dwell at the end corner */
        for (i = 0; i < 3; i++) p[i] = tay_const(m->s.corner[(e + 1) % 4][i]);
        return e + 1;
    }
    edge_profile(m, u, s);
    {
        const double *a = m->s.corner[e], *b = m->s.corner[(e + 1) % 4];
        const double lam = s[0] / L;
        static const double inv_factorial[TG_ND] = {1.0, 1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0};
        for (i = 0; i < 3; i++) {
            p[i].c[0] = (1.0 - lam) * a[i] + lam * b[i]; /* exact at both corners */
            for (k = 1; k < TG_ND; k++) p[i].c[k] = inv_factorial[k] * s[k] / L * (b[i] - a[i]);
        }
    }
    return e + 1;
}

/**
 * Joint references of the CP square at experiment time tau (s): q and its 3rd and 4th derivatives
 * from the IK on Taylor series, qd = J^-1 (v, 0) and qdd = J^-1 ((a, 0) - Jdot qd). Returns the IK
 * status (TG_IK_OK, or why it failed; then r is undefined), -1 if J is singular.
 */
static int cp_reference(const Model *m, double tau, Reference *r, TGIKInfo *info)
{
    Tay p[3], q[NJ];
    TGChain ch;
    double J[36], Jlu[36], b[6], bias[6];
    int i, st;
    r->segment = cp_path(m, tau, p);
    st = (int)tg_ik(&m->s.arm, p, q, info);
    if (st != TG_IK_OK) return st;
    for (i = 0; i < NJ; i++) {
        r->d[0][i] = q[i].c[0];
        r->d[3][i] = tay_derivative(&q[i], 3);
        r->d[4][i] = tay_derivative(&q[i], 4);
    }
    /* qd = J^-1 (v, 0): the tool keeps its orientation */
    tg_chain(r->d[0], m->v.tcp, &ch);
    tg_jacobian(&ch, J);
    memcpy(Jlu, J, sizeof J);
    for (i = 0; i < 3; i++) {
        b[i] = tay_derivative(&p[i], 1);
        b[i + 3] = 0.0;
    }
    if (la_lu_solve(Jlu, 6, b) != 0) return -1;
    memcpy(r->d[1], b, sizeof b);
    /* qdd = J^-1 ((a, 0) - Jdot qd) */
    tg_bias_acceleration(&ch, r->d[1], bias);
    for (i = 0; i < 3; i++) {
        b[i] = tay_derivative(&p[i], 2) - bias[i];
        b[i + 3] = -bias[i + 3];
    }
    if (la_lu_solve(J, 6, b) != 0) return -1;
    memcpy(r->d[2], b, sizeof b);
    return TG_IK_OK;
}

/* ---------------------------------------------------------------- mode 3: velocity step */

/** Motor-velocity step on one joint at experiment time tau (s). */
static void step_reference(const Model *m, double tau, Reference *r)
{
    const int j = m->v.step_joint - 1;
    const double v = m->v.n_G[j] * m->v.step_velocity, t1 = m->v.step_time, T = m->v.step_duration;
    memset(r, 0, sizeof *r);
    memcpy(r->d[0], m->v.q_A, sizeof m->v.q_A);
    if (tau < t1) {
        r->segment = 0;
    } else if (tau < t1 + T) {
        r->segment = 1;
        r->d[0][j] += v * (tau - t1);
        r->d[1][j] = v;
    } else {
        r->segment = 2;
        r->d[0][j] += v * T;
    }
}

/* ---------------------------------------------------------------- mode 4: excitation */

/** Fourier excitation around q_A at experiment time tau (s), faded in over exc_ramp. */
static void excitation_reference(const Model *m, double tau, Reference *r)
{
    static const double binom[TG_ND][TG_ND] = {
        {1, 0, 0, 0, 0}, {1, 1, 0, 0, 0}, {1, 2, 1, 0, 0}, {1, 3, 3, 1, 0}, {1, 4, 6, 4, 1}};
    const double tp = tau - m->v.t_start, w0 = 2.0 * PI * m->v.exc_f0, Tr = m->v.exc_ramp;
    double w[TG_ND], f[TG_ND][NJ], scale = 1.0;
    int i, k, n, j;
    memset(r, 0, sizeof *r);
    memcpy(r->d[0], m->v.q_A, sizeof m->v.q_A);
    if (tp < 0.0) {
        r->segment = 0;
        return;
    }
    /* the window w(tp) and its derivatives */
    if (tp < Tr) {
        r->segment = 1;
        tg_rest_to_rest(9, tp / Tr, w);
        for (k = 1; k < TG_ND; k++) {
            scale /= Tr;
            w[k] *= scale;
        }
    } else {
        r->segment = 2;
        w[0] = 1.0;
        w[1] = w[2] = w[3] = w[4] = 0.0;
    }
    /* f and its derivatives: d^n/dt^n sin(x) = sin(x + n pi/2), likewise cos */
    memset(f, 0, sizeof f);
    for (i = 0; i < NJ; i++)
        for (k = 0; k < TG_NHARM; k++) {
            const double om = (k + 1) * w0, a = m->v.exc_a[i * TG_NHARM + k], b = m->v.exc_b[i * TG_NHARM + k];
            const double sn = sin(om * tp), cs = cos(om * tp);
            const double ds[4] = {sn, cs, -sn, -cs}; /* sin^(n) / om^n, n mod 4 */
            double omn = 1.0;
            for (n = 0; n < TG_ND; n++, omn *= om)
                f[n][i] += omn * (a * ds[n % 4] + b * ds[(n + 1) % 4]);
        }
    /* Leibniz: (w f)^(n) = sum_j C(n, j) w^(j) f^(n-j) */
    for (n = 0; n < TG_ND; n++)
        for (i = 0; i < NJ; i++) {
            double s = 0.0;
            for (j = 0; j <= n; j++) s += binom[n][j] * w[j] * f[n - j][i];
            r->d[n][i] += s;
        }
}

/* ---------------------------------------------------------------- initialisation */

/** Checks that posture q (named `what`) is within the joint limits, margin `extra` (rad) on each side. */
static fmi2Status check_limits(FMUInstance *inst, const double *q, const char *what, const double *extra)
{
    int i;
    for (i = 0; i < NJ; i++) {
        const double e = extra ? extra[i] : 0.0, lo = q[i] - e, hi = q[i] + e;
        if (lo < RM_JOINT_LIMITS[i][0] || hi > RM_JOINT_LIMITS[i][1])
            return fmu_error(inst, "%s: joint %d reaches %.4g deg, outside its limits [%g, %g] deg", what, i + 1,
                             (lo < RM_JOINT_LIMITS[i][0] ? lo : hi) * DEG, RM_JOINT_LIMITS[i][0] * DEG, RM_JOINT_LIMITS[i][1] * DEG);
    }
    return fmi2OK;
}

/** Describes a point of the CP square for messages: "corner P2 = (...)" or "edge P1->P2 at 0.05 m". */
static void cp_where(const Model *m, int edge, int k, char *buf, size_t n)
{
    const double *c;
    if (k == 0 || k == CP_CHECK_SAMPLES) {
        const int ic = (edge + (k ? 1 : 0)) % 4;
        c = m->s.corner[ic];
        snprintf(buf, n, "corner P%d = (%.4g, %.4g, %.4g) m", ic + 1, c[0], c[1], c[2]);
    } else {
        snprintf(buf, n, "edge P%d->P%d at %.4g m from P%d", edge + 1, (edge + 1) % 4 + 1,
                 m->v.square_side * k / CP_CHECK_SAMPLES, edge + 1);
    }
}

/** Explains an IK failure or a singularity margin violation at a CP point (an error message). */
static fmi2Status cp_refuse(FMUInstance *inst, const Model *m, int edge, int k, int st, const TGIKInfo *in)
{
    const double l = hypot(TG_A3, TG_R4), mg = m->v.singularity_margin;
    char where[128];
    cp_where(m, edge, k, where, sizeof where);
    if (st == TG_IK_REACH)
        return fmu_error(inst,
                         "CP square (square_centre, square_side, tool_yaw, tcp): %s is out of reach: its wrist "
                         "centre is %.4g m from the shoulder axis, the arm reaches %.4g .. %.4g m",
                         where, in->reach, fabs(TG_D3 - l), TG_D3 + l);
    if (st == TG_IK_SHOULDER || (st == TG_IK_OK && in->r_axis < mg))
        return fmu_error(inst,
                         "CP square: %s is refused: its wrist centre is %.3g m from the joint-1 axis (shoulder "
                         "singularity; singularity_margin asks for >= %g m)",
                         where, in->r_axis, mg);
    if (st == TG_IK_WRIST || (st == TG_IK_OK && fabs(in->sin_q5) < mg))
        return fmu_error(inst,
                         "CP square: %s is refused: |sin q5| = %.3g < singularity_margin = %g (wrist singularity: "
                         "the tool axis is aligned with the forearm)",
                         where, fabs(in->sin_q5), mg);
    if (st == TG_IK_OK && fabs(in->sin_phi) < mg)
        return fmu_error(inst,
                         "CP square: %s is refused: |sin(q3 - beta)| = %.3g < singularity_margin = %g (elbow "
                         "singularity: the arm is almost stretched or folded)",
                         where, fabs(in->sin_phi), mg);
    return fmu_error(inst, "CP square: %s: the Jacobian is singular", where);
}

/** CP: corners, tool orientation, IK at P1, and the check of the whole path for reach, singularities, limits. */
static fmi2Status cp_initialize(FMUInstance *inst, Model *m)
{
    const double h = 0.5 * m->v.square_side, ca = cos(m->v.square_angle), sa = sin(m->v.square_angle);
    const double cy = cos(m->v.tool_yaw), sy = sin(m->v.tool_yaw);
    static const double local[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
    TGArmConfig *arm = &m->s.arm;
    TGIKInfo info;
    Tay p[3], q[NJ];
    double prev[NJ];
    int c, i, e, k, st;
    if (!(m->v.square_side > 0)) return fmu_error(inst, "square_side = %g m must be > 0", m->v.square_side);
    if (!(m->v.v_path > 0)) return fmu_error(inst, "v_path = %g m/s must be > 0", m->v.v_path);
    if (!(m->v.T_acc > 0)) return fmu_error(inst, "T_acc = %g s must be > 0", m->v.T_acc);
    if (m->v.v_path * m->v.T_acc > m->v.square_side)
        return fmu_error(inst,
                         "v_path * T_acc = %g m exceeds square_side = %g m: the edge has no room to reach v_path; "
                         "lower v_path or T_acc",
                         m->v.v_path * m->v.T_acc, m->v.square_side);
    if (!(m->v.singularity_margin > 0)) return fmu_error(inst, "singularity_margin must be > 0");
    m->s.T_edge = m->v.T_acc + m->v.square_side / m->v.v_path;
    for (c = 0; c < 4; c++) {
        const double x = h * local[c][0], y = h * local[c][1];
        m->s.corner[c][0] = m->v.square_centre[0] + ca * x - sa * y;
        m->s.corner[c][1] = m->v.square_centre[1] + sa * x + ca * y;
        m->s.corner[c][2] = m->v.square_centre[2];
    }
    /* tool vertical-down: z6 = -z0, x6 = (cos yaw, sin yaw, 0), y6 = z6 x x6 */
    {
        const double R[9] = {cy, sy, 0.0, sy, -cy, 0.0, 0.0, 0.0, -1.0};
        memcpy(arm->R06, R, sizeof R);
    }
    memcpy(arm->tcp, m->v.tcp, sizeof arm->tcp);
    arm->back = m->v.ik_back;
    arm->elbow_down = m->v.ik_elbow_down;
    arm->wrist_flip = m->v.ik_wrist_flip;
    memset(arm->near, 0, sizeof arm->near); /* principal values at P1 */
    for (i = 0; i < 3; i++) p[i] = tay_const(m->s.corner[0][i]);
    st = (int)tg_ik(arm, p, q, &info);
    if (st != TG_IK_OK) return cp_refuse(inst, m, 0, 0, st, &info);
    for (i = 0; i < NJ; i++) arm->near[i] = prev[i] = q[i].c[0];
    /* the whole path, sampled: reach, singularity margins, joint limits, continuity of the branch */
    for (e = 0; e < 4; e++)
        for (k = 0; k <= CP_CHECK_SAMPLES; k++) {
            const double lam = (double)k / CP_CHECK_SAMPLES;
            char what[160], where[128];
            for (i = 0; i < 3; i++) p[i] = tay_const((1.0 - lam) * m->s.corner[e][i] + lam * m->s.corner[(e + 1) % 4][i]);
            st = (int)tg_ik(arm, p, q, &info);
            if (st != TG_IK_OK || info.r_axis < m->v.singularity_margin ||
                fabs(info.sin_q5) < m->v.singularity_margin || fabs(info.sin_phi) < m->v.singularity_margin)
                return cp_refuse(inst, m, e, k, st, &info);
            cp_where(m, e, k, where, sizeof where);
            snprintf(what, sizeof what, "CP square: %s", where);
            for (i = 0; i < NJ; i++) {
                const double qi = q[i].c[0];
                if (fabs(qi - prev[i]) > CP_MAX_JUMP)
                    return fmu_error(inst,
                                     "%s: joint %d jumps from %.4g to %.4g deg: it would have to turn more than 180 deg "
                                     "away from its angle at P1 (the path winds around the joint-1 axis or crosses a "
                                     "singularity)",
                                     what, i + 1, prev[i] * DEG, qi * DEG);
                prev[i] = qi;
            }
            {
                double qq[NJ];
                for (i = 0; i < NJ; i++) qq[i] = q[i].c[0];
                if (check_limits(inst, qq, what, NULL) != fmi2OK) return fmi2Error;
            }
        }
    fmu_log(inst, FMU_LOG_EVENTS,
            "CP square: P1 = (%.4g, %.4g, %.4g) m, start posture q = [%.6g, %.6g, %.6g, %.6g, %.6g, %.6g] deg "
            "(set the plant's q0 to it), one edge %.4g s",
            m->s.corner[0][0], m->s.corner[0][1], m->s.corner[0][2], arm->near[0] * DEG, arm->near[1] * DEG,
            arm->near[2] * DEG, arm->near[3] * DEG, arm->near[4] * DEG, arm->near[5] * DEG, m->s.T_edge);
    return fmi2OK;
}

/** Excitation: the bound |q - q_A| <= sum_k |a_ik| + |b_ik| must stay within the joint limits. */
static fmi2Status excitation_initialize(FMUInstance *inst, const Model *m)
{
    double amp[NJ];
    int i, k;
    if (!(m->v.exc_f0 > 0)) return fmu_error(inst, "exc_f0 = %g Hz must be > 0", m->v.exc_f0);
    if (!(m->v.exc_ramp > 0)) return fmu_error(inst, "exc_ramp = %g s must be > 0", m->v.exc_ramp);
    for (i = 0; i < NJ; i++) {
        amp[i] = 0.0;
        for (k = 0; k < TG_NHARM; k++) amp[i] += fabs(m->v.exc_a[i * TG_NHARM + k]) + fabs(m->v.exc_b[i * TG_NHARM + k]);
    }
    return check_limits(inst, m->v.q_A, "excitation (q_A +- sum |exc_a| + |exc_b|)", amp);
}

/** fmi2ExitInitializationMode: checks the parameters of the selected mode and prepares it. */
static fmi2Status model_initialize(FMUInstance *inst, void *mem, double t0)
{
    Model *m = (Model *)mem;
    fmu_grid_init(&m->s.grid, t0, 0.0); /* the grid step is the master's first communication step */
    switch (m->v.mode) {
    case 1:
        if (!(m->v.T_move > 0)) return fmu_error(inst, "T_move = %g s must be > 0", m->v.T_move);
        if (m->v.ptp_order != 7 && m->v.ptp_order != 9)
            return fmu_error(inst, "ptp_order = %d: must be 7 or 9", m->v.ptp_order);
        if (check_limits(inst, m->v.q_A, "q_A", NULL) != fmi2OK) return fmi2Error;
        return check_limits(inst, m->v.q_B, "q_B", NULL);
    case 2:
        return cp_initialize(inst, m);
    case 3: {
        const int j = m->v.step_joint - 1;
        double q[NJ];
        if (j < 0 || j >= NJ) return fmu_error(inst, "step_joint = %d: must be 1..6", m->v.step_joint);
        if (!(m->v.n_G[j] > 0)) return fmu_error(inst, "n_G[%d] = %g: gear ratio must be in (0, 1]", j + 1, m->v.n_G[j]);
        if (check_limits(inst, m->v.q_A, "q_A", NULL) != fmi2OK) return fmi2Error;
        memcpy(q, m->v.q_A, sizeof q);
        q[j] += m->v.n_G[j] * m->v.step_velocity * m->v.step_duration;
        return check_limits(inst, q, "velocity step (q_A + n_G step_velocity step_duration)", NULL);
    }
    case 4:
        return excitation_initialize(inst, m);
    default:
        return fmu_error(inst, "mode = %d: must be 1 (PTP), 2 (CP), 3 (velocity step) or 4 (excitation)", m->v.mode);
    }
}

/* ---------------------------------------------------------------- stepping and outputs */

/**
 * fmi2DoStep: nothing to integrate; the outputs are those of the new communication point t + h,
 * snapped to the grid: the time is computed from the grid index, never from the master's t, so
 * segment switching does not depend on how the master counts time.
 */
static fmi2Status model_do_step(FMUInstance *inst, void *mem, double t, double h)
{
    Model *m = (Model *)mem;
    long long k;
    if (fmu_grid_step(inst, &m->s.grid, t, h, "the communication grid step", &k) != fmi2OK) return fmi2Error;
    m->s.grid.n += k;
    return fmi2OK;
}

/**
 * Checks a restored state (ModelInfo.validate_state; the framework has checked every variable,
 * step_joint and mode included, against its table row). Initialised: the clock is finite and
 * ordered (fmu_grid_check), and initialising a copy again from its parameters (the same checks as
 * fmi2ExitInitializationMode: joint limits, the whole CP path) succeeds and gives exactly the
 * CP corners, arm configuration and edge time the state holds; the grid passes fmu_grid_check.
 */
static fmi2Status model_validate_state(FMUInstance *inst, const void *mem, int phase)
{
    const Model *m = (const Model *)mem;
    Model g;
    if (phase != FMU_STEP_COMPLETE && phase != FMU_TERMINATED) return fmi2OK;
    if (fmu_grid_check(inst, &m->s.grid, 0.0) != fmi2OK) return fmi2Error;
    g = *m;
    if (model_initialize(inst, &g, m->s.grid.t0) != fmi2OK) return fmi2Error;
    if (m->v.mode == 2 && (memcmp(&g.s.arm, &m->s.arm, sizeof g.s.arm) != 0 ||
                           memcmp(g.s.corner, m->s.corner, sizeof g.s.corner) != 0 || g.s.T_edge != m->s.T_edge))
        return fmu_error(inst, "restored state: the CP square data differ from those of the parameters");
    return fmi2OK;
}

/** Computes the references at the current communication point and the tip by forward kinematics. */
static fmi2Status model_update_outputs(FMUInstance *inst, void *mem)
{
    Model *m = (Model *)mem;
    const double tau = fmu_grid_span(&m->s.grid, m->s.grid.n); /* time since t0 of grid point n (s) */
    Reference r;
    int i;
    switch (m->v.mode) {
    case 1:
        ptp_reference(m, tau, &r);
        break;
    case 2: {
        TGIKInfo info;
        const int st = cp_reference(m, tau, &r, &info);
        if (st != TG_IK_OK)
            return fmu_error(inst, "t = %.6f s: the CP inverse kinematics failed (status %d)",
                             fmu_grid_time(&m->s.grid, m->s.grid.n), st);
        break;
    }
    case 3:
        step_reference(m, tau, &r);
        break;
    default:
        excitation_reference(m, tau, &r);
        break;
    }
    for (i = 0; i < NJ; i++) {
        m->v.q_ref[i] = r.d[0][i];
        m->v.qd_ref[i] = r.d[1][i];
        m->v.qdd_ref[i] = r.d[2][i];
        m->v.qddd_ref[i] = r.d[3][i];
        m->v.qdddd_ref[i] = r.d[4][i];
    }
    m->v.segment = r.segment;
    m->v.t_ref = fmu_grid_time(&m->s.grid, m->s.grid.n);
    rm_tip(m->v.q_ref, m->v.qd_ref, m->v.qdd_ref, m->v.tcp, m->v.p_ref, m->v.v_ref, m->v.a_ref);
    return fmi2OK;
}

const ModelInfo MODEL_INFO = {
    "TrajectoryGenerator",
    "Link-side joint references of the TV800 (Oaki; SPEC section 5) up to the 4th derivative, from the "
    "communication-point time only: PTP reciprocal motion q_A <-> q_B with a 7th/9th-order rest-to-rest polynomial "
    "(Fig. 8, default), a CP square with the tool vertical-down by the analytic inverse kinematics of the "
    "spherical-wrist arm (Fig. 11), a motor-velocity step (identification) and a Fourier excitation "
    "(identification). p_ref is the forward kinematics of q_ref with the plant's tool centre point.",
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
    TG_MAX_STEP,
    model_validate_state,
};
