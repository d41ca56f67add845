/*
 * model.c — Feedthrough: y = u, a test-only model in the style of a supplier's FMU
 * (tests/test_master_supplier_fmu.py builds it with the package's compiler flags). Its variables carry no
 * unit, and its output follows its input at the same instant: the ModelStructure declares the
 * output dependent on the input (outputs_feedthrough), as a pass-through signal conditioner would.
 * It has no state; a step only advances time.
 */
#include "fmu_framework.h"
#include "variables.h"

FMU_DECLARE_VARIABLES(FEEDTHROUGH_VARIABLES);
FMU_VARIABLE_TABLE(FEEDTHROUGH_VARIABLES, VARIABLES);

/** The model memory: its variables only. */
typedef struct Model {
    ModelVariables v; /**< the variables of the table (offset 0) */
} Model;

/** Default values: u = 0, so y = 0. */
static void model_set_defaults(void *mem)
{
    Model *m = (Model *)mem;
    m->v.u = 0.0;
    m->v.y = 0.0;
}

/** Nothing to initialise: no parameters, no state. */
static fmi2Status model_initialize(FMUInstance *inst, void *mem, double t0)
{
    (void)inst;
    (void)mem;
    (void)t0;
    return fmi2OK;
}

/** A step changes nothing: the output is the input's (h is checked by the framework). */
static fmi2Status model_do_step(FMUInstance *inst, void *mem, double t, double h)
{
    (void)inst;
    (void)mem;
    (void)t;
    (void)h;
    return fmi2OK;
}

/** y = u. */
static fmi2Status model_update_outputs(FMUInstance *inst, void *mem)
{
    Model *m = (Model *)mem;
    (void)inst;
    m->v.y = m->v.u;
    return fmi2OK;
}

/** A restored state holds only variables, which the framework has checked. */
static fmi2Status model_validate_state(FMUInstance *inst, const void *mem, int phase)
{
    (void)inst;
    (void)mem;
    (void)phase;
    return fmi2OK;
}

const ModelInfo MODEL_INFO = {
    "Feedthrough",
    "A supplier-style pass-through: y = u at the same instant, no units (a test model).",
    VARIABLES,
    sizeof VARIABLES / sizeof VARIABLES[0],
    VR_COUNT_,
    sizeof(Model),
    1, /* the output depends directly on the input */
    1.0,
    0.001, /* a supplier's default step: the master passes its own */
    model_set_defaults,
    model_initialize,
    model_do_step,
    model_update_outputs,
    1.0,
    model_validate_state,
};
