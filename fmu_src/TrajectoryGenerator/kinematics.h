/*
 * kinematics.h — TV800 kinematics for the trajectory generator: the chain of Khalil–Kleinfinger
 * frames, the geometric Jacobian of the tool centre point and its bias acceleration, and the
 * analytic inverse kinematics of the spherical-wrist arm evaluated on Taylor series (so that it
 * returns the joint angles together with their analytic time derivatives up to the 4th).
 *
 * Frames (docs/reference/tv800_geometry.md): T(j-1, j) = Rz(gamma) Tz(b) Rx(alpha) Tx(d)
 * Rz(q_j) Tz(r), the floor frame is frame 0 lowered by TG_BASE_HEIGHT along z0. Conventions: all
 * vectors in the floor frame; lengths m, angles rad; 3x3 rotations and 6x6 matrices row-major.
 *
 * Closed-form inverse kinematics (derived from the table; beta = atan2(a3, r4), l = hypot(a3, r4)):
 *   wrist centre  w = p - (0, 0, TG_BASE_HEIGHT) - R06 tcp   (origin of frames 4, 5, 6);
 *   in frame 1 it lies in the x1-z1 plane at x = d2 + d3 sin q2 + l sin(q2 + q3 - beta),
 *                                             z = d3 cos q2 + l cos(q2 + q3 - beta);
 *   q1 = atan2(wy, wx) (front, x > 0) or atan2(-wy, -wx) (back, x < 0);
 *   phi = q3 - beta: cos phi = (x'^2 + z^2 - d3^2 - l^2) / (2 d3 l), x' = x - d2, phi > 0 elbow up;
 *   q2 = atan2(x', z) - atan2(l sin phi, d3 + l cos phi);
 *   R03 = Rz(q1) Rx(-pi/2) Rz(q2 + q3 - pi/2) and R36 = C34 Rz(q4) Ry(-q5) Rz(q6),
 *   C34 = Rz(-pi/2) Rx(-pi/2): with W = C34^T R03^T R06 (a ZYZ Euler set),
 *   q5 = atan2(sigma sqrt(W13^2 + W23^2), W33), q4 = atan2(-sigma W23, -sigma W13),
 *   q6 = atan2(-sigma W32, sigma W31), sigma = +1 (q5 > 0) or -1 (wrist flipped).
 * Singularities: the wrist centre on the joint-1 axis (shoulder), sin phi = 0 (arm stretched or
 * folded: elbow), sin q5 = 0 (wrist).
 */
#ifndef TG_KINEMATICS_H
#define TG_KINEMATICS_H

#include "nominal_parameters_gen.h"
#include "taylor.h"

/** Number of joints. */
#define TG_NJ 6
/** Height of frame 0 above the floor (m); generated from python/ejcosim/model/geometry.py. */
#define TG_BASE_HEIGHT TV800_BASE_HEIGHT
/** Shoulder offset d2 (m), upper arm d3 (m), forearm offset d4 = a3 (m), forearm r4 (m),
 *  generated from python/ejcosim/model/geometry.py (the one home of the geometry). */
#define TG_D2 TV800_D2
#define TG_D3 TV800_D3
#define TG_A3 TV800_A3
#define TG_R4 TV800_R4

/** Inverse-kinematics configuration and tool (constant along a path). */
typedef struct TGArmConfig {
    double tcp[3];   /**< tool centre point in frame 6 (m) */
    double R06[9];   /**< tool orientation: rotation of frame 6 in the floor frame (row-major) */
    int back;        /**< 1: wrist centre behind the joint-1 axis (q1 = atan2(-wy, -wx)); 0: front */
    int elbow_down;  /**< 1: phi = q3 - beta < 0; 0: phi > 0 (elbow up in the front configuration) */
    int wrist_flip;  /**< 1: q5 < 0; 0: q5 > 0 */
    double near[TG_NJ]; /**< angles q1, q4, q6 (and q2) are taken within pi of these values (rad) */
} TGArmConfig;

/** Result codes of the inverse kinematics. */
typedef enum {
    TG_IK_OK = 0,          /**< solved */
    TG_IK_SHOULDER = 1,    /**< the wrist centre is (numerically) on the joint-1 axis */
    TG_IK_REACH = 2,       /**< the wrist centre is out of reach: |cos phi| >= 1 */
    TG_IK_WRIST = 3        /**< sin q5 = 0: the tool axis is aligned with the forearm */
} TGIKStatus;

/** Singularity measures of an inverse-kinematics solution (for the refusal messages). */
typedef struct TGIKInfo {
    double r_axis;     /**< distance of the wrist centre from the joint-1 axis (m) */
    double reach;      /**< distance from the shoulder (joint-2 axis) to the wrist centre (m) */
    double cos_phi;    /**< cos(q3 - beta): |.| < 1 inside the reachable shell */
    double sin_phi;    /**< sin(q3 - beta): 0 with the arm stretched or folded (elbow singularity) */
    double sin_q5;     /**< sin q5: 0 at the wrist singularity */
} TGIKInfo;

/**
 * Analytic inverse kinematics on Taylor series in time.
 *   cfg  configuration and tool; p[3] the tool-centre-point position in the floor frame as Taylor
 *        series (m, m/s, ...), the orientation cfg->R06 being constant;
 *   out q[6]: the joint angles as Taylor series (rad, rad/s, ... : q_i^(k) = k! q[i].c[k]);
 *   out info (may be NULL): singularity measures at the expansion point.
 * Returns TG_IK_OK, or the reason why no solution exists (q then undefined).
 */
TGIKStatus tg_ik(const TGArmConfig *cfg, const Tay p[3], Tay q[TG_NJ], TGIKInfo *info);

/** The frames of the chain at one posture (floor frame). */
typedef struct TGChain {
    double R[TG_NJ][9]; /**< rotation of frame j + 1 = 1…6 (row-major); its third column is joint axis z_j+1 */
    double o[TG_NJ][3]; /**< origin of frame j + 1 (m) */
    double p[3];        /**< tool centre point (m) */
} TGChain;

/** Frames of the chain for joint angles q[6] (rad) and tcp[3] (m, in frame 6), into ch. */
void tg_chain(const double q[TG_NJ], const double tcp[3], TGChain *ch);

/**
 * Geometric Jacobian of the tool centre point from the frames ch: out J[36], rows 0-2 linear
 * velocity of the tool centre point (m/s per rad/s), rows 3-5 angular velocity of frame 6
 * (rad/s per rad/s), row-major: column j is (z_j x (p - o_j), z_j).
 */
void tg_jacobian(const TGChain *ch, double J[36]);

/**
 * Bias acceleration Jdot qd: the tool-centre-point linear acceleration (m/s^2, entries 0-2) and the
 * angular acceleration of frame 6 (rad/s^2, entries 3-5) for joint velocities qd[6] (rad/s) and
 * zero joint accelerations, by the outward velocity/acceleration recursion along the frames ch.
 */
void tg_bias_acceleration(const TGChain *ch, const double qd[TG_NJ], double bias[6]);

#endif /* TG_KINEMATICS_H */
