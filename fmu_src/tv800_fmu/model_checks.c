/*
 * model_checks.c — parameter checks shared by the FMUs that carry the TV800 model.
 */
#include "model_checks.h"
#include "elastic_joint.h"
#include "linalg.h"
#include "nominal_parameters_gen.h"

/** Degrees per radian. */
#define DEG 57.295779513082323

/* generated from python/ejcosim/model/geometry.py (the one home of the joint limits) */
const double RM_JOINT_LIMITS[RM_NJ][2] = TV800_JOINT_LIMITS;

fmi2Status tv800_not_pd(const FMUInstance *inst, const double pi[RM_NPI], const double q[RM_NJ], const char *where)
{
    double M[RM_NJ * RM_NJ];
    rm_mass(q, pi, M);
    return fmu_error(inst,
                     "%s: the link inertia matrix M_L is not positive definite at theta_L = [%.4g, %.4g, %.4g, %.4g, "
                     "%.4g, %.4g] deg (smallest eigenvalue %.4g kg m^2): the base parameters are not physically "
                     "consistent",
                     where, q[0] * DEG, q[1] * DEG, q[2] * DEG, q[3] * DEG, q[4] * DEG, q[5] * DEG,
                     la_sym_min_eig(M, RM_NJ));
}

fmi2Status tv800_substep_failed(const FMUInstance *inst, int code, const double pi[RM_NPI], const double q[RM_NJ],
                             const char *where, double t)
{
    if (code == EJ_ERR_NONFINITE)
        return fmu_error(inst,
                         "%s: t = %.6f s: the integration diverged: an RK4 stage of the sub-step is not finite (an "
                         "overflow: the input or the step is too large for the model)",
                         where, t);
    return tv800_not_pd(inst, pi, q, where);
}

fmi2Status tv800_check_pd(const FMUInstance *inst, const double pi[RM_NPI], const double q[RM_NJ], const char *where)
{
    double M[RM_NJ * RM_NJ];
    rm_mass(q, pi, M);
    return la_cholesky(M, RM_NJ) == 0 ? fmi2OK : tv800_not_pd(inst, pi, q, where);
}

fmi2Status tv800_check_workspace(const FMUInstance *inst, const double pi[RM_NPI])
{
    static const double f[5] = {0.0, 0.25, 0.5, 0.75, 1.0};
    int a, b, c, d, e;
    for (a = 0; a < 5; a++)
        for (b = 0; b < 5; b++)
            for (c = 0; c < 5; c++)
                for (d = 0; d < 5; d++)
                    for (e = 0; e < 3; e++) {
                        const int idx[5] = {a, b, c, d, 2 * e};
                        double q[RM_NJ];
                        int j;
                        q[0] = 0.0;
                        for (j = 1; j < RM_NJ; j++)
                            q[j] = RM_JOINT_LIMITS[j][0] + f[idx[j - 1]] * (RM_JOINT_LIMITS[j][1] - RM_JOINT_LIMITS[j][0]);
                        if (tv800_check_pd(inst, pi, q, "check_workspace") != fmi2OK) return fmi2Error;
                    }
    return fmi2OK;
}
