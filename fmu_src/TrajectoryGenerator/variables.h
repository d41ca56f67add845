/*
 * variables.h — the variable table of TrajectoryGenerator, the one place its variables are declared.
 * Rows: S(type, name, causality, variability, initial, unit, min, max, description) for scalars,
 *       A(type, name, n, causality, ...) for arrays name[1]..name[n]. Value references follow the
 * row order; start values are set in model.c (model_set_defaults) and written to the XML from there.
 * Every parameter has a finite, realistic [min, max] (gen_model_description refuses a row without
 * one): fmi2SetXXX enforces it, and so does every restored FMU state.
 * No inputs: the references are functions of the communication-point time and the parameters.
 */
#ifndef TRAJECTORY_GENERATOR_VARIABLES_H
#define TRAJECTORY_GENERATOR_VARIABLES_H

/** Number of Fourier harmonics per joint of the excitation (mode 4). */
#define TG_NHARM 5

/** A fixed parameter row (scalar). */
#define TG_P(S, type, name, unit, lo, hi, what) S(type, name, parameter, fixed, exact, unit, lo, hi, what)
/** A fixed parameter row (array of n). */
#define TG_PA(A, type, name, n, unit, lo, hi, what) A(type, name, n, parameter, fixed, exact, unit, lo, hi, what)
/** A continuous Real output array row. */
#define TG_OUT(A, name, n, unit, what) A(Real, name, n, output, continuous, calculated, unit, -FMU_INF, FMU_INF, what)

#define TRAJECTORY_GENERATOR_VARIABLES(S, A)                                                                   \
    /* ---- outputs: the references at the current communication point */                                    \
    TG_OUT(A, q_ref, 6, "rad", "link-side joint angle reference")                                             \
    TG_OUT(A, qd_ref, 6, "rad/s", "link-side joint velocity reference")                                       \
    TG_OUT(A, qdd_ref, 6, "rad/s2", "link-side joint acceleration reference")                                 \
    TG_OUT(A, qddd_ref, 6, "rad/s3", "link-side joint jerk reference (3rd derivative)")                       \
    TG_OUT(A, qdddd_ref, 6, "rad/s4", "link-side joint snap reference (4th derivative)")                      \
    TG_OUT(A, p_ref, 3, "m",                                                                                   \
           "reference tool-centre-point position in the floor frame: forward kinematics of q_ref with tcp")   \
    TG_OUT(A, v_ref, 3, "m/s", "reference tool-centre-point velocity J(q_ref) qd_ref (floor frame)")          \
    TG_OUT(A, a_ref, 3, "m/s2", "reference tool-centre-point acceleration J qdd_ref + Jdot qd_ref")           \
    S(Integer, segment, output, discrete, calculated, "", -FMU_INF, FMU_INF,                                  \
      "current segment. PTP: 0 initial hold, 1 move A->B, 2 dwell at B, 3 move B->A, 4 dwell at A, "          \
      "5 finished (n_cycles done). CP: 0 initial hold at P1, 1..4 edge P1->P2 .. P4->P1 (with the dwell at "  \
      "its end corner), 5 finished at P1. Step: 0 before, 1 during, 2 after the step. Excitation: 0 "         \
      "initial hold, 1 fade-in ramp, 2 full excitation")                                                       \
    /* ---- general */                                                                                         \
    TG_P(S, Integer, mode, "", 1, 4,                                                                           \
         "1 PTP reciprocal motion q_A <-> q_B (Fig. 8, default), 2 CP square (Fig. 11), 3 motor-velocity "    \
         "step on one joint, 4 Fourier excitation around q_A")                                                \
    TG_PA(A, Real, q_A, 6, "rad", -7, 7,                                                           \
          "PTP start/end posture A; hold posture of the velocity step and centre of the excitation")         \
    TG_PA(A, Real, q_B, 6, "rad", -7, 7, "PTP posture B")                                         \
    TG_P(S, Real, t_start, "s", 0, 1e6,                                                                    \
         "initial hold after the start time before the first PTP move, the CP square or the excitation")     \
    TG_PA(A, Real, tcp, 3, "m", -2, 2,                                                             \
          "tool centre point in frame 6 (the plant's default: flange centre, 0.085 m along z6)")              \
    /* ---- PTP (mode 1) */                                                                                    \
    TG_P(S, Real, T_move, "s", 1e-3, 1e4, "duration of each PTP move")                                 \
    TG_P(S, Real, T_dwell, "s", 0, 1e4, "dwell at each end of the PTP motion")                            \
    TG_P(S, Integer, ptp_order, "", 7, 9,                                                                      \
         "order of the rest-to-rest polynomial: 7 (jerk continuous, snap jumps at move start/end) or 9 "      \
         "(snap continuous)")                                                                                 \
    TG_P(S, Integer, n_cycles, "", 0, 1000000000, "PTP cycles A->B->A before holding q_A (0: forever)")       \
    /* ---- CP square (mode 2) */                                                                              \
    TG_P(S, Real, square_side, "m", 1e-4, 10, "side of the CP square")                                \
    TG_PA(A, Real, square_centre, 3, "m", -5, 5,                                                   \
          "centre of the CP square (floor frame); the square is horizontal, the tool vertical-down")          \
    TG_P(S, Real, square_angle, "rad", -100, 100,                                                      \
         "direction of edge P1->P2 about z0 (0: along +X0); corners P1..P4 counter-clockwise seen from above, " \
         "P1 = centre + R(angle) (-s/2, -s/2)")                                                               \
    TG_P(S, Real, tool_yaw, "rad", -100, 100,                                                          \
         "tool orientation about the vertical: x6 = (cos yaw, sin yaw, 0), z6 = -z0")                        \
    TG_P(S, Real, v_path, "m/s", 1e-4, 10, "cruise speed along each edge")                            \
    TG_P(S, Real, T_acc, "s", 1e-4, 100,                                                                      \
         "duration of the acceleration and of the deceleration ramp of each edge (> 0; needs v_path T_acc <= " \
         "square_side); the speed ramp is a 9th-order smoothstep, so position derivatives up to the 5th are " \
         "continuous")                                                                                        \
    TG_P(S, Real, T_corner, "s", 0, 1e4, "dwell at each corner after an edge")                           \
    TG_P(S, Integer, n_laps, "", 1, 1000000000, "laps around the square before holding at P1")               \
    TG_P(S, Boolean, ik_back, "", 0, 1, "IK configuration: wrist centre behind the joint-1 axis (false: front)") \
    TG_P(S, Boolean, ik_elbow_down, "", 0, 1,                                                                  \
         "IK configuration: elbow down, q3 < beta = atan(0.100/0.415) (false: elbow up, q3 > beta)")          \
    TG_P(S, Boolean, ik_wrist_flip, "", 0, 1, "IK configuration: q5 < 0 (false: q5 > 0)")                    \
    TG_P(S, Real, singularity_margin, "", 0, 1,                                                                \
         "the CP path is refused where |sin(q3 - beta)| or |sin q5| falls below this, or the wrist centre "   \
         "comes closer to the joint-1 axis than this times 1 m")                                               \
    /* ---- velocity step (mode 3) */                                                                          \
    TG_P(S, Integer, step_joint, "", 1, 6, "joint of the velocity step (1..6)")                               \
    TG_P(S, Real, step_velocity, "rad/s", -1e4, 1e4,                                                   \
         "motor-side velocity of the step; the link side moves at n_G step_velocity")                        \
    TG_PA(A, Real, n_G, 6, "", 1e-4, 1, "gear ratios n_G = link angle / motor angle")             \
    TG_P(S, Real, step_time, "s", 0, 1e6, "start of the velocity step after the start time")              \
    TG_P(S, Real, step_duration, "s", 0, 1e6, "duration of the velocity step")                            \
    /* ---- excitation (mode 4) */                                                                             \
    TG_P(S, Real, exc_f0, "Hz", 1e-3, 100, "base frequency of the Fourier excitation")                 \
    TG_PA(A, Real, exc_a, 30, "rad", -7, 7,                                                        \
          "sine amplitudes: exc_a[5 (i-1) + k] multiplies sin(2 pi k exc_f0 t) in joint i, k = 1..5")        \
    TG_PA(A, Real, exc_b, 30, "rad", -7, 7,                                                        \
          "cosine amplitudes: exc_b[5 (i-1) + k] multiplies cos(2 pi k exc_f0 t) in joint i, k = 1..5")      \
    TG_P(S, Real, exc_ramp, "s", 1e-3, 1e6,                                                                   \
         "fade-in of the excitation (> 0): q = q_A + w(t) f(t), w a 9th-order smoothstep from 0 to 1")        \
    /* ---- timing (after the existing rows, so their value references stay) */                              \
    S(Real, t_ref, output, continuous, calculated, "s", -FMU_INF, FMU_INF,                                    \
      "time stamp of the references: the communication point q_ref .. a_ref were computed for (s; the "      \
      "controller's t_ref input aligns its feedforward with it in any master)")

#endif /* TRAJECTORY_GENERATOR_VARIABLES_H */
