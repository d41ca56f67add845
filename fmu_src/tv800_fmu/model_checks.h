/*
 * model_checks.h — FMU glue (fmu_src/tv800_fmu: the FMI side of the TV800 model, kept apart from the
 * pure model code of fmu_src/robot_model): checks of the TV800 model parameters shared by the FMUs that carry a copy of
 * the model (plant and controller): joint limits and positive definiteness of M_L, each refusal
 * an fmi2Error with a message naming the posture and the smallest eigenvalue.
 */
#ifndef MODEL_CHECKS_H
#define MODEL_CHECKS_H

#include "fmu_framework.h"
#include "robot_model.h"

/** TV800 joint limits (rad): RM_JOINT_LIMITS[j][0] lower, [j][1] upper, joint j+1. */
extern const double RM_JOINT_LIMITS[RM_NJ][2];

/** Reports that M_L(q) is not positive definite (fmi2Error), naming q (deg) and the smallest
 *  eigenvalue (kg m^2); `where` says which check or call found it. */
fmi2Status tv800_not_pd(const FMUInstance *inst, const double pi[RM_NPI], const double q[RM_NJ], const char *where);

/** The error of a failed ej_substep (return code `code`) at time t (s): a non-finite RK4 stage
 *  (an overflow: input or step too large for the model), or M_L not positive definite at the
 *  link angles q (tv800_not_pd). `where` names the model ("fmi2DoStep", "observer"). */
fmi2Status tv800_substep_failed(const FMUInstance *inst, int code, const double pi[RM_NPI], const double q[RM_NJ],
                             const char *where, double t);

/** fmi2OK if M_L(q) is positive definite, else tv800_not_pd(…, where). */
fmi2Status tv800_check_pd(const FMUInstance *inst, const double pi[RM_NPI], const double q[RM_NJ], const char *where);

/** Checks M_L on a grid over the joint limits (5 values each of q2..q5, 3 of q6; M_L does not
 *  depend on q1): fmi2OK, or the first posture where it is not positive definite. */
fmi2Status tv800_check_workspace(const FMUInstance *inst, const double pi[RM_NPI]);

#endif /* MODEL_CHECKS_H */
