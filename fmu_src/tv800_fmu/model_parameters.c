/*
 * model_parameters.c — the TV800 model parameters shared by the FMUs (see model_parameters.h).
 */
#include <string.h>

#include "model_parameters.h"
#include "nominal_parameters_gen.h"

double *tv800_base_param(const ModelInfo *info, void *mem, unsigned vr_ZZR1, int i)
{
    int k;
    const FMUVariable *var = fmu_find_variable(info, vr_ZZR1 + (unsigned)i, &k);
    return (double *)((char *)mem + var->offset);
}

void tv800_set_nominal(const ModelInfo *info, void *mem, unsigned vr_ZZR1, const TV800JointVars *j)
{
    static const double pi[RM_NPI] = NOMINAL_PI;
    static const double mM[6] = NOMINAL_M_M, kG[6] = NOMINAL_K_G, dM[6] = NOMINAL_D_M, dL[6] = NOMINAL_D_L,
                        dG[6] = NOMINAL_D_G, fM[6] = NOMINAL_F_M, nG[6] = NOMINAL_N_G, e[6] = NOMINAL_E;
    int i;
    for (i = 0; i < RM_NPI; i++) *tv800_base_param(info, mem, vr_ZZR1, i) = pi[i];
    memcpy(j->m_M, mM, sizeof mM);
    memcpy(j->k_G, kG, sizeof kG);
    memcpy(j->d_M, dM, sizeof dM);
    memcpy(j->d_L, dL, sizeof dL);
    memcpy(j->d_G, dG, sizeof dG);
    memcpy(j->f_M, fM, sizeof fM);
    memcpy(j->n_G, nG, sizeof nG);
    memcpy(j->e, e, sizeof e);
}

void tv800_gather(const ModelInfo *info, void *mem, unsigned vr_ZZR1, const TV800JointVars *j, EJParams *p)
{
    int i;
    for (i = 0; i < RM_NPI; i++) p->pi[i] = *tv800_base_param(info, mem, vr_ZZR1, i);
    memcpy(p->m_M, j->m_M, sizeof p->m_M);
    memcpy(p->k_G, j->k_G, sizeof p->k_G);
    memcpy(p->d_M, j->d_M, sizeof p->d_M);
    memcpy(p->d_L, j->d_L, sizeof p->d_L);
    memcpy(p->d_G, j->d_G, sizeof p->d_G);
    memcpy(p->f_M, j->f_M, sizeof p->f_M);
    memcpy(p->n_G, j->n_G, sizeof p->n_G);
    memcpy(p->e, j->e, sizeof p->e);
}
