/*
 * fmi2_cs.c — every FMI 2.0 entry point, written once for all models of the package.
 *
 * The call sequence is checked in one place (FMU_BEGIN with the mask of states in which a
 * function may be called); any fmi2Error puts the instance into the FMI error state, from which
 * only fmi2Get*, fmi2SetFMUstate, fmi2Reset and fmi2FreeInstance are accepted. Time is the
 * master's currentCommunicationPoint, never a sum of step sizes. There is no global or static
 * mutable state: everything lives in the instance.
 */
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "fmu_framework.h"
#include "guid.h" /* MODEL_GUID, written by gen_model_description from the model description */

/** Bit mask of the categories enabled when logging is off: errors are always reported. */
#define FMU_LOG_MASK_OFF (1u << FMU_LOG_ERROR)
/** Bit mask of all categories. */
#define FMU_LOG_MASK_ALL ((1u << FMU_NLOG) - 1u)

/* States in which the functions may be called (FMI 2.0 CS state machine). */
#define ANY_STATE (FMU_INSTANTIATED | FMU_INIT_MODE | FMU_STEP_COMPLETE | FMU_STEP_FAILED | FMU_TERMINATED | FMU_ERROR)
#define MASK_SetupExperiment FMU_INSTANTIATED
#define MASK_EnterInit FMU_INSTANTIATED
#define MASK_ExitInit FMU_INIT_MODE
#define MASK_Terminate (FMU_STEP_COMPLETE | FMU_STEP_FAILED)
#define MASK_Reset ANY_STATE
#define MASK_Get (FMU_INIT_MODE | FMU_STEP_COMPLETE | FMU_STEP_FAILED | FMU_TERMINATED | FMU_ERROR)
#define MASK_Set (FMU_INSTANTIATED | FMU_INIT_MODE | FMU_STEP_COMPLETE)
#define MASK_DoStep FMU_STEP_COMPLETE
#define MASK_GetFMUstate ANY_STATE
#define MASK_SetFMUstate ANY_STATE
#define MASK_Status (FMU_STEP_COMPLETE | FMU_STEP_FAILED | FMU_TERMINATED)

/** Magic number at the head of a serialized FMU state ("EJFS"). */
#define STATE_MAGIC 0x534a4645u

/** A saved FMU state: framework fields plus a copy of the model memory. */
typedef struct SavedState {
    uint32_t magic;   /**< STATE_MAGIC */
    uint32_t size;    /**< bytes of model memory that follow the header */
    FMUPhase phase;   /**< FMI state at the time of saving */
    double t0;        /**< start time (s) */
    double time;      /**< communication point (s) */
    int dirty;        /**< outputs dirty flag */
    char guid[40];    /**< GUID of the model that wrote it (zero padded) */
    unsigned char model[]; /**< model memory (flexible array member) */
} SavedState;

/** Enters the error state after `status` == fmi2Error, passes `status` through. */
static fmi2Status settle(FMUInstance *inst, fmi2Status status)
{
    if (status >= fmi2Error) inst->phase = FMU_ERROR;
    return status;
}

/** Name of an FMI state, for messages. */
static const char *phase_name(FMUPhase p)
{
    switch (p) {
    case FMU_INSTANTIATED: return "Instantiated";
    case FMU_INIT_MODE: return "InitializationMode";
    case FMU_STEP_COMPLETE: return "StepComplete";
    case FMU_STEP_FAILED: return "StepFailed";
    case FMU_TERMINATED: return "Terminated";
    case FMU_ERROR: return "Error";
    default: return "Start";
    }
}

/** Common prologue: a valid instance, called in an allowed state; logs the call. */
#define FMU_BEGIN(func, mask)                                                                 \
    FMUInstance *inst = (FMUInstance *)c;                                                     \
    if (!inst) return fmi2Error;                                                              \
    if (inst->log_mask & (1u << FMU_LOG_CALLS)) /* fast path: no call at all when off */      \
        fmu_log(inst, FMU_LOG_CALLS, "%s", #func);                                           \
    if (!(inst->phase & (mask)))                                                              \
        return settle(inst, fmu_error(inst, "%s: illegal call in state %s", #func,           \
                                      phase_name(inst->phase)))

/* ---------------------------------------------------------------- variable access */

/** Address of element k of var in the model memory. */
static void *addr(const FMUInstance *inst, const FMUVariable *var, int k)
{
    size_t size = var->type == FMU_Real ? sizeof(double) : sizeof(int);
    return (char *)inst->model + var->offset + (size_t)k * size;
}

/**
 * Brings the outputs up to date before a get. In initialization mode the initial unknowns are
 * computed from the current parameters (the model's initialize is idempotent and runs again at
 * fmi2ExitInitializationMode).
 */
static fmi2Status refresh(FMUInstance *inst)
{
    fmi2Status s = fmi2OK;
    if (!inst->dirty || inst->phase == FMU_ERROR || inst->phase == FMU_INSTANTIATED) return fmi2OK;
    if (inst->phase == FMU_INIT_MODE) s = inst->info->initialize(inst, inst->model, inst->t0);
    if (s < fmi2Error) s = inst->info->update_outputs(inst, inst->model);
    if (s < fmi2Error) inst->dirty = 0;
    return s;
}

/** The table row holding vr (O(1) through the instance's index) and the element within it. */
static const FMUVariable *find(const FMUInstance *inst, unsigned vr, int *k)
{
    const FMUVariable *var;
    *k = 0;
    if (vr >= inst->info->nvr) return NULL;
    var = &inst->info->vars[inst->vr_row[vr]];
    *k = (int)(vr - var->vr);
    return var;
}

/** Looks up vr of the expected type or fails with a message naming the function. */
static const FMUVariable *lookup(FMUInstance *inst, const char *func, fmi2ValueReference vr, FMUType type, int *k)
{
    static const char *const tname[] = {"Real", "Integer", "Boolean"};
    const FMUVariable *var = find(inst, vr, k);
    if (!var) {
        fmu_error(inst, "%s: unknown value reference %u", func, vr);
        return NULL;
    }
    if (var->type != type) {
        fmu_error(inst, "%s: value reference %u (%s) is of type %s, not %s", func, vr, var->name,
                  tname[var->type], tname[type]);
        return NULL;
    }
    return var;
}

/** May var be set in the current state? (FMI 2.0 CS rules for fmi2SetXXX) */
static int settable(const FMUInstance *inst, const FMUVariable *var)
{
    if (var->causality == FMU_CAUS_input) return 1;
    if (var->causality != FMU_CAUS_parameter || var->variability == FMU_VAR_constant) return 0;
    if (inst->phase == FMU_STEP_COMPLETE) return var->variability == FMU_VAR_tunable;
    return 1;
}

/** Shared body of fmi2GetReal/Integer/Boolean. */
static inline fmi2Status get_values(FMUInstance *inst, const char *func, FMUType type, const fmi2ValueReference vr[],
                             size_t nvr, void *value)
{
    size_t i;
    fmi2Status s = fmi2OK;
    if (nvr > 0 && (!vr || !value)) return fmu_error(inst, "%s: NULL array argument", func);
    for (i = 0; inst->dirty && i < nvr; i++) { /* outputs requested: bring them up to date first */
        int k;
        const FMUVariable *var = find(inst, vr[i], &k);
        if (var && (var->causality == FMU_CAUS_output || var->causality == FMU_CAUS_calculatedParameter)) {
            s = refresh(inst);
            if (s >= fmi2Error) return s;
            break;
        }
    }
    for (i = 0; i < nvr; i++) {
        int k;
        const FMUVariable *var = lookup(inst, func, vr[i], type, &k);
        if (!var) return fmi2Error;
        if (type == FMU_Real) ((double *)value)[i] = *(const double *)addr(inst, var, k);
        else ((int *)value)[i] = *(const int *)addr(inst, var, k);
    }
    return s;
}

/** Shared body of fmi2SetReal/Integer/Boolean; all values are checked before any is stored. */
static inline fmi2Status set_values(FMUInstance *inst, const char *func, FMUType type, const fmi2ValueReference vr[],
                             size_t nvr, const void *value)
{
    size_t i;
    char nm[96];
    if (nvr > 0 && (!vr || !value)) return fmu_error(inst, "%s: NULL array argument", func);
    for (i = 0; i < nvr; i++) {
        int k;
        const FMUVariable *var = lookup(inst, func, vr[i], type, &k);
        double x;
        if (!var) return fmi2Error;
        if (!settable(inst, var))
            return fmu_error(inst, "%s: %s cannot be set in state %s (causality/variability)", func,
                             fmu_full_name(var, k, nm, sizeof nm), phase_name(inst->phase));
        x = type == FMU_Real ? ((const double *)value)[i] : (double)((const int *)value)[i];
        if (type == FMU_Boolean) x = x != 0.0;
        /* inline fast path; the out-of-line check writes the message */
        if (!(x >= var->min && x <= var->max && isfinite(x)) && fmu_check_value(inst, var, k, x) != fmi2OK)
            return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        int k;
        const FMUVariable *var = find(inst, vr[i], &k);
        if (type == FMU_Real) *(double *)addr(inst, var, k) = ((const double *)value)[i];
        else if (type == FMU_Boolean) *(int *)addr(inst, var, k) = ((const int *)value)[i] != 0;
        else *(int *)addr(inst, var, k) = ((const int *)value)[i];
    }
    if (nvr > 0) inst->dirty = 1;
    return fmi2OK;
}

/* ---------------------------------------------------------------- common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[])
{
    size_t i;
    unsigned mask = FMU_LOG_MASK_OFF;
    FMU_BEGIN(fmi2SetDebugLogging, ANY_STATE);
    if (!loggingOn) {
        inst->log_mask = FMU_LOG_MASK_OFF;
        return fmi2OK;
    }
    if (nCategories == 0) {
        inst->log_mask = FMU_LOG_MASK_ALL;
        return fmi2OK;
    }
    if (!categories) return settle(inst, fmu_error(inst, "fmi2SetDebugLogging: categories is NULL"));
    for (i = 0; i < nCategories; i++) {
        int k, found = 0;
        for (k = 0; k < FMU_NLOG; k++) {
            if (categories[i] && strcmp(categories[i], FMU_LOG_NAMES[k]) == 0) {
                mask |= 1u << k;
                found = 1;
            }
        }
        if (!found)
            return settle(inst, fmu_error(inst, "fmi2SetDebugLogging: unknown log category \"%s\"",
                                          categories[i] ? categories[i] : "(null)"));
    }
    inst->log_mask = mask;
    return fmi2OK;
}

/** Sets an instance to the state right after instantiation (defaults, time 0). */
static void reset_instance(FMUInstance *inst)
{
    memset(inst->model, 0, inst->info->model_size);
    inst->info->set_defaults(inst->model);
    inst->phase = FMU_INSTANTIATED;
    inst->t0 = 0.0;
    inst->time = 0.0;
    inst->dirty = 1;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    FMUInstance tmp, *inst;
    const char *why = NULL;
    (void)fmuResourceLocation; /* the models need no resources */
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    memset(&tmp, 0, sizeof tmp); /* a stack instance, only to report errors through the logger */
    tmp.cb = *functions;
    tmp.name = (char *)(instanceName ? instanceName : "?");
    tmp.log_mask = loggingOn ? FMU_LOG_MASK_ALL : FMU_LOG_MASK_OFF;
    if (!instanceName || !instanceName[0]) why = "instanceName is NULL or empty";
    else if (fmuType != fmi2CoSimulation) why = "this FMU supports co-simulation only (fmuType must be fmi2CoSimulation)";
    else if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) why = "fmuGUID does not match the GUID of this binary (" MODEL_GUID ")";
    if (why) {
        fmu_error(&tmp, "fmi2Instantiate: %s", why);
        return NULL;
    }
    inst = (FMUInstance *)functions->allocateMemory(1, sizeof *inst);
    if (!inst) {
        fmu_error(&tmp, "fmi2Instantiate: out of memory");
        return NULL;
    }
    *inst = tmp;
    inst->info = &MODEL_INFO;
    inst->name = (char *)functions->allocateMemory(strlen(instanceName) + 1, 1);
    inst->model = functions->allocateMemory(1, MODEL_INFO.model_size);
    inst->vr_row = (unsigned short *)functions->allocateMemory(MODEL_INFO.nvr ? MODEL_INFO.nvr : 1, sizeof *inst->vr_row);
    if (!inst->name || !inst->model || !inst->vr_row) {
        fmu_error(&tmp, "fmi2Instantiate: out of memory");
        if (inst->name) functions->freeMemory(inst->name);
        if (inst->model) functions->freeMemory(inst->model);
        if (inst->vr_row) functions->freeMemory(inst->vr_row);
        functions->freeMemory(inst);
        return NULL;
    }
    {
        size_t r;
        unsigned j;
        for (r = 0; r < MODEL_INFO.nvars; r++)
            for (j = 0; j < (MODEL_INFO.vars[r].count ? (unsigned)MODEL_INFO.vars[r].count : 1u); j++)
                inst->vr_row[MODEL_INFO.vars[r].vr + j] = (unsigned short)r;
    }
    strcpy(inst->name, instanceName);
    reset_instance(inst);
    fmu_log(inst, FMU_LOG_CALLS, "fmi2Instantiate: %s", instanceName);
    return inst;
}

void fmi2FreeInstance(fmi2Component c)
{
    FMUInstance *inst = (FMUInstance *)c;
    fmi2CallbackFreeMemory f;
    if (!inst) return;
    fmu_log(inst, FMU_LOG_CALLS, "fmi2FreeInstance");
    f = inst->cb.freeMemory;
    f(inst->model);
    f(inst->vr_row);
    f(inst->name);
    f(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    FMU_BEGIN(fmi2SetupExperiment, MASK_SetupExperiment);
    (void)toleranceDefined;
    (void)tolerance;
    if (!isfinite(startTime) || (stopTimeDefined && (!isfinite(stopTime) || stopTime < startTime)))
        return settle(inst, fmu_error(inst, "fmi2SetupExperiment: invalid start/stop time %g/%g", startTime, stopTime));
    inst->t0 = startTime;
    inst->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    FMU_BEGIN(fmi2EnterInitializationMode, MASK_EnterInit);
    inst->phase = FMU_INIT_MODE;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    fmi2Status s;
    FMU_BEGIN(fmi2ExitInitializationMode, MASK_ExitInit);
    s = inst->info->initialize(inst, inst->model, inst->t0);
    if (s >= fmi2Error) return settle(inst, s);
    s = inst->info->update_outputs(inst, inst->model);
    if (s >= fmi2Error) return settle(inst, s);
    inst->dirty = 0;
    inst->phase = FMU_STEP_COMPLETE;
    return s;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    FMU_BEGIN(fmi2Terminate, MASK_Terminate);
    inst->phase = FMU_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    FMU_BEGIN(fmi2Reset, MASK_Reset);
    reset_instance(inst);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    FMU_BEGIN(fmi2GetReal, MASK_Get);
    return settle(inst, get_values(inst, "fmi2GetReal", FMU_Real, vr, nvr, value));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    FMU_BEGIN(fmi2GetInteger, MASK_Get);
    return settle(inst, get_values(inst, "fmi2GetInteger", FMU_Integer, vr, nvr, value));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    FMU_BEGIN(fmi2GetBoolean, MASK_Get);
    return settle(inst, get_values(inst, "fmi2GetBoolean", FMU_Boolean, vr, nvr, value));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    FMU_BEGIN(fmi2GetString, MASK_Get);
    (void)value;
    if (nvr == 0) return fmi2OK;
    return settle(inst, fmu_error(inst, "fmi2GetString: unknown value reference %u (this model has no String variables)",
                                  vr ? vr[0] : 0u));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    FMU_BEGIN(fmi2SetReal, MASK_Set);
    return settle(inst, set_values(inst, "fmi2SetReal", FMU_Real, vr, nvr, value));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    FMU_BEGIN(fmi2SetInteger, MASK_Set);
    return settle(inst, set_values(inst, "fmi2SetInteger", FMU_Integer, vr, nvr, value));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    FMU_BEGIN(fmi2SetBoolean, MASK_Set);
    return settle(inst, set_values(inst, "fmi2SetBoolean", FMU_Boolean, vr, nvr, value));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    FMU_BEGIN(fmi2SetString, MASK_Set);
    (void)value;
    if (nvr == 0) return fmi2OK;
    return settle(inst, fmu_error(inst, "fmi2SetString: unknown value reference %u (this model has no String variables)",
                                  vr ? vr[0] : 0u));
}

/* ---------------------------------------------------------------- FMU state */

/** Bytes of a saved state of this model. */
static size_t state_bytes(const FMUInstance *inst) { return sizeof(SavedState) + inst->info->model_size; }

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    SavedState *s;
    FMU_BEGIN(fmi2GetFMUstate, MASK_GetFMUstate);
    if (!FMUstate) return settle(inst, fmu_error(inst, "fmi2GetFMUstate: FMUstate is NULL"));
    s = (SavedState *)*FMUstate;
    if (!s) {
        s = (SavedState *)inst->cb.allocateMemory(1, state_bytes(inst));
        if (!s) return settle(inst, fmu_error(inst, "fmi2GetFMUstate: out of memory"));
    } else if (s->magic != STATE_MAGIC || s->size != inst->info->model_size) {
        return settle(inst, fmu_error(inst, "fmi2GetFMUstate: the given FMUstate is not a state of this model"));
    }
    s->magic = STATE_MAGIC;
    s->size = (uint32_t)inst->info->model_size;
    s->phase = inst->phase;
    s->t0 = inst->t0;
    s->time = inst->time;
    s->dirty = inst->dirty;
    memset(s->guid, 0, sizeof s->guid);
    strncpy(s->guid, MODEL_GUID, sizeof s->guid - 1);
    memcpy(s->model, inst->model, inst->info->model_size);
    *FMUstate = s;
    return fmi2OK;
}

/** Is s a state written by this model? */
static int valid_state(const FMUInstance *inst, const SavedState *s)
{
    return s && s->magic == STATE_MAGIC && s->size == inst->info->model_size &&
           strncmp(s->guid, MODEL_GUID, sizeof s->guid) == 0 && (s->phase & ANY_STATE);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    const SavedState *s = (const SavedState *)FMUstate;
    FMU_BEGIN(fmi2SetFMUstate, MASK_SetFMUstate);
    if (!valid_state(inst, s)) return settle(inst, fmu_error(inst, "fmi2SetFMUstate: not a state of this model"));
    memcpy(inst->model, s->model, inst->info->model_size);
    inst->phase = s->phase;
    inst->t0 = s->t0;
    inst->time = s->time;
    inst->dirty = s->dirty;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    FMU_BEGIN(fmi2FreeFMUstate, MASK_GetFMUstate);
    if (!FMUstate) return settle(inst, fmu_error(inst, "fmi2FreeFMUstate: FMUstate is NULL"));
    if (*FMUstate) inst->cb.freeMemory(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    FMU_BEGIN(fmi2SerializedFMUstateSize, MASK_GetFMUstate);
    if (!size || !valid_state(inst, (const SavedState *)FMUstate))
        return settle(inst, fmu_error(inst, "fmi2SerializedFMUstateSize: not a state of this model"));
    *size = state_bytes(inst);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    FMU_BEGIN(fmi2SerializeFMUstate, MASK_GetFMUstate);
    if (!serializedState || !valid_state(inst, (const SavedState *)FMUstate))
        return settle(inst, fmu_error(inst, "fmi2SerializeFMUstate: not a state of this model"));
    if (size < state_bytes(inst))
        return settle(inst, fmu_error(inst, "fmi2SerializeFMUstate: buffer of %zu bytes, %zu needed", size, state_bytes(inst)));
    memcpy(serializedState, FMUstate, state_bytes(inst));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate *FMUstate)
{
    SavedState *s;
    FMU_BEGIN(fmi2DeSerializeFMUstate, MASK_GetFMUstate);
    if (!serializedState || !FMUstate) return settle(inst, fmu_error(inst, "fmi2DeSerializeFMUstate: NULL argument"));
    if (size != state_bytes(inst))
        return settle(inst, fmu_error(inst, "fmi2DeSerializeFMUstate: %zu bytes given, a state of this model has %zu", size,
                                      state_bytes(inst)));
    s = (SavedState *)inst->cb.allocateMemory(1, size);
    if (!s) return settle(inst, fmu_error(inst, "fmi2DeSerializeFMUstate: out of memory"));
    memcpy(s, serializedState, size);
    if (!valid_state(inst, s)) {
        inst->cb.freeMemory(s);
        return settle(inst, fmu_error(inst, "fmi2DeSerializeFMUstate: the bytes are not a state of this model (magic, size or GUID)"));
    }
    if (*FMUstate) inst->cb.freeMemory(*FMUstate);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    FMU_BEGIN(fmi2GetDirectionalDerivative, ANY_STATE);
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return settle(inst, fmu_error(inst, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=false)"));
}

/* ---------------------------------------------------------------- co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    FMU_BEGIN(fmi2SetRealInputDerivatives, ANY_STATE);
    (void)vr; (void)nvr; (void)order; (void)value;
    return settle(inst, fmu_error(inst, "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=false)"));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    FMU_BEGIN(fmi2GetRealOutputDerivatives, ANY_STATE);
    (void)vr; (void)nvr; (void)order; (void)value;
    return settle(inst, fmu_error(inst, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder=0)"));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    fmi2Status s;
    double t = currentCommunicationPoint, h = communicationStepSize;
    FMU_BEGIN(fmi2DoStep, MASK_DoStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!isfinite(h) || h <= 0.0)
        return settle(inst, fmu_error(inst, "fmi2DoStep: communicationStepSize = %g must be > 0", h));
    if (!isfinite(t) || fabs(t - inst->time) > 1e-9 * fmax(1.0, fabs(inst->time)))
        return settle(inst, fmu_error(inst, "fmi2DoStep: currentCommunicationPoint %.17g does not match the FMU's time %.17g",
                                      t, inst->time));
    s = inst->info->do_step(inst, inst->model, t, h);
    if (s >= fmi2Error) return settle(inst, s);
    inst->time = t + h; /* the master's communication point, never a running sum inside the FMU */
    inst->dirty = 1;
    return s;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    FMU_BEGIN(fmi2CancelStep, ANY_STATE);
    return settle(inst, fmu_error(inst, "fmi2CancelStep: steps run synchronously (canRunAsynchronuously=false)"));
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    FMU_BEGIN(fmi2GetStatus, MASK_Status);
    (void)value;
    return settle(inst, fmu_error(inst, "fmi2GetStatus: status kind %d not available (steps run synchronously)", (int)s));
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    FMU_BEGIN(fmi2GetRealStatus, MASK_Status);
    if (!value) return settle(inst, fmu_error(inst, "fmi2GetRealStatus: value is NULL"));
    if (s != fmi2LastSuccessfulTime)
        return settle(inst, fmu_error(inst, "fmi2GetRealStatus: status kind %d not available", (int)s));
    *value = inst->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    FMU_BEGIN(fmi2GetIntegerStatus, MASK_Status);
    (void)value;
    return settle(inst, fmu_error(inst, "fmi2GetIntegerStatus: status kind %d not available", (int)s));
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    FMU_BEGIN(fmi2GetBooleanStatus, MASK_Status);
    if (!value) return settle(inst, fmu_error(inst, "fmi2GetBooleanStatus: value is NULL"));
    if (s != fmi2Terminated)
        return settle(inst, fmu_error(inst, "fmi2GetBooleanStatus: status kind %d not available", (int)s));
    *value = fmi2False; /* the model never asks to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    FMU_BEGIN(fmi2GetStringStatus, MASK_Status);
    (void)value;
    return settle(inst, fmu_error(inst, "fmi2GetStringStatus: status kind %d not available", (int)s));
}

/* ---------------------------------------------------------------- model exchange (not provided) */

/** Body of the model-exchange functions: this FMU is co-simulation only. */
#define ME_ONLY(func)                                                                            \
    FMU_BEGIN(func, ANY_STATE);                                                                  \
    return settle(inst, fmu_error(inst, "%s: model exchange is not provided by this FMU", #func))

fmi2Status fmi2EnterEventMode(fmi2Component c) { ME_ONLY(fmi2EnterEventMode); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info)
{
    (void)info;
    ME_ONLY(fmi2NewDiscreteStates);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { ME_ONLY(fmi2EnterContinuousTimeMode); }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    ME_ONLY(fmi2CompletedIntegratorStep);
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    (void)time;
    ME_ONLY(fmi2SetTime);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    (void)x; (void)nx;
    ME_ONLY(fmi2SetContinuousStates);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    (void)derivatives; (void)nx;
    ME_ONLY(fmi2GetDerivatives);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    (void)eventIndicators; (void)ni;
    ME_ONLY(fmi2GetEventIndicators);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    (void)x; (void)nx;
    ME_ONLY(fmi2GetContinuousStates);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    (void)x_nominal; (void)nx;
    ME_ONLY(fmi2GetNominalsOfContinuousStates);
}
