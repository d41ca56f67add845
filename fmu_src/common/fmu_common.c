/*
 * fmu_common.c — logging and variable-table helpers shared by the FMI entry points, the models
 * and the model-description generator (nothing here depends on a model's GUID).
 */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmu_framework.h"

const char *const FMU_LOG_NAMES[FMU_NLOG] = {"logStatusError", "logStatusWarning", "logEvents", "logCalls"};
const char *const FMU_LOG_DESCRIPTIONS[FMU_NLOG] = {
    "Errors: why a call returned fmi2Error (always reported, also with logging off)",
    "Warnings", "Events: initialisation results, friction stick/slip changes",
    "Every FMI call"};

/* ---------------------------------------------------------------- logging */

/** Formats a message and passes it to the logger, with '%' escaped (the logger's message is a format). */
static void vlog(const FMUInstance *inst, FMULogCategory cat, fmi2Status status, const char *fmt, va_list ap)
{
    char msg[1024], esc[2048];
    size_t i, j = 0;
    if (!inst || !inst->cb.logger || !(inst->log_mask & (1u << cat))) return;
    vsnprintf(msg, sizeof msg, fmt, ap);
    for (i = 0; msg[i] && j + 2 < sizeof esc; i++) {
        if (msg[i] == '%') esc[j++] = '%';
        esc[j++] = msg[i];
    }
    esc[j] = '\0';
    inst->cb.logger(inst->cb.componentEnvironment, inst->name, status, FMU_LOG_NAMES[cat], esc);
}

void fmu_log(const FMUInstance *inst, FMULogCategory cat, const char *fmt, ...)
{
    va_list ap;
    if (!inst || !(inst->log_mask & (1u << cat))) return; /* category off: no formatting work */
    va_start(ap, fmt);
    vlog(inst, cat, cat == FMU_LOG_WARNING ? fmi2Warning : fmi2OK, fmt, ap);
    va_end(ap);
}

fmi2Status fmu_error(const FMUInstance *inst, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog(inst, FMU_LOG_ERROR, fmi2Error, fmt, ap);
    va_end(ap);
    return fmi2Error;
}

const FMUVariable *fmu_find_variable(const ModelInfo *info, unsigned vr, int *element)
{
    size_t lo = 0, hi = info->nvars;
    while (lo < hi) { /* rows are sorted by vr */
        size_t mid = (lo + hi) / 2;
        const FMUVariable *v = &info->vars[mid];
        unsigned n = v->count ? (unsigned)v->count : 1u;
        if (vr < v->vr) hi = mid;
        else if (vr >= v->vr + n) lo = mid + 1;
        else {
            *element = (int)(vr - v->vr);
            return v;
        }
    }
    return NULL;
}

/** Full name of element `k` of `var` ("name" or "name[k+1]") into buf. */
const char *fmu_full_name(const FMUVariable *var, int k, char *buf, size_t n)
{
    if (var->count) snprintf(buf, n, "%s[%d]", var->name, k + 1);
    else snprintf(buf, n, "%s", var->name);
    return buf;
}

fmi2Status fmu_check_value(const FMUInstance *inst, const FMUVariable *var, int element, double value)
{
    char nm[96];
    if (!isfinite(value))
        return fmu_error(inst, "%s = %g refused: not a finite number", fmu_full_name(var, element, nm, sizeof nm), value);
    if (value < var->min || value > var->max)
        return fmu_error(inst, "%s = %.17g refused: outside its legal range [%g, %g] %s",
                         fmu_full_name(var, element, nm, sizeof nm), value, var->min, var->max, var->unit);
    return fmi2OK;
}

