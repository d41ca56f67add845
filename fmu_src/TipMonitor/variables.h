/*
 * variables.h — the variable table of TipMonitor, the one place its variables are declared.
 * Rows: S(type, name, causality, variability, initial, unit, min, max, description) for scalars,
 *       A(type, name, n, causality, ...) for arrays name[1]..name[n]. Value references follow the
 * row order; start values are set in model.c (model_set_defaults) and written to the XML from there.
 * Every parameter and input has a finite, realistic [min, max]: fmi2SetXXX enforces it, and so does
 * every restored FMU state.
 */
#ifndef TIP_MONITOR_VARIABLES_H
#define TIP_MONITOR_VARIABLES_H

#include "model_parameters.h"

#define TIP_MONITOR_VARIABLES(S, A)                                                                      \
    /* ---- inputs */                                                                                     \
    A(Real, theta_M, 6, input, continuous, none, "rad", -1e6, 1e6, "motor angles theta_M (the encoders)") \
    A(Real, acc, 3, input, continuous, none, "m/s2", -1e4, 1e4,                                           \
      "accelerometer signal: specific force in the sensor's frame (gravity included)")                    \
    /* ---- outputs */                                                                                    \
    A(Real, p_tip_est, 3, output, continuous, calculated, "m", -FMU_INF, FMU_INF,                         \
      "measured tip: complementary-filter estimate of the tool centre point position (floor frame)")      \
    A(Real, v_tip_est, 3, output, continuous, calculated, "m/s", -FMU_INF, FMU_INF,                       \
      "measured tip velocity: complementary-filter estimate (floor frame)")                               \
    A(Real, p_motor_tip, 3, output, continuous, calculated, "m", -FMU_INF, FMU_INF,                       \
      "virtual motor tip: forward kinematics of n_G theta_M at tcp (the paper's dashed line)")            \
    A(Real, p_acc_est, 3, output, continuous, calculated, "m", -FMU_INF, FMU_INF,                         \
      "the filter's estimate of the accelerometer origin's position (floor frame): the point it measures")  \
    A(Real, acc_bias_est, 3, output, continuous, calculated, "m/s2", -FMU_INF, FMU_INF,                   \
      "the filter's estimate of the accelerometer bias, in the sensor's frame")                           \
    /* ---- parameters */                                                                                 \
    TV800_MODEL_PARAMETERS(S, A, "model (the deflection estimate; n_G also the encoder kinematics) ") \
    A(Real, tcp, 3, parameter, fixed, exact, "m", -2, 2, "tool centre point in frame 6 (as the plant's)") \
    A(Real, acc_mount, 3, parameter, fixed, exact, "m", -2, 2,                                            \
      "accelerometer origin in frame 6 (as the plant's acc_mount)")                                       \
    A(Real, acc_rpy, 3, parameter, fixed, exact, "rad", -7, 7,                                            \
      "accelerometer orientation in frame 6: roll, pitch, yaw (as the plant's acc_rpy)")                  \
    S(Real, acc_bandwidth, parameter, fixed, exact, "Hz", 0, 1e6,                                        \
      "the accelerometer's first-order low-pass corner, inverted on its samples (as the plant's; 0: not inverted)") \
    S(Real, gravity, parameter, fixed, exact, "m/s2", 0, 100, "gravity acceleration (acts along -z0)")    \
    S(Real, f_c, parameter, fixed, exact, "Hz", 1e-3, 100,                                                \
      "crossover frequency: the filter's poles are all at -2 pi f_c (encoders below, accelerometer above)") \
    S(Integer, filter_order, parameter, fixed, exact, "", 2, 3,                                           \
      "2: position and velocity; 3: also the accelerometer bias (estimated, in the sensor's frame)")      \
    S(Boolean, init_at_rest, parameter, fixed, exact, "", 0, 1,                                           \
      "the robot is at rest at the first sample: the bias estimate starts at the measured specific force minus gravity") \
    S(Boolean, deflection_model, parameter, fixed, exact, "", 0, 1,                                        \
      "1: the low-frequency path's link posture is that of the model's link dynamics (eq. 2 with the gear torque) driven by n_G theta_M; 0: n_G theta_M") \
    S(Integer, deflection_every, parameter, fixed, exact, "", 1, 1000,                                   \
      "the deflection model's link inertia and bias torque are evaluated every this many samples, held between")

#endif /* TIP_MONITOR_VARIABLES_H */
