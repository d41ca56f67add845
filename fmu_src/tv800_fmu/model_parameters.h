/*
 * model_parameters.h — FMU glue (fmu_src/tv800_fmu, apart from the pure model code of
 * fmu_src/robot_model): the TV800 model parameters, declared once for every FMU that carries the
 * elastic-joint model (the plant, and the controller's own copy for observer and feedforward).
 *
 *   TV800_MODEL_PARAMETERS(S, A, WHAT)  variable-table rows: the 36 base parameters of M_L, c_L,
 *                                       g_L by their Table names (robot-model order, so their
 *                                       value references are consecutive from VR_ZZR1) and the
 *                                       joint parameters m_M … e; WHAT is a string literal
 *                                       prefixed to each description
 *   tv800_base_param(mem, vr_ZZR1, i)   address of base parameter i in a model's memory
 *   tv800_set_nominal(…)                the nominal TV800 into a model's parameter variables
 *   tv800_gather(…)                     a model's parameter variables into an EJParams
 */
#ifndef TV800_MODEL_PARAMETERS_H
#define TV800_MODEL_PARAMETERS_H

#include "elastic_joint.h"
#include "fmu_framework.h"

/** Bound on the magnitude of every base parameter (kg m^2 or kg m; the TV800's are below 6). */
#define TV800_PI_MAX 100.0

/**
 * Variable-table rows of the model parameters (fixed parameters; WHAT prefixes descriptions).
 * min/max are realistic limits for an industrial robot of the TV800's class, wide around the
 * paper's values and finite, so extremes such as 5e-324 or 1e308 are refused by fmi2SetReal
 * (and on a restored state) with a message naming the variable, the value and the range.
 */
#define TV800_MODEL_PARAMETERS(S, A, WHAT) \
    S(Real, ZZR1, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter ZZR1 of link 1 (link side, motor inertia excluded)") \
    S(Real, XXR2, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter XXR2") \
    S(Real, ZZR2, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter ZZR2 (link side)") \
    S(Real, MX2, parameter, fixed, exact, "kg.m", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter MX2") \
    S(Real, MYR2, parameter, fixed, exact, "kg.m", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter MYR2") \
    S(Real, XXR3, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter XXR3") \
    S(Real, ZZR3, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter ZZR3") \
    S(Real, MXR3, parameter, fixed, exact, "kg.m", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter MXR3") \
    S(Real, MYR3, parameter, fixed, exact, "kg.m", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter MYR3") \
    S(Real, XXR4, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter XXR4") \
    S(Real, ZZR4, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter ZZR4") \
    S(Real, MX4, parameter, fixed, exact, "kg.m", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter MX4") \
    S(Real, MYR4, parameter, fixed, exact, "kg.m", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter MYR4") \
    S(Real, XXR5, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter XXR5") \
    S(Real, ZZR5, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter ZZR5") \
    S(Real, MX5, parameter, fixed, exact, "kg.m", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter MX5") \
    S(Real, MYR5, parameter, fixed, exact, "kg.m", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter MYR5") \
    S(Real, XXR6, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter XXR6") \
    S(Real, ZZ6, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter ZZ6") \
    S(Real, MX6, parameter, fixed, exact, "kg.m", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter MX6") \
    S(Real, MY6, parameter, fixed, exact, "kg.m", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base parameter MY6") \
    S(Real, XYR2, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base product of inertia XYR2 (0 in the paper)") \
    S(Real, XZR2, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base product of inertia XZR2") \
    S(Real, YZR2, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base product of inertia YZR2") \
    S(Real, XYR3, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base product of inertia XYR3") \
    S(Real, XZR3, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base product of inertia XZR3") \
    S(Real, YZR3, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base product of inertia YZR3") \
    S(Real, XYR4, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base product of inertia XYR4") \
    S(Real, XZR4, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base product of inertia XZR4") \
    S(Real, YZR4, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base product of inertia YZR4") \
    S(Real, XYR5, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base product of inertia XYR5") \
    S(Real, XZR5, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base product of inertia XZR5") \
    S(Real, YZR5, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base product of inertia YZR5") \
    S(Real, XY6, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base product of inertia XY6") \
    S(Real, XZ6, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base product of inertia XZ6") \
    S(Real, YZ6, parameter, fixed, exact, "kg.m2", -TV800_PI_MAX, TV800_PI_MAX, WHAT "base product of inertia YZ6") \
    A(Real, m_M, 6, parameter, fixed, exact, "kg.m2", 1e-7, 0.1, WHAT "motor inertia m_M") \
    A(Real, k_G, 6, parameter, fixed, exact, "N.m/rad", 1e-9, 1e7, WHAT "gear stiffness k_G (tiny: a decoupled joint)") \
    A(Real, d_M, 6, parameter, fixed, exact, "N.m.s/rad", 0, 10, WHAT "motor viscous friction d_M") \
    A(Real, d_L, 6, parameter, fixed, exact, "N.m.s/rad", 0, 1e4, WHAT "link viscous friction d_L") \
    A(Real, d_G, 6, parameter, fixed, exact, "N.m.s/rad", 0, 1e4, WHAT "gear damping d_G") \
    A(Real, f_M, 6, parameter, fixed, exact, "N.m", 0, 100, WHAT "motor Coulomb friction f_M") \
    A(Real, n_G, 6, parameter, fixed, exact, "", 1e-4, 1, WHAT "gear ratio n_G = link angle / motor angle") \
    A(Real, e, 6, parameter, fixed, exact, "N.m/V", 1e-3, 100, WHAT "torque/input coefficient e")

/** The joint-parameter variables of a model, by pointer: each an array of 6. */
typedef struct TV800JointVars {
    double *m_M; /**< motor inertias (kg m^2) */
    double *k_G; /**< gear stiffnesses (N m/rad) */
    double *d_M; /**< motor viscous friction (N m s/rad) */
    double *d_L; /**< link viscous friction (N m s/rad) */
    double *d_G; /**< gear damping (N m s/rad) */
    double *f_M; /**< motor Coulomb friction (N m) */
    double *n_G; /**< gear ratios (1) */
    double *e;   /**< torque/input coefficients (N m/V) */
} TV800JointVars;

/** The TV800JointVars of a variable struct *v declared with TV800_MODEL_PARAMETERS. */
#define TV800_JOINT_VARS(v) {(v)->m_M, (v)->k_G, (v)->d_M, (v)->d_L, (v)->d_G, (v)->f_M, (v)->n_G, (v)->e}

/** Address of base parameter i (0 … 35) in model memory mem whose table has ZZR1 at vr_ZZR1. */
double *tv800_base_param(const ModelInfo *info, void *mem, unsigned vr_ZZR1, int i);

/** Sets the model-parameter variables (base parameters and joints) to the nominal TV800. */
void tv800_set_nominal(const ModelInfo *info, void *mem, unsigned vr_ZZR1, const TV800JointVars *j);

/** Gathers the model-parameter variables into p (gravity, friction model and omega_c are the
 *  caller's). */
void tv800_gather(const ModelInfo *info, void *mem, unsigned vr_ZZR1, const TV800JointVars *j, EJParams *p);

#endif /* TV800_MODEL_PARAMETERS_H */
