/*
 * bench_step.c — a generic stepping loop for instruction counts (valgrind --tool=callgrind, run
 * by `make bench`): one instance of the FMU it is linked with, NSTEPS steps of 0.25 ms with every
 * Real input driven by small sinusoids and all Real outputs read after each step.
 * usage: bench_step NSTEPS [NAME=VALUE ...]   (scalar Real, Integer or Boolean parameters set
 *        before initialisation, e.g. ff_model=1 for the MotionController's elastic feedforward)
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_framework.h"
#include "guid.h"

/** Memory callback. */
static void *alloc(size_t n, size_t size) { return calloc(n, size); }

/** Logger callback: prints errors. */
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String cat, fmi2String msg, ...)
{
    (void)env;
    (void)cat;
    if (status >= fmi2Error) fprintf(stderr, "%s: %s\n", name, msg);
}

/** Sets the scalar parameter given as "NAME=VALUE" before initialisation; 0 on success. */
static int set_parameter(fmi2Component c, const char *arg)
{
    size_t i, len;
    const char *eq = strchr(arg, '=');
    if (!eq) return 1;
    len = (size_t)(eq - arg);
    for (i = 0; i < MODEL_INFO.nvars; i++) {
        const FMUVariable *v = &MODEL_INFO.vars[i];
        fmi2ValueReference vr = v->vr;
        if (v->count || strlen(v->name) != len || strncmp(v->name, arg, len) != 0) continue;
        if (v->type == FMU_Real) {
            fmi2Real x = atof(eq + 1);
            return fmi2SetReal(c, &vr, 1, &x) != fmi2OK;
        } else {
            fmi2Integer x = atoi(eq + 1);
            if (v->type == FMU_Integer) return fmi2SetInteger(c, &vr, 1, &x) != fmi2OK;
            return fmi2SetBoolean(c, &vr, 1, &x) != fmi2OK;
        }
    }
    fprintf(stderr, "no scalar variable %.*s\n", (int)len, arg);
    return 1;
}

int main(int argc, char **argv)
{
    const fmi2CallbackFunctions cb = {logger, alloc, free, NULL, NULL};
    const int n = argc > 1 ? atoi(argv[1]) : 1000;
    const double h = 0.00025;
    double *y = (double *)calloc(MODEL_INFO.nvr, sizeof(double));
    fmi2Component c = fmi2Instantiate("bench", fmi2CoSimulation, MODEL_GUID, "", &cb, fmi2False, fmi2False);
    int k;
    size_t i;
    if (!c || !y || fmi2SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0) != fmi2OK) return 1;
    for (k = 2; k < argc; k++)
        if (set_parameter(c, argv[k]) != 0) return 1;
    if (fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) return 1;
    for (k = 0; k < n; k++) {
        for (i = 0; i < MODEL_INFO.nvars; i++) {
            const FMUVariable *v = &MODEL_INFO.vars[i];
            int j;
            for (j = 0; j < (v->count ? v->count : 1); j++) {
                fmi2ValueReference vr = v->vr + (unsigned)j;
                if (v->causality == FMU_CAUS_input && v->type == FMU_Real) {
                    fmi2Real x = 0.1 * sin(2 * 3.14159265358979 * (1 + j) * k * h);
                    if (fmi2SetReal(c, &vr, 1, &x) != fmi2OK) return 1;
                } else if (v->causality == FMU_CAUS_output && v->type == FMU_Real) {
                    if (fmi2GetReal(c, &vr, 1, &y[vr]) != fmi2OK) return 1;
                }
            }
        }
        if (fmi2DoStep(c, k * h, h, fmi2True) != fmi2OK) return 1;
    }
    fmi2FreeInstance(c);
    free(y);
    return 0;
}
