/*
 * variables.h — the variable table of ElasticJointRobot, the one place its variables are declared.
 * Rows: S(type, name, causality, variability, initial, unit, min, max, description) for scalars,
 *       A(type, name, n, causality, ...) for arrays name[1]..name[n]. Value references follow the
 * row order; start values are set in model.c (model_set_defaults) and written to the XML from there.
 */
#ifndef ELASTIC_JOINT_ROBOT_VARIABLES_H
#define ELASTIC_JOINT_ROBOT_VARIABLES_H

/** Base inertial parameter row (fixed parameter, kg m^2 for second moments). */
#define EJR_I2(S, name, what) S(Real, name, parameter, fixed, exact, "kg.m2", -FMU_INF, FMU_INF, what)
/** Base first-moment parameter row (kg m). */
#define EJR_I1(S, name, what) S(Real, name, parameter, fixed, exact, "kg.m", -FMU_INF, FMU_INF, what)

#define ELASTIC_JOINT_ROBOT_VARIABLES(S, A)                                                              \
    /* ---- inputs */                                                                                     \
    A(Real, u, 6, input, continuous, none, "V", -FMU_INF, FMU_INF, "motor current reference u (eq. 1)")   \
    A(Boolean, brake, 6, input, discrete, none, "", 0, 1, "brake: true locks the motor of the joint")     \
    A(Real, tau_dist, 6, input, continuous, none, "N.m", -FMU_INF, FMU_INF,                                \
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
    /* ---- base inertial parameters of M_L, c_L, g_L (eq. 2; SYMORO base parameters, Table 3) */        \
    EJR_I2(S, ZZR1, "base parameter ZZR1 of link 1 (link side, motor inertia excluded)")                  \
    EJR_I2(S, XXR2, "base parameter XXR2") EJR_I2(S, ZZR2, "base parameter ZZR2 (link side)")             \
    EJR_I1(S, MX2, "base parameter MX2") EJR_I1(S, MYR2, "base parameter MYR2")                           \
    EJR_I2(S, XXR3, "base parameter XXR3") EJR_I2(S, ZZR3, "base parameter ZZR3")                         \
    EJR_I1(S, MXR3, "base parameter MXR3") EJR_I1(S, MYR3, "base parameter MYR3")                         \
    EJR_I2(S, XXR4, "base parameter XXR4") EJR_I2(S, ZZR4, "base parameter ZZR4")                         \
    EJR_I1(S, MX4, "base parameter MX4") EJR_I1(S, MYR4, "base parameter MYR4")                           \
    EJR_I2(S, XXR5, "base parameter XXR5") EJR_I2(S, ZZR5, "base parameter ZZR5")                         \
    EJR_I1(S, MX5, "base parameter MX5") EJR_I1(S, MYR5, "base parameter MYR5")                           \
    EJR_I2(S, XXR6, "base parameter XXR6") EJR_I2(S, ZZ6, "base parameter ZZ6")                           \
    EJR_I1(S, MX6, "base parameter MX6") EJR_I1(S, MY6, "base parameter MY6")                             \
    EJR_I2(S, XYR2, "base product of inertia XYR2 (0 in the paper)")                                     \
    EJR_I2(S, XZR2, "base product of inertia XZR2") EJR_I2(S, YZR2, "base product of inertia YZR2")       \
    EJR_I2(S, XYR3, "base product of inertia XYR3") EJR_I2(S, XZR3, "base product of inertia XZR3")       \
    EJR_I2(S, YZR3, "base product of inertia YZR3") EJR_I2(S, XYR4, "base product of inertia XYR4")       \
    EJR_I2(S, XZR4, "base product of inertia XZR4") EJR_I2(S, YZR4, "base product of inertia YZR4")       \
    EJR_I2(S, XYR5, "base product of inertia XYR5") EJR_I2(S, XZR5, "base product of inertia XZR5")       \
    EJR_I2(S, YZR5, "base product of inertia YZR5") EJR_I2(S, XY6, "base product of inertia XY6")         \
    EJR_I2(S, XZ6, "base product of inertia XZ6") EJR_I2(S, YZ6, "base product of inertia YZ6")           \
    /* ---- joint parameters (eq. 1-2, Table 2/3) */                                                      \
    A(Real, m_M, 6, parameter, fixed, exact, "kg.m2", 0, FMU_INF, "motor inertia m_M (> 0)")              \
    A(Real, k_G, 6, parameter, fixed, exact, "N.m/rad", 0, FMU_INF, "gear stiffness k_G (> 0)")           \
    A(Real, d_M, 6, parameter, fixed, exact, "N.m.s/rad", 0, FMU_INF, "motor viscous friction d_M")       \
    A(Real, d_L, 6, parameter, fixed, exact, "N.m.s/rad", 0, FMU_INF, "link viscous friction d_L")        \
    A(Real, d_G, 6, parameter, fixed, exact, "N.m.s/rad", 0, FMU_INF, "gear damping d_G")                 \
    A(Real, f_M, 6, parameter, fixed, exact, "N.m", 0, FMU_INF, "motor Coulomb friction f_M")             \
    A(Real, n_G, 6, parameter, fixed, exact, "", 0, 1, "gear ratio n_G = link angle / motor angle (0 < n_G <= 1)") \
    A(Real, e, 6, parameter, fixed, exact, "N.m/V", 0, FMU_INF, "torque/input coefficient e (> 0)")       \
    A(Real, q0, 6, parameter, fixed, exact, "rad", -FMU_INF, FMU_INF,                                      \
      "initial joint position as the motors see it: theta_M(0) = q0 / n_G (links start sagged at rest)")  \
    A(Real, tcp, 3, parameter, fixed, exact, "m", -FMU_INF, FMU_INF,                                       \
      "tool centre point in frame 6 (default: flange centre, 0.085 m along z6)")                          \
    S(Real, gravity, parameter, fixed, exact, "m/s2", 0, 100, "gravity acceleration (acts along -z0)")    \
    S(Integer, n_substeps, parameter, fixed, exact, "", 1, 10000,                                          \
      "internal RK4 sub-steps per communication step")                                                    \
    S(Integer, friction_model, parameter, fixed, exact, "", 1, 2,                                          \
      "Coulomb friction: 1 stick-slip with exact stop events (default), 2 smooth f_M tanh(omega/omega_c)") \
    S(Real, omega_c, parameter, fixed, exact, "rad/s", 1e-9, FMU_INF,                                      \
      "velocity scale of the smooth friction model (friction_model = 2; stiff: use n_substeps >= 32)")                                 \
    S(Integer, encoder_counts, parameter, fixed, exact, "", 0, 1073741824,                                 \
      "encoder counts per motor revolution (0: no quantisation)")                                         \
    S(Real, omega_M_max, parameter, fixed, exact, "rad/s", 0, FMU_INF,                                     \
      "motor speed beyond which the simulation is declared diverged (error)")                             \
    S(Real, omega_L_max, parameter, fixed, exact, "rad/s", 0, FMU_INF,                                     \
      "link speed beyond which the simulation is declared diverged (error)")                              \
    S(Boolean, check_workspace, parameter, fixed, exact, "", 0, 1,                                         \
      "at initialisation, refuse link parameters whose M_L is not positive definite on a posture grid")

#endif /* ELASTIC_JOINT_ROBOT_VARIABLES_H */
