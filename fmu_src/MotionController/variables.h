/*
 * variables.h — the variable table of MotionController, the one place its variables are declared.
 * Rows: S(type, name, causality, variability, initial, unit, min, max, description) for scalars,
 *       A(type, name, n, causality, ...) for arrays name[1]..name[n]. Value references follow the
 * row order; start values are set in model.c (model_set_defaults) and written to the XML from there.
 * Every parameter and input has a finite, realistic [min, max] (gen_model_description refuses a row
 * without one): fmi2SetXXX enforces it, and so does every restored FMU state.
 *
 * The controller's own copy of the model parameters (used by the observer, eqs. 8-10, and the
 * rigid-joint feedforward, eq. 12) carries the plant's names (ElasticJointRobot/variables.h), so
 * one parameter set (.ssv) binds to both; its defaults are the nominal plant set ("ideal model").
 */
#ifndef MOTION_CONTROLLER_VARIABLES_H
#define MOTION_CONTROLLER_VARIABLES_H

#include "model_parameters.h"
#include "timing_stamps.h"

/** Link-side output of the controller (outputs are held over [t, t + Ts) after the sample at t). */
#define MC_OUT(A, name, unit, what) A(Real, name, 6, output, continuous, calculated, unit, -FMU_INF, FMU_INF, what)

#define MOTION_CONTROLLER_VARIABLES(S, A)                                                                 \
    /* ---- inputs: references from the trajectory generator (link side) and the encoder */             \
    A(Real, q_ref, 6, input, continuous, none, "rad", -100, 100,                                   \
      "link angle reference theta_LR (rad)")                                                              \
    A(Real, qd_ref, 6, input, continuous, none, "rad/s", -1e4, 1e4,                                \
      "link angular velocity reference (rad/s)")                                                          \
    A(Real, qdd_ref, 6, input, continuous, none, "rad/s2", -1e7, 1e7,                              \
      "link angular acceleration reference (rad/s2; rigid-joint feedforward, eq. 12)")                    \
    A(Real, qddd_ref, 6, input, continuous, none, "rad/s3", -1e10, 1e10,                             \
      "link jerk reference (rad/s3; elastic-joint feedforward)")               \
    A(Real, qdddd_ref, 6, input, continuous, none, "rad/s4", -1e14, 1e14,                            \
      "link snap reference (rad/s4; elastic-joint feedforward)")               \
    A(Real, theta_M, 6, input, continuous, none, "rad", -1e6, 1e6,                                 \
      "measured motor angle theta_M (encoder, rad)")                                                      \
    A(Real, omega_M, 6, input, continuous, none, "rad/s", -1e7, 1e7,                               \
      "measured motor velocity (rad/s); used only if use_omega_M, else the backward difference of theta_M") \
    /* ---- outputs (the command computed from the inputs sampled at t, held over [t, t + Ts)) */         \
    MC_OUT(A, u, "V", "motor current reference u sent to the drives: u_servo + tau_TVFB + tau_FF, "        \
           "joint 5 low-pass filtered, then saturated at u_max (V)")                                      \
    MC_OUT(A, theta_L_hat, "rad", "observer estimate of the link angle at the sample (eq. 9; rad)")       \
    MC_OUT(A, omega_L_hat, "rad/s", "observer estimate of the link angular velocity (eq. 9; rad/s)")      \
    MC_OUT(A, omega_M_hat, "rad/s", "observer estimate of the motor angular velocity (eq. 8; rad/s)")     \
    MC_OUT(A, theta_M_hat, "rad", "observer estimate of the motor angle (eq. 8; rad)")                    \
    MC_OUT(A, tau_TVFB, "V", "torsion-angular-velocity feedback, eq. 11 (V; 0 if enable_TVFB is false)")   \
    MC_OUT(A, tau_FF, "V", "total feedforward tau_FF1 + tau_FF2, eq. 12 (V)")                              \
    MC_OUT(A, tau_FF1, "V", "feedforward of the PI delay K_PV [th'_MR + t_IV^-1 int th'_MR dt], eq. 12 (V)") \
    MC_OUT(A, tau_FF2, "V", "rigid-joint-model feedforward, eqs. 3-5 and 12 (V)")                          \
    MC_OUT(A, u_servo, "V", "FF-I-P velocity servo command, eq. 6 (V)")                                    \
    MC_OUT(A, u_raw, "V", "u_servo + tau_TVFB + tau_FF before the joint-5 filter and the saturation (V)")  \
    MC_OUT(A, tau_obs, "V", "observer input tau = K_PV [e + t_IV^-1 int e dt] + u, eq. 10 (V)")            \
    MC_OUT(A, theta_MR, "rad", "motor angle reference at the sample: q_ref / n_G, with the static deflection compensation, or (q_ref + delta) / n_G with the elastic FF (rad)") \
    MC_OUT(A, omega_MR, "rad/s", "motor angular velocity reference d(theta_MR)/dt at the sample (rad/s)")               \
    MC_OUT(A, omega_M_meas, "rad/s", "motor velocity used by servo and observer: backward difference of "  \
           "theta_M, or the omega_M input (rad/s)")                                                        \
    /* ---- control law parameters (Table 2) */                                                           \
    S(Real, Ts, parameter, fixed, exact, "s", 1e-6, 1,                                                  \
      "control interval Ts (s); a communication step must be a whole multiple of it")                     \
    A(Real, k_PP, 6, parameter, fixed, exact, "1/s", 0, 1e5, "position loop gain k_PP (eq. 6; 1/s)")    \
    A(Real, k_FV, 6, parameter, fixed, exact, "", 0, 100,                                              \
      "feedforward gain of the velocity reference in the FF-I-P loop k_FV (eq. 6)")                       \
    A(Real, t_IV, 6, parameter, fixed, exact, "s", 1e-5, 1e3,                                             \
      "integral time constant of the velocity loop t_IV (eqs. 6, 10, 12; s, > 0)")                         \
    A(Real, k_PV, 6, parameter, fixed, exact, "V.s/rad", 0, 1e4,                                       \
      "proportional velocity gain k_PV (eqs. 6, 10, 12; V s/rad)")                                        \
    A(Real, k_TV, 6, parameter, fixed, exact, "V.s/rad", -1e4, 1e4,                                \
      "torsion-angular-velocity feedback gain k_TV (eq. 11; V s/rad)")                                     \
    S(Boolean, enable_TVFB, parameter, fixed, exact, "", 0, 1, "add the TVFB tau_TVFB (eq. 11) to u")      \
    S(Boolean, enable_FF, parameter, fixed, exact, "", 0, 1,                                               \
      "add the feedforward (eq. 12) to u (the terms selected by enable_FF1, enable_FF2)")                  \
    S(Boolean, enable_FF1, parameter, fixed, exact, "", 0, 1,                                              \
      "feedforward term tau_FF1 (PI delay compensation), if enable_FF")                                   \
    S(Boolean, enable_FF2, parameter, fixed, exact, "", 0, 1,                                              \
      "feedforward term tau_FF2 (rigid-joint inverse dynamics), if enable_FF")                            \
    S(Real, lpf5_fc, parameter, fixed, exact, "Hz", 0, 1e5,                                            \
      "cut-off of the first-order low-pass filter on joint 5's command and observer input (Hz; 0: off)")  \
    S(Boolean, lpf5_in_observer, parameter, fixed, exact, "", 0, 1,                                        \
      "the joint-5 filter also acts on the observer's PI correction (the paper: the filter is in the "     \
      "observer's joint-5 current reference)")                                                            \
    A(Real, u_max, 6, parameter, fixed, exact, "V", 0, 1e6,                                            \
      "saturation of the motor command |u| <= u_max (V; default: effectively none)")                      \
    S(Boolean, deflection_compensation, parameter, fixed, exact, "", 0, 1,                                 \
      "static deflection compensation theta_MR = (q_ref + K_G^-1 g_L(q_ref)) / n_G (SPEC 4.6)")            \
    S(Boolean, use_omega_M, parameter, fixed, exact, "", 0, 1,                                             \
      "use the omega_M input as motor velocity instead of the backward difference of theta_M")            \
    /* ---- observer options (eqs. 8-10) */                                                               \
    S(Boolean, observer_gravity, parameter, fixed, exact, "", 0, 1,                                        \
      "include g_L in the observer's link equation (9) (false: the paper's printed form)")                \
    S(Integer, observer_substeps, parameter, fixed, exact, "", 1, 1000,                                   \
      "RK4 sub-steps of the observer per control interval Ts")                                            \
    S(Integer, observer_friction, parameter, fixed, exact, "", 0, 2,                                       \
      "observer's motor Coulomb friction: 0 none, 1 stick-slip with stop events (default), "               \
      "2 smooth f_M tanh(omega/observer_omega_c)")                                                        \
    S(Real, observer_omega_c, parameter, fixed, exact, "rad/s", 1e-9, 1e3,                             \
      "velocity scale of the observer's smooth friction (observer_friction = 2; rad/s)")                  \
    S(Real, omega_M_max, parameter, fixed, exact, "rad/s", 1e-3, 1e7,                                     \
      "observer motor speed beyond which the observer is declared diverged (error; rad/s)")               \
    S(Real, omega_L_max, parameter, fixed, exact, "rad/s", 1e-3, 1e5,                                     \
      "observer link speed beyond which the observer is declared diverged (error; rad/s)")                \
    S(Boolean, check_workspace, parameter, fixed, exact, "", 0, 1,                                         \
      "at initialisation, refuse link parameters whose M_L is not positive definite on a posture grid")   \
    /* ---- the controller's model: base inertial parameters (plant names) and joints */ \
    TV800_MODEL_PARAMETERS(S, A, "model ") \
    S(Real, gravity, parameter, fixed, exact, "m/s2", 0, 100,                                              \
      "model gravity acceleration (acts along -z0; feedforward, deflection compensation, observer)")      \
    /* ---- elastic-joint feedforward (after the existing rows, so their value references stay) */ \
    S(Integer, ff_model, parameter, fixed, exact, "", 0, 1,                                                \
      "feedforward model: 0 rigid joints (the paper's eq. 12, default), 1 elastic joints (gear deflection " \
      "inverted along q_ref: th_MR = (q_ref + delta) / n_G and the motor torque that drives it)")          \
    S(Real, ref_lead, parameter, fixed, exact, "", -16, 16,                                                \
      "FF timing where the t_ref input is not connected: control intervals by which the q_ref inputs lead the " \
      "measurement (1: Gauss-Seidel with the trajectory stepped first, the default; 0: Jacobi)")            \
    S(Real, u_delay, parameter, fixed, exact, "", 0, 16,                                                   \
      "FF and observer timing where the u_stamp_applied input is not connected: control intervals from the " \
      "measurement to the start of the interval over which its command acts (0: Gauss-Seidel, plant stepped " \
      "after the controller, the default; 1: Jacobi)")                                                    \
    MC_OUT(A, delta_ref, "rad", "gear deflection reference delta = n_G th_MR - q_ref at the sample (elastic FF; " \
           "0 with the rigid FF)")                                                                        \
    /* ---- timing stamps and the soft start (after the existing rows, so their value references stay) */   \
    S(Real, t_ref, input, continuous, none, "s", TV800_NO_STAMP, TV800_STAMP_MAX,                          \
      "time stamp of the reference inputs (the trajectory generator's t_ref; -1e9: not connected, ref_lead " \
      "is used)")                                                                                         \
    S(Real, t_meas, input, continuous, none, "s", TV800_NO_STAMP, TV800_STAMP_MAX,                         \
      "time of the theta_M input (the plant's t_meas; -1e9: not connected, the sample time is used)")      \
    S(Real, u_stamp_applied, input, continuous, none, "s", TV800_NO_STAMP, TV800_STAMP_MAX,                \
      "stamp of the command the plant held over its last step (the plant's u_stamp_applied; -1e9: not "    \
      "connected, u_delay is used)")                                                                      \
    S(Real, u_stamp, output, continuous, calculated, "s", -FMU_INF, FMU_INF,                               \
      "time stamp of u: the measurement time of the sample it was computed from (s; to the plant's u_stamp)") \
    S(Real, ref_lead_used, output, continuous, calculated, "", -FMU_INF, FMU_INF,                          \
      "control intervals by which the references led the measurement at the last sample: from the stamps, " \
      "else ref_lead")                                                                                     \
    S(Real, u_delay_used, output, continuous, calculated, "", -FMU_INF, FMU_INF,                           \
      "control intervals from the measurement to the interval over which the last sample's command acts: "  \
      "from the stamps, else u_delay")                                                                    \
    S(Real, soft_start, parameter, fixed, exact, "s", 0, 100,                                              \
      "elastic FF: the link reference starts at the rest posture measured at initialisation and blends "   \
      "into q_ref over this time by a 9th-order smoothstep (s; 0: off, the servo pulls to q_ref at once)")  \
    S(Boolean, release_windup, parameter, fixed, exact, "", 0, 1,                                          \
      "elastic FF: when a motor's reference starts to move from a friction-stuck rest, release the torque " \
      "the servo integral wound up against static friction since the motor stopped")

#endif /* MOTION_CONTROLLER_VARIABLES_H */
