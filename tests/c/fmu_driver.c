/*
 * fmu_driver.c — a generic FMI 2.0 CS driver linked directly with an FMU's sources, run by the
 * tests under AddressSanitizer/UBSan. It exercises the call sequence, bad input, FMU state
 * save/restore and serialization on any model of the package, and checks that a run continued
 * from a saved (and serialized) state is bit-identical to the uninterrupted one.
 * Exit code 0: every expectation held; 1: an expectation failed (printed).
 * usage: fmu_driver NSTEPS
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_framework.h"
#include "guid.h"

/** Number of failed expectations. */
static int failures;

/** Prints the FMU's messages (the logger callback). */
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String cat, fmi2String msg, ...)
{
    va_list ap;
    (void)env;
    (void)status;
    fprintf(stderr, "[%s|%s] ", name, cat);
    va_start(ap, msg);
    vfprintf(stderr, msg, ap);
    va_end(ap);
    fputc('\n', stderr);
}

/** Memory callbacks. */
static void *alloc(size_t n, size_t size) { return calloc(n, size); }

/** Records a failed expectation. */
#define EXPECT(cond)                                                                 \
    do {                                                                             \
        if (!(cond)) {                                                               \
            fprintf(stderr, "EXPECTATION FAILED line %d: %s\n", __LINE__, #cond);   \
            failures++;                                                              \
        }                                                                            \
    } while (0)

/** Sets every Real input to a deterministic excitation at step k. */
static void set_inputs(fmi2Component c, int k)
{
    size_t i;
    for (i = 0; i < MODEL_INFO.nvars; i++) {
        const FMUVariable *v = &MODEL_INFO.vars[i];
        int j, n = v->count ? v->count : 1;
        if (v->causality != FMU_CAUS_input || v->type != FMU_Real) continue;
        for (j = 0; j < n; j++) {
            fmi2ValueReference vr = v->vr + (unsigned)j;
            fmi2Real x = 0.2 * sin(0.013 * k * (j + 1) + j) + (k / 200 % 2 ? 0.1 : -0.1);
            EXPECT(fmi2SetReal(c, &vr, 1, &x) == fmi2OK);
        }
    }
}

/** Reads all Real outputs into out (nvr entries, indexed by value reference). */
static void get_outputs(fmi2Component c, double *out)
{
    size_t i;
    for (i = 0; i < MODEL_INFO.nvars; i++) {
        const FMUVariable *v = &MODEL_INFO.vars[i];
        int j, n = v->count ? v->count : 1;
        if (v->causality != FMU_CAUS_output || v->type != FMU_Real) continue;
        for (j = 0; j < n; j++) {
            fmi2ValueReference vr = v->vr + (unsigned)j;
            EXPECT(fmi2GetReal(c, &vr, 1, &out[vr]) == fmi2OK);
        }
    }
}

/** Instantiates and initialises one instance. */
static fmi2Component start(const fmi2CallbackFunctions *cb, const char *name)
{
    fmi2Component c = fmi2Instantiate(name, fmi2CoSimulation, MODEL_GUID, "file:///tmp", cb, fmi2False, fmi2False);
    EXPECT(c != NULL);
    EXPECT(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c) == fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c) == fmi2OK);
    return c;
}

int main(int argc, char **argv)
{
    const fmi2CallbackFunctions cb = {logger, alloc, free, NULL, NULL};
    const double h = 0.00025;
    int nsteps = argc > 1 ? atoi(argv[1]) : 400, k;
    double *ya = (double *)calloc(MODEL_INFO.nvr, sizeof(double));
    double *yb = (double *)calloc(MODEL_INFO.nvr, sizeof(double));
    fmi2Component a, b, bad;
    fmi2FMUstate st = NULL, st2 = NULL;
    fmi2ValueReference vr_bad = MODEL_INFO.nvr;
    fmi2Real x = 0.0;
    size_t size = 0;
    fmi2Byte *bytes;

    /* instantiation arguments */
    EXPECT(fmi2Instantiate("x", fmi2CoSimulation, "{wrong}", "", &cb, 0, 0) == NULL);
    EXPECT(fmi2Instantiate("", fmi2CoSimulation, MODEL_GUID, "", &cb, 0, 0) == NULL);
    EXPECT(fmi2Instantiate(NULL, fmi2CoSimulation, MODEL_GUID, "", &cb, 0, 0) == NULL);
    EXPECT(fmi2Instantiate("x", fmi2ModelExchange, MODEL_GUID, "", &cb, 0, 0) == NULL);
    EXPECT(fmi2Instantiate("x", fmi2CoSimulation, MODEL_GUID, "", NULL, 0, 0) == NULL);
    EXPECT(strcmp(fmi2GetTypesPlatform(), "default") == 0);
    EXPECT(strcmp(fmi2GetVersion(), "2.0") == 0);

    /* illegal call sequences and bad input, each followed by a reset */
    bad = fmi2Instantiate("bad", fmi2CoSimulation, MODEL_GUID, "", &cb, 0, 1);
    EXPECT(bad != NULL);
    EXPECT(fmi2DoStep(bad, 0.0, h, fmi2True) == fmi2Error);
    EXPECT(fmi2Reset(bad) == fmi2OK);
    EXPECT(fmi2ExitInitializationMode(bad) == fmi2Error);
    EXPECT(fmi2Reset(bad) == fmi2OK);
    EXPECT(fmi2SetReal(bad, &vr_bad, 1, &x) == fmi2Error);
    EXPECT(fmi2Reset(bad) == fmi2OK);
    EXPECT(fmi2GetReal(bad, &vr_bad, 1, &x) == fmi2Error); /* get before initialisation */
    EXPECT(fmi2Reset(bad) == fmi2OK);
    EXPECT(fmi2EnterEventMode(bad) == fmi2Error);
    EXPECT(fmi2GetDirectionalDerivative(bad, NULL, 0, NULL, 0, NULL, NULL) == fmi2Error);
    EXPECT(fmi2Reset(bad) == fmi2OK);
    EXPECT(fmi2SetupExperiment(bad, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
    EXPECT(fmi2EnterInitializationMode(bad) == fmi2OK);
    EXPECT(fmi2ExitInitializationMode(bad) == fmi2OK);
    EXPECT(fmi2DoStep(bad, 1.0, h, fmi2True) == fmi2Error); /* wrong communication point */
    EXPECT(fmi2FreeFMUstate(bad, &st) == fmi2OK);          /* NULL state: no-op */
    {
        fmi2Byte junk[16] = {0};
        EXPECT(fmi2DeSerializeFMUstate(bad, junk, sizeof junk, &st) == fmi2Error);
    }
    EXPECT(fmi2Terminate(bad) == fmi2Error); /* in error state */
    fmi2FreeInstance(bad);

    /* two instances, one interrupted by save/serialize/restore, must agree bit for bit */
    a = start(&cb, "a");
    b = start(&cb, "b");
    for (k = 0; k < nsteps; k++) {
        if (k == nsteps / 2) {
            EXPECT(fmi2GetFMUstate(b, &st) == fmi2OK);
            EXPECT(fmi2SerializedFMUstateSize(b, st, &size) == fmi2OK);
            bytes = (fmi2Byte *)malloc(size);
            EXPECT(fmi2SerializeFMUstate(b, st, bytes, size) == fmi2OK);
            /* run b off on a detour, then restore the deserialized state */
            set_inputs(b, 12345);
            EXPECT(fmi2DoStep(b, k * h, h, fmi2False) == fmi2OK);
            EXPECT(fmi2DeSerializeFMUstate(b, bytes, size, &st2) == fmi2OK);
            EXPECT(fmi2SetFMUstate(b, st2) == fmi2OK);
            free(bytes);
        }
        set_inputs(a, k);
        set_inputs(b, k);
        EXPECT(fmi2DoStep(a, k * h, h, fmi2True) == fmi2OK);
        EXPECT(fmi2DoStep(b, k * h, h, fmi2False) == fmi2OK);
    }
    get_outputs(a, ya);
    get_outputs(b, yb);
    EXPECT(memcmp(ya, yb, MODEL_INFO.nvr * sizeof(double)) == 0);
    EXPECT(fmi2FreeFMUstate(b, &st) == fmi2OK);
    EXPECT(fmi2FreeFMUstate(b, &st2) == fmi2OK);
    {
        fmi2Real t = -1.0;
        fmi2Boolean term = fmi2True;
        EXPECT(fmi2GetRealStatus(a, fmi2LastSuccessfulTime, &t) == fmi2OK && fabs(t - nsteps * h) < 1e-12);
        EXPECT(fmi2GetBooleanStatus(a, fmi2Terminated, &term) == fmi2OK && term == fmi2False);
    }
    EXPECT(fmi2Terminate(a) == fmi2OK);
    EXPECT(fmi2Reset(a) == fmi2OK);
    fmi2FreeInstance(a);
    fmi2FreeInstance(b);
    free(ya);
    free(yb);
    if (failures) fprintf(stderr, "%d expectation(s) failed\n", failures);
    else printf("fmu_driver: all expectations held (%d steps)\n", nsteps);
    return failures ? 1 : 0;
}
