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

/** Marks the error paths, so that the compiler keeps them out of the hot loops of get/set. */
#if defined(__GNUC__)
#define FMU_COLD __attribute__((noinline, cold))
#else
#define FMU_COLD
#endif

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
    if (s < fmi2Error && fmu_check_outputs_finite(inst, "outputs", inst->model) != fmi2OK) s = fmi2Error;
    if (s < fmi2Error) inst->dirty = 0;
    return s;
}

/** The slot of vr if vr is a value reference of type `type` of this model, else NULL (O(1)). */
static inline const FMUSlot *slot_of(const FMUInstance *inst, unsigned vr, FMUType type)
{
    const FMUSlot *sl;
    if (vr >= inst->info->nvr) return NULL;
    sl = &inst->slot[vr];
    return sl->type == (unsigned char)type ? sl : NULL;
}

/** The table row holding vr (O(1) through the instance's index) and the element within it; NULL if none. */
static const FMUVariable *find(const FMUInstance *inst, unsigned vr, int *k)
{
    const FMUVariable *var;
    *k = 0;
    if (vr >= inst->info->nvr) return NULL;
    var = &inst->info->vars[inst->slot[vr].row];
    *k = (int)(vr - var->vr);
    return var;
}

/** The message for a value reference that slot_of refused (unknown, or of another type); fmi2Error. */
static FMU_COLD fmi2Status bad_reference(FMUInstance *inst, const char *func, fmi2ValueReference vr, FMUType type)
{
    static const char *const tname[] = {"Real", "Integer", "Boolean"};
    int k;
    const FMUVariable *var = find(inst, vr, &k);
    if (!var) return fmu_error(inst, "%s: unknown value reference %u", func, vr);
    return fmu_error(inst, "%s: value reference %u (%s) is of type %s, not %s", func, vr, var->name, tname[var->type],
                     tname[type]);
}

/** The message for a Real about to be returned that is not finite (issue 11: no call returns a
 *  non-finite Real with fmi2OK/fmi2Warning); fmi2Error. */
static FMU_COLD fmi2Status nonfinite_value(FMUInstance *inst, const char *func, fmi2ValueReference vr, double x)
{
    int k;
    char nm[96];
    const FMUVariable *var = find(inst, vr, &k);
    return fmu_error(inst, "%s: %s = %g at t = %.17g s is not finite (the model's state is broken)", func,
                     fmu_full_name(var, k, nm, sizeof nm), x, inst->time);
}

/** The message for a variable that may not be set in the current state; fmi2Error. */
static FMU_COLD fmi2Status not_settable(FMUInstance *inst, const char *func, fmi2ValueReference vr)
{
    int k;
    char nm[96];
    const FMUVariable *var = find(inst, vr, &k);
    return fmu_error(inst, "%s: %s cannot be set in state %s (causality/variability)", func,
                     fmu_full_name(var, k, nm, sizeof nm), phase_name(inst->phase));
}

/** The message for a value outside its row's range or not finite (fmu_check_value); fmi2Error. */
static FMU_COLD fmi2Status bad_value(FMUInstance *inst, fmi2ValueReference vr, double x)
{
    int k;
    const FMUVariable *var = find(inst, vr, &k);
    (void)fmu_check_value(inst, var, k, x); /* refuses x (the caller's test failed): writes the message */
    return fmi2Error;
}

/** Refreshes the outputs if any of the nvr value references is a computed output (the outputs are dirty). */
static FMU_COLD fmi2Status refresh_for(FMUInstance *inst, const fmi2ValueReference vr[], size_t nvr)
{
    size_t i;
    for (i = 0; i < nvr; i++)
        if (vr[i] < inst->info->nvr && (inst->slot[vr[i]].flags & FMU_SLOT_COMPUTED)) return refresh(inst);
    return fmi2OK;
}

/** Shared body of fmi2GetReal/Integer/Boolean: O(1) per value (the slot), errors out of line. */
static inline fmi2Status get_values(FMUInstance *inst, const char *func, FMUType type, const fmi2ValueReference vr[],
                                    size_t nvr, void *value)
{
    size_t i;
    fmi2Status s = fmi2OK;
    if (nvr > 0 && (!vr || !value)) return fmu_error(inst, "%s: NULL array argument", func);
    if (inst->dirty) { /* outputs requested: bring them up to date first */
        s = refresh_for(inst, vr, nvr);
        if (s >= fmi2Error) return s;
    }
    for (i = 0; i < nvr; i++) {
        const FMUSlot *sl = slot_of(inst, vr[i], type);
        const char *p;
        if (!sl) return bad_reference(inst, func, vr[i], type);
        p = (const char *)inst->model + sl->offset;
        if (type == FMU_Real) {
            const double x = *(const double *)p;
            if (!isfinite(x)) return nonfinite_value(inst, func, vr[i], x);
            ((double *)value)[i] = x;
        } else {
            ((int *)value)[i] = *(const int *)p;
        }
    }
    return s;
}

/** Value i of a set call's array as the double its range is checked on (a Boolean as 0 or 1). */
static inline double set_value(FMUType type, const void *value, size_t i)
{
    const double x = type == FMU_Real ? ((const double *)value)[i] : (double)((const int *)value)[i];
    return type == FMU_Boolean ? (double)(x != 0.0) : x;
}

/** Stores the nvr values of a set call, all already checked, into the model block `model` at the
 *  offsets of their slots (a Boolean as 0 or 1), and marks the outputs dirty. */
static inline void store_values(FMUInstance *inst, char *model, const FMUSlot *slot, FMUType type,
                                const fmi2ValueReference vr[], size_t nvr, const void *value)
{
    size_t i;
    for (i = 0; i < nvr; i++) {
        char *p = model + slot[vr[i]].offset;
        if (type == FMU_Real) *(double *)p = ((const double *)value)[i];
        else if (type == FMU_Boolean) *(int *)p = ((const int *)value)[i] != 0;
        else *(int *)p = ((const int *)value)[i];
    }
    if (nvr > 0) inst->dirty = 1;
}

/** Shared body of fmi2SetReal/Integer/Boolean; all values are checked before any is stored. */
static inline fmi2Status set_values(FMUInstance *inst, const char *func, FMUType type, const fmi2ValueReference vr[],
                                    size_t nvr, const void *value)
{
    size_t i;
    /* what a variable needs to be settable in this state (the FMI 2.0 CS rules, FMUSlot.flags) */
    const unsigned need = inst->phase == FMU_STEP_COMPLETE ? FMU_SLOT_SET_STEP : FMU_SLOT_SET_INIT;
    if (nvr > 0 && (!vr || !value)) return fmu_error(inst, "%s: NULL array argument", func);
    for (i = 0; i < nvr; i++) {
        const FMUSlot *sl = slot_of(inst, vr[i], type);
        double x;
        if (!sl) return bad_reference(inst, func, vr[i], type);
        if (!(sl->flags & need)) return not_settable(inst, func, vr[i]);
        x = set_value(type, value, i);
        if (!(x >= sl->min && x <= sl->max && isfinite(x))) return bad_value(inst, vr[i], x);
    }
    store_values(inst, (char *)inst->model, inst->slot, type, vr, nvr, value);
    return fmi2OK;
}

/*
 * Fast paths of fmi2Get/SetXXX: a leaf function without calls for the common case (logging of
 * calls off, a legal state, known value references of the right type, no output to refresh,
 * finite values to return / legal values to set). It returns 1 when the call is done, with
 * exactly the effect the general path (get_values / set_values after FMU_BEGIN) would have had
 * with fmi2OK, and 0 otherwise, before storing anything: the general path then does the call
 * from the start, with its messages. The instance's fields are read into locals once, so that
 * the stores into value[] (which might alias them, as far as the compiler knows) do not force
 * reloads.
 */

/** Fast path of a get (see above); 1: done with fmi2OK. */
static inline int get_fast(fmi2Component c, FMUType type, const fmi2ValueReference vr[], size_t nvr, void *value)
{
    const FMUInstance *inst = (const FMUInstance *)c;
    const FMUSlot *slot;
    const char *model;
    unsigned n, computed_stale;
    size_t i;
    if (!inst || !vr || !value || (inst->log_mask & (1u << FMU_LOG_CALLS)) || !(inst->phase & (MASK_Get))) return 0;
    slot = inst->slot;
    model = (const char *)inst->model;
    n = inst->info->nvr;
    computed_stale = inst->dirty ? FMU_SLOT_COMPUTED : 0u; /* an output while dirty: refresh first (general path) */
    for (i = 0; i < nvr; i++) {
        const unsigned r = vr[i];
        const FMUSlot *sl;
        if (r >= n) return 0;
        sl = &slot[r];
        if (sl->type != (unsigned char)type || (sl->flags & computed_stale)) return 0;
        if (type == FMU_Real) {
            const double x = *(const double *)(model + sl->offset);
            if (!isfinite(x)) return 0;
            ((double *)value)[i] = x;
        } else {
            ((int *)value)[i] = *(const int *)(model + sl->offset);
        }
    }
    return 1;
}

/** Fast path of a set (see above): every value checked, then all stored; 1: done with fmi2OK. */
static inline int set_fast(fmi2Component c, FMUType type, const fmi2ValueReference vr[], size_t nvr, const void *value)
{
    FMUInstance *inst = (FMUInstance *)c;
    const FMUSlot *slot;
    char *model;
    unsigned n, need;
    size_t i;
    if (!inst || !vr || !value || (inst->log_mask & (1u << FMU_LOG_CALLS)) || !(inst->phase & (MASK_Set))) return 0;
    slot = inst->slot;
    model = (char *)inst->model;
    n = inst->info->nvr;
    need = inst->phase == FMU_STEP_COMPLETE ? FMU_SLOT_SET_STEP : FMU_SLOT_SET_INIT;
    for (i = 0; i < nvr; i++) {
        const unsigned r = vr[i];
        const FMUSlot *sl;
        double x;
        if (r >= n) return 0;
        sl = &slot[r];
        if (sl->type != (unsigned char)type || !(sl->flags & need)) return 0;
        x = set_value(type, value, i);
        if (!(x >= sl->min && x <= sl->max && isfinite(x))) return 0;
    }
    store_values(inst, model, slot, type, vr, nvr, value);
    return 1;
}

/* The general paths of the fmi2Get/SetXXX functions (defined with them below). */
static fmi2Status get_general_real(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]);
static fmi2Status get_general_integer(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]);
static fmi2Status get_general_boolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]);
static fmi2Status set_general_real(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]);
static fmi2Status set_general_integer(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]);
static fmi2Status set_general_boolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]);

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
    if (!functions) return NULL; /* no logger to tell */
    memset(&tmp, 0, sizeof tmp); /* a stack instance, only to report errors through the logger */
    tmp.cb = *functions;
    tmp.name = (char *)(instanceName ? instanceName : "?");
    tmp.log_mask = loggingOn ? FMU_LOG_MASK_ALL : FMU_LOG_MASK_OFF;
    if (!functions->allocateMemory || !functions->freeMemory)
        why = "the callback functions allocateMemory and freeMemory are required (canNotUseMemoryManagementFunctions=false)";
    else if (!instanceName || !instanceName[0]) why = "instanceName is NULL or empty";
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
    inst->slot = (FMUSlot *)functions->allocateMemory(MODEL_INFO.nvr ? MODEL_INFO.nvr : 1, sizeof *inst->slot);
    inst->spans = (FMUSpan *)functions->allocateMemory(MODEL_INFO.nvars ? MODEL_INFO.nvars : 1, sizeof *inst->spans);
    if (!inst->name || !inst->model || !inst->slot || !inst->spans ||
        fmu_build_index(&MODEL_INFO, inst->slot, inst->spans, &inst->nspans) != 0) {
        fmu_error(&tmp, inst->name && inst->model && inst->slot && inst->spans
                            ? "fmi2Instantiate: the variable table is too large for the value-reference index"
                            : "fmi2Instantiate: out of memory");
        if (inst->name) functions->freeMemory(inst->name);
        if (inst->model) functions->freeMemory(inst->model);
        if (inst->slot) functions->freeMemory(inst->slot);
        if (inst->spans) functions->freeMemory(inst->spans);
        functions->freeMemory(inst);
        return NULL;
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
    f(inst->slot);
    f(inst->spans);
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
    if (fmu_check_outputs_finite(inst, "fmi2ExitInitializationMode", inst->model) != fmi2OK) return settle(inst, fmi2Error);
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
    if (get_fast(c, FMU_Real, vr, nvr, value)) return fmi2OK;
    return get_general_real(c, vr, nvr, value);
}

/** The general path of fmi2GetReal (get_fast declined): call checks, refresh, messages. */
static FMU_COLD fmi2Status get_general_real(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    FMU_BEGIN(fmi2GetReal, MASK_Get);
    return settle(inst, get_values(inst, "fmi2GetReal", FMU_Real, vr, nvr, value));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    if (get_fast(c, FMU_Integer, vr, nvr, value)) return fmi2OK;
    return get_general_integer(c, vr, nvr, value);
}

/** The general path of fmi2GetInteger (get_fast declined): call checks, refresh, messages. */
static FMU_COLD fmi2Status get_general_integer(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    FMU_BEGIN(fmi2GetInteger, MASK_Get);
    return settle(inst, get_values(inst, "fmi2GetInteger", FMU_Integer, vr, nvr, value));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    if (get_fast(c, FMU_Boolean, vr, nvr, value)) return fmi2OK;
    return get_general_boolean(c, vr, nvr, value);
}

/** The general path of fmi2GetBoolean (get_fast declined): call checks, refresh, messages. */
static FMU_COLD fmi2Status get_general_boolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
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
    if (set_fast(c, FMU_Real, vr, nvr, value)) return fmi2OK;
    return set_general_real(c, vr, nvr, value);
}

/** The general path of fmi2SetReal (set_fast declined): call checks, messages. */
static FMU_COLD fmi2Status set_general_real(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    FMU_BEGIN(fmi2SetReal, MASK_Set);
    return settle(inst, set_values(inst, "fmi2SetReal", FMU_Real, vr, nvr, value));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    if (set_fast(c, FMU_Integer, vr, nvr, value)) return fmi2OK;
    return set_general_integer(c, vr, nvr, value);
}

/** The general path of fmi2SetInteger (set_fast declined): call checks, messages. */
static FMU_COLD fmi2Status set_general_integer(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    FMU_BEGIN(fmi2SetInteger, MASK_Set);
    return settle(inst, set_values(inst, "fmi2SetInteger", FMU_Integer, vr, nvr, value));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    if (set_fast(c, FMU_Boolean, vr, nvr, value)) return fmi2OK;
    return set_general_boolean(c, vr, nvr, value);
}

/** The general path of fmi2SetBoolean (set_fast declined): call checks, messages. */
static FMU_COLD fmi2Status set_general_boolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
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

/** Is p exactly one of the FMI states an instance of this framework can be in? (FMU_STEP_FAILED is
 *  never entered: failures are errors.) */
static int legal_phase(FMUPhase p)
{
    switch (p) {
    case FMU_INSTANTIATED: case FMU_INIT_MODE: case FMU_STEP_COMPLETE: case FMU_TERMINATED: case FMU_ERROR: return 1;
    default: return 0;
    }
}

/** Does the header of s say it is a state written by this model (magic, size, GUID, one legal phase)? */
static int valid_state(const FMUInstance *inst, const SavedState *s)
{
    return s && s->magic == STATE_MAGIC && s->size == inst->info->model_size &&
           strncmp(s->guid, MODEL_GUID, sizeof s->guid) == 0 && memchr(s->guid, 0, sizeof s->guid) &&
           legal_phase(s->phase);
}

/**
 * A restored state is untrusted input (issue 11): checks the header (valid_state), the clock,
 * every variable against its table row as fmi2SetXXX would (outputs finite, except in the Error
 * state, where nothing is computed from the model memory), then the model's own checks of its
 * internal state (ModelInfo.validate_state). The model memory is checked in `scratch`, an
 * aligned copy (model_size bytes) the caller provides. fmi2OK or fmi2Error with messages.
 */
static fmi2Status check_saved_state(FMUInstance *inst, const char *func, const SavedState *s, void *scratch)
{
    if (!valid_state(inst, s))
        return fmu_error(inst, "%s: not a state of this model (magic, size, GUID or FMI state %#x)", func,
                         s ? (unsigned)s->phase : 0u);
    if (!isfinite(s->t0) || !isfinite(s->time) || s->time < s->t0 || (s->dirty != 0 && s->dirty != 1))
        return fmu_error(inst, "%s: the state's clock is invalid (start time %g s, time %g s, dirty flag %d)", func, s->t0,
                         s->time, s->dirty);
    memcpy(scratch, s->model, inst->info->model_size);
    if (fmu_check_variables(inst, func, scratch, s->phase != FMU_ERROR) != fmi2OK) return fmi2Error;
    if (inst->info->validate_state(inst, scratch, (int)s->phase) != fmi2OK)
        return fmu_error(inst, "%s: the model refused the state's internal data (see above)", func);
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    const SavedState *s = (const SavedState *)FMUstate;
    void *model;
    FMU_BEGIN(fmi2SetFMUstate, MASK_SetFMUstate);
    if (!valid_state(inst, s)) return settle(inst, fmu_error(inst, "fmi2SetFMUstate: not a state of this model"));
    model = inst->cb.allocateMemory(1, inst->info->model_size);
    if (!model) return settle(inst, fmu_error(inst, "fmi2SetFMUstate: out of memory"));
    if (check_saved_state(inst, "fmi2SetFMUstate", s, model) != fmi2OK) {
        inst->cb.freeMemory(model);
        return settle(inst, fmi2Error);
    }
    inst->cb.freeMemory(inst->model); /* the checked copy becomes the model memory */
    inst->model = model;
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
    SavedState *s, *old;
    void *scratch;
    int ok;
    FMU_BEGIN(fmi2DeSerializeFMUstate, MASK_GetFMUstate);
    if (!serializedState || !FMUstate) return settle(inst, fmu_error(inst, "fmi2DeSerializeFMUstate: NULL argument"));
    if (size != state_bytes(inst))
        return settle(inst, fmu_error(inst, "fmi2DeSerializeFMUstate: %zu bytes given, a state of this model has %zu", size,
                                      state_bytes(inst)));
    s = (SavedState *)inst->cb.allocateMemory(1, size);
    scratch = inst->cb.allocateMemory(1, inst->info->model_size);
    if (!s || !scratch) {
        if (s) inst->cb.freeMemory(s);
        if (scratch) inst->cb.freeMemory(scratch);
        return settle(inst, fmu_error(inst, "fmi2DeSerializeFMUstate: out of memory"));
    }
    memcpy(s, serializedState, size);
    ok = check_saved_state(inst, "fmi2DeSerializeFMUstate", s, scratch) == fmi2OK;
    inst->cb.freeMemory(scratch);
    if (!ok) {
        inst->cb.freeMemory(s);
        return settle(inst, fmu_error(inst, "fmi2DeSerializeFMUstate: the bytes are not a valid state of this model"));
    }
    /* a non-NULL *FMUstate stays the importer's: reused if it is a state of this model, never freed */
    old = (SavedState *)*FMUstate;
    if (old && old->magic == STATE_MAGIC && old->size == inst->info->model_size) {
        memcpy(old, s, size);
        inst->cb.freeMemory(s);
    } else {
        *FMUstate = s;
    }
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
    if (h > inst->info->max_step)
        return settle(inst, fmu_error(inst, "fmi2DoStep: communicationStepSize = %.17g s refused: larger than this FMU's "
                                            "maximum step per call, %g s (split the step)", h, inst->info->max_step));
    if (!isfinite(t) || fabs(t - inst->time) > 1e-9 * fmax(1.0, fabs(inst->time)))
        return settle(inst, fmu_error(inst, "fmi2DoStep: currentCommunicationPoint %.17g does not match the FMU's time %.17g",
                                      t, inst->time));
    if (!isfinite(t + h))
        return settle(inst, fmu_error(inst, "fmi2DoStep: the end of the step t + h = %g is not finite", t + h));
    s = inst->info->do_step(inst, inst->model, t, h);
    if (s >= fmi2Error) return settle(inst, s);
    if (fmu_check_outputs_finite(inst, "fmi2DoStep", inst->model) != fmi2OK) return settle(inst, fmi2Error);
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
