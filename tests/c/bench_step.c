/*
 * bench_step.c — a generic stepping loop for instruction counts (valgrind --tool=callgrind, run
 * by `make bench`): one instance of the FMU it is linked with, NSTEPS steps of 0.25 ms with every
 * Real input driven by small sinusoids and all Real outputs read after each step.
 *
 * usage: bench_step NSTEPS [scalar|batched] [NAME=VALUE ...]
 *   scalar  (default) one fmi2SetReal / fmi2GetReal per scalar variable (the generic worst case);
 *   batched one fmi2SetReal of all Real inputs and one fmi2GetReal of all Real outputs per step,
 *           the way the project's masters (python/ejcosim/master.py, closed_loop_harness.c) call.
 * The input values of all steps are computed before the loop, so that the loop itself does
 * nothing but call the FMU (its count with --toggle-collect=fmi2* is the FMU's own work).
 * NAME=VALUE: scalar Real, Integer or Boolean parameters set before initialisation, e.g.
 * ff_model=1 for the MotionController's elastic feedforward.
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
    /* the optional mode word, then the parameters */
    const int has_mode = argc > 2 && (strcmp(argv[2], "batched") == 0 || strcmp(argv[2], "scalar") == 0);
    const int batched = has_mode && strcmp(argv[2], "batched") == 0, first_param = has_mode ? 3 : 2;
    const double h = 0.00025;
    /* value references of the Real inputs / outputs (scalars, arrays expanded) */
    fmi2ValueReference *vin = (fmi2ValueReference *)calloc(MODEL_INFO.nvr, sizeof *vin);
    fmi2ValueReference *vout = (fmi2ValueReference *)calloc(MODEL_INFO.nvr, sizeof *vout);
    /* element j of each input, for its frequency (1 + j) Hz */
    int *elem = (int *)calloc(MODEL_INFO.nvr, sizeof *elem);
    double *y = (double *)calloc(MODEL_INFO.nvr, sizeof(double)); /* outputs read (unused) */
    double *u;    /* input values, n rows of nin */
    size_t nin = 0, nout = 0, i;
    int k;
    fmi2Component c;
    if (!vin || !vout || !elem || !y) return 1;
    for (i = 0; i < MODEL_INFO.nvars; i++) {
        const FMUVariable *v = &MODEL_INFO.vars[i];
        int j;
        if (v->type != FMU_Real) continue;
        for (j = 0; j < (v->count ? v->count : 1); j++) {
            if (v->causality == FMU_CAUS_input) {
                elem[nin] = j;
                vin[nin++] = v->vr + (unsigned)j;
            } else if (v->causality == FMU_CAUS_output) {
                vout[nout++] = v->vr + (unsigned)j;
            }
        }
    }
    u = (double *)calloc((size_t)n * (nin ? nin : 1), sizeof(double));
    if (!u) return 1;
    for (k = 0; k < n; k++)
        for (i = 0; i < nin; i++) u[(size_t)k * nin + i] = 0.1 * sin(2 * 3.14159265358979 * (1 + elem[i]) * k * h);
    c = fmi2Instantiate("bench", fmi2CoSimulation, MODEL_GUID, "", &cb, fmi2False, fmi2False);
    if (!c || fmi2SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0) != fmi2OK) return 1;
    for (k = first_param; k < argc; k++)
        if (set_parameter(c, argv[k]) != 0) return 1;
    if (fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) return 1;
    for (k = 0; k < n; k++) {
        const double *uk = u + (size_t)k * nin;
        if (batched) {
            if (nin && fmi2SetReal(c, vin, nin, uk) != fmi2OK) return 1;
            if (nout && fmi2GetReal(c, vout, nout, y) != fmi2OK) return 1;
        } else {
            for (i = 0; i < nin; i++)
                if (fmi2SetReal(c, &vin[i], 1, &uk[i]) != fmi2OK) return 1;
            for (i = 0; i < nout; i++)
                if (fmi2GetReal(c, &vout[i], 1, &y[i]) != fmi2OK) return 1;
        }
        if (fmi2DoStep(c, k * h, h, fmi2True) != fmi2OK) return 1;
    }
    fmi2FreeInstance(c);
    free(u);
    free(y);
    free(elem);
    free(vout);
    free(vin);
    return 0;
}
