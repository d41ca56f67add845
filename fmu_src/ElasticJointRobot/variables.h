/*
 * variables.h — the variable table of ElasticJointRobot, the one place its variables are declared.
 * Rows: S(type, name, causality, variability, initial, unit, min, max, description) for scalars,
 *       A(type, name, n, causality, ...) for arrays name[1]..name[n]. Value references follow the
 * row order; start values are set in model.c (model_set_defaults) and written to the XML from there.
 * Every parameter and input has a finite, realistic [min, max] (gen_model_description refuses a row
 * without one): fmi2SetXXX enforces it, and so does every restored FMU state.
 */
#ifndef ELASTIC_JOINT_ROBOT_VARIABLES_H
#define ELASTIC_JOINT_ROBOT_VARIABLES_H

#include "model_parameters.h"
#include "timing_stamps.h"


#define ELASTIC_JOINT_ROBOT_VARIABLES(S, A)                                                              \
    /* ---- inputs */                                                                                     \
    A(Real, u, 6, input, continuous, none, "V", -1e6, 1e6, "motor current reference u (eq. 1)")   \
    A(Boolean, brake, 6, input, discrete, none, "", 0, 1, "brake: true locks the motor of the joint")     \
    A(Real, tau_dist, 6, input, continuous, none, "N.m", -1e6, 1e6,                                \
      "external disturbance torque on the link side of the joint (added to eq. 2)")                      \
    /* ---- outputs */                                                                                    \
    A(Real, theta_M, 6, output, continuous, calculated, "rad", -FMU_INF, FMU_INF,                          \
      "motor angle theta_M (encoder; quantised if encoder_counts > 0)")                                   \
    A(Real, omega_M, 6, output, continuous, calculated, "rad/s", -FMU_INF, FMU_INF, "motor angular velocity") \
    A(Real, theta_L, 6, output, continuous, calculated, "rad", -FMU_INF, FMU_INF,                          \
      "link angle theta_L (monitoring only: a controller must not use it)")                              \
    A(Real, omega_L, 6, output, continuous, calculated, "rad/s", -FMU_INF, FMU_INF,                        \
      "link angular velocity (monitoring only)")                                                          \
    A(Real, torsion, 6, output, continuous, calculated, "rad", -FMU_INF, FMU_INF,                          \
      "gear torsion n_G theta_M - theta_L (link side)")                                                   \
    A(Real, tau_G, 6, output, continuous, calculated, "N.m", -FMU_INF, FMU_INF,                            \
      "gear torque tau_G = K_G torsion + D_G d(torsion)/dt (link side)")                                  \
    A(Real, p_tip, 3, output, continuous, calculated, "m", -FMU_INF, FMU_INF,                              \
      "tool centre point position in the floor frame (z0 up, origin under joint 1)")                      \
    A(Real, v_tip, 3, output, continuous, calculated, "m/s", -FMU_INF, FMU_INF, "tool centre point velocity") \
    A(Real, a_tip, 3, output, continuous, calculated, "m/s2", -FMU_INF, FMU_INF,                           \
      "tool centre point acceleration (the paper's accelerometer; monitoring only)")                      \
    A(Real, p_motor_tip, 3, output, continuous, calculated, "m", -FMU_INF, FMU_INF,                        \
      "virtual-motor tip position: forward kinematics of n_G theta_M")                                    \
    A(Boolean, motor_stuck, 6, output, discrete, calculated, "", 0, 1,                                    \
      "true while the motor is held at rest by Coulomb friction (stick) or its brake")                    \
    /* ---- model parameters: base inertial parameters of M_L, c_L, g_L (Table names) and joints */ \
    TV800_MODEL_PARAMETERS(S, A, "") \
    A(Real, q0, 6, parameter, fixed, exact, "rad", -7, 7,                                      \
      "initial joint position as the motors see it: theta_M(0) = q0 / n_G (links start sagged at rest)")  \
    A(Real, tcp, 3, parameter, fixed, exact, "m", -2, 2,                                       \
      "tool centre point in frame 6 (default: flange centre, 0.085 m along z6)")                          \
    S(Real, gravity, parameter, fixed, exact, "m/s2", 0, 100, "gravity acceleration (acts along -z0)")    \
    S(Integer, n_substeps, parameter, fixed, exact, "", 1, 1000,                                          \
      "internal RK4 sub-steps per communication step")                                                    \
    S(Integer, friction_model, parameter, fixed, exact, "", 1, 2,                                          \
      "Coulomb friction: 1 stick-slip with exact stop events (default), 2 smooth f_M tanh(omega/omega_c)") \
    S(Real, omega_c, parameter, fixed, exact, "rad/s", 1e-9, 1e3,                                      \
      "velocity scale of the smooth friction model (friction_model = 2; stiff: use n_substeps >= 32)")                                 \
    S(Integer, encoder_counts, parameter, fixed, exact, "", 0, 1073741824,                                 \
      "encoder counts per motor revolution (0: no quantisation)")                                         \
    S(Real, omega_M_max, parameter, fixed, exact, "rad/s", 1e-3, 1e7,                                     \
      "motor speed beyond which the simulation is declared diverged (error)")                             \
    S(Real, omega_L_max, parameter, fixed, exact, "rad/s", 1e-3, 1e5,                                     \
      "link speed beyond which the simulation is declared diverged (error)")                              \
    S(Boolean, check_workspace, parameter, fixed, exact, "", 0, 1,                                         \
      "at initialisation, refuse link parameters whose M_L is not positive definite on a posture grid")   \
    /* ---- timing stamps (after the existing rows, so their value references stay) */                     \
    S(Real, u_stamp, input, continuous, none, "s", TV800_NO_STAMP, TV800_STAMP_MAX,                         \
      "time stamp of the command u (the controller's u_stamp output); echoed as u_stamp_applied after the " \
      "step that holds it (s; -1e9: none)")                                                               \
    S(Real, t_meas, output, continuous, calculated, "s", -FMU_INF, FMU_INF,                                \
      "time of the measurement outputs theta_M, omega_M: the communication point they belong to (s)")      \
    S(Real, u_stamp_applied, output, continuous, calculated, "s", -FMU_INF, FMU_INF,                       \
      "the u_stamp input held over the last step [t_meas - h, t_meas]: tells the controller when its "     \
      "command acted (s; -1e9 before the first step)") \
    /* ---- the tip accelerometer (defaults: ADXL355, docs/tip_monitor.md); rows appended last */           \
    A(Real, acc_mount, 3, parameter, fixed, exact, "m", -2, 2,                                           \
      "accelerometer origin in frame 6 (default: the payload centre, 0.1438 m along z6)")                \
    A(Real, acc_rpy, 3, parameter, fixed, exact, "rad", -7, 7,                                           \
      "accelerometer orientation in frame 6: roll, pitch, yaw (R = Rz Ry Rx; 0: axes along frame 6)")    \
    S(Real, acc_noise_psd, parameter, fixed, exact, "m2/s3", 0, 1,                                       \
      "accelerometer white-noise PSD (noise density squared; ADXL355: (22.5 ug/sqrt(Hz))^2; 0: no noise)") \
    A(Real, acc_bias, 3, parameter, fixed, exact, "m/s2", -50, 50,                                       \
      "accelerometer bias (zero-g offset) per axis of its frame")                                        \
    A(Real, acc_scale_error, 3, parameter, fixed, exact, "", -0.5, 0.5,                                  \
      "accelerometer relative scale-factor error per axis (measured = (1 + error) true)")                \
    S(Real, acc_bandwidth, parameter, fixed, exact, "Hz", 0.1, 1e6,                                      \
      "accelerometer first-order low-pass corner (ADXL355 at 4 kHz ODR: ODR/4 = 1 kHz)")                 \
    S(Real, acc_range, parameter, fixed, exact, "m/s2", 1e-3, 1e4,                                       \
      "accelerometer full scale: each axis is clipped to +-acc_range")                                   \
    S(Real, acc_lsb, parameter, fixed, exact, "m/s2", 0, 1,                                              \
      "accelerometer ADC quantum (0: no quantisation)")                                                  \
    S(Integer, acc_seed, parameter, fixed, exact, "", 0, 2147483647,                                     \
      "seed of the accelerometer noise (counter-based: sample n of a seed is the same in every run)")    \
    A(Real, acc, 3, output, continuous, calculated, "m/s2", -FMU_INF, FMU_INF,                           \
      "accelerometer signal: specific force (incl. gravity) at acc_mount in its own frame, sampled at each step") \
    A(Real, p_acc, 3, output, continuous, calculated, "m", -FMU_INF, FMU_INF,                            \
      "accelerometer origin acc_mount in the floor frame (the true point it measures; monitoring only)")

#endif /* ELASTIC_JOINT_ROBOT_VARIABLES_H */
