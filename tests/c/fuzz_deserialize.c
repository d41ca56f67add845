/*
 * fuzz_deserialize.c — libFuzzer target for fmi2DeSerializeFMUstate and fmi2SetFMUstate of one
 * FMU, built with clang -fsanitize=fuzzer and the complete sanitizer set (Makefile SANITIZERS:
 * address, undefined, float-cast-overflow, float-divide-by-zero) against the FMU's sources
 * (tests/test_fmu_fuzz.py, `make fuzz`).
 *
 * Input: byte 0 chooses the interpretation. Odd: the rest is the serialized state itself (any
 * length). Even: a base state (taken in one of the five FMI states, byte 0 / 2 mod 5) patched by
 * the rest, in records of 10 bytes: a 16-bit offset into the state and 8 bytes written there — so
 * the fuzzer explores states that pass the header checks. The state is deserialized, restored,
 * read back and stepped: up to STEPS fmi2DoStep/fmi2GetReal pairs whose step sizes the input's
 * last two bytes choose (3 bits each) from HOSTILE_STEPS — the default step, tiny steps that a
 * learned grid takes, the maximum step, 1e296 and DBL_MAX — so a restored grid meets every kind
 * of step under the complete sanitizer set. The harness aborts (a finding for libFuzzer) if a call returns fmi2Error
 * without a logged message, if a restored state is not exactly one legal FMI state, or if a Real
 * is returned non-finite with fmi2OK/fmi2Warning; crashes, sanitizer reports and timeouts
 * (-timeout=2) are findings by themselves.
 */
#include <float.h>

#include "fuzz_common.h"

/** fmi2DoStep calls after a restore. */
#define STEPS 4
/** The step sizes the input chooses from (s). */
static const double HOSTILE_STEPS[8] = {0.00025, 0.0005, 5e-324, 1e-300, 1e-12, 1.0, 1e296, DBL_MAX};

/** The base states, made once by LLVMFuzzerInitialize (harness state; the FMU code has no globals). */
static Base base;
/** Value references of every Real variable, and their number. */
static fmi2ValueReference *reals;
static size_t nreals;

/** Stops the run with a message: libFuzzer saves the input that caused it. */
static void finding(const char *what)
{
    fprintf(stderr, "FINDING: %s\n", what);
    abort();
}

/** Checks that an fmi2Error came with a message. */
static fmi2Status checked(fmi2Status st, const Env *env, long before)
{
    if (st == fmi2Error && env->n_errors == before) finding("fmi2Error without a logged message");
    return st;
}

/** Reads every Real; values returned with OK/Warning must be finite. */
static void read_back(fmi2Component c, const Env *env, double *buf)
{
    size_t i;
    const long before = env->n_errors;
    if (checked(fmi2GetReal(c, reals, nreals, buf), env, before) == fmi2Error) return;
    for (i = 0; i < nreals; i++)
        if (!isfinite(buf[i])) finding("a non-finite Real returned with fmi2OK");
}

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    size_t i;
    (void)argc;
    (void)argv;
    if (!make_bases(&base)) finding("could not make the base states");
    reals = (fmi2ValueReference *)calloc(MODEL_INFO.nvr, sizeof *reals);
    for (i = 0; i < MODEL_INFO.nvars; i++) {
        const FMUVariable *v = &MODEL_INFO.vars[i];
        int k;
        if (v->type == FMU_Real)
            for (k = 0; k < (v->count ? v->count : 1); k++) reals[nreals++] = v->vr + (unsigned)k;
    }
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    Env env = {0, 0};
    fmi2CallbackFunctions cb = callbacks(&env);
    fmi2Component c;
    fmi2FMUstate s = NULL;
    fmi2Byte *bytes;
    size_t n, i;
    double *buf;
    long before;
    if (size < 1) return 0;
    if (data[0] & 1) {
        n = size - 1;
        bytes = (fmi2Byte *)malloc(n ? n : 1);
        memcpy(bytes, data + 1, n);
    } else {
        n = base.size;
        bytes = (fmi2Byte *)malloc(n);
        memcpy(bytes, base.bytes[(data[0] / 2) % NBASE], n);
        for (i = 1; i + 10 <= size; i += 10) {
            const size_t off = ((size_t)data[i] | (size_t)data[i + 1] << 8) % n;
            const size_t len = off + 8 <= n ? 8 : n - off;
            memcpy(bytes + off, data + i + 2, len);
        }
    }
    buf = (double *)calloc(nreals + 1, sizeof *buf);
    c = fmi2Instantiate("fuzz", fmi2CoSimulation, MODEL_GUID, "", &cb, fmi2False, fmi2False);
    if (!c) finding("fmi2Instantiate failed");
    before = env.n_errors;
    if (checked(fmi2DeSerializeFMUstate(c, bytes, n, &s), &env, before) == fmi2OK) {
        before = env.n_errors;
        if (checked(fmi2SetFMUstate(c, s), &env, before) == fmi2OK) {
            const uint32_t p = phase_of(bytes);
            if (!one_legal_phase(p)) finding("a state with an illegal phase word was restored");
            if (p != FMU_INSTANTIATED) read_back(c, &env, buf);
            if (p == FMU_STEP_COMPLETE) {
                /* the steps: 3 bits each of the input's last two bytes (all default steps if shorter) */
                const unsigned sel = size >= 3 ? (unsigned)data[size - 1] << 8 | data[size - 2] : 0u;
                double t;
                int k;
                memcpy(&t, bytes + TIME_OFFSET, sizeof t);
                for (k = 0; k < STEPS; k++) {
                    const double h = HOSTILE_STEPS[(sel >> (3 * k)) & 7u];
                    before = env.n_errors;
                    if (checked(fmi2DoStep(c, t, h, fmi2False), &env, before) != fmi2OK) break;
                    if (h > MODEL_INFO.max_step) finding("fmi2DoStep accepted a step above the maximum step");
                    t += h;
                    read_back(c, &env, buf);
                }
            }
        }
        fmi2FreeFMUstate(c, &s);
    }
    fmi2FreeInstance(c);
    free(buf);
    free(bytes);
    return 0;
}
