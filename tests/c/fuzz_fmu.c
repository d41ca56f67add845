/*
 * fuzz_fmu.c — a seeded fuzz campaign over the FMI 2.0 API of one FMU, linked directly with the
 * FMU's sources and built with the complete sanitizer set (Makefile SANITIZERS; tests/test_fmu_fuzz.py, `make fuzz`).
 *
 *   sequences  random FMI call sequences with hostile arguments: extreme and non-finite values
 *              (±DBL_MAX, 1e300, 5e-324, NaN, ±inf, each table row's min/max and just outside),
 *              unknown value references, wrong types, NULL arrays, steps of any size, calls in the
 *              wrong state, FMU states taken, restored, serialized and freed in any order;
 *   mutations  serialized FMU states (taken in every FMI state) corrupted by byte flips, hostile
 *              doubles and integers written over a variable or any 8-/4-byte slot, a forged phase,
 *              then deserialized, restored and stepped.
 *
 * Every call is checked against a shadow model of the FMI 2.0 co-simulation state machine:
 *   - a call that is illegal in the current state must return fmi2Error (else: a state-machine
 *     bypass), as must setting a fixed parameter after initialisation;
 *   - every fmi2Error from an instance must come with a logged error message;
 *   - every Real returned with fmi2OK/fmi2Warning must be finite;
 *   - a restored state is exactly one legal FMI state;
 *   - no sequence may take more than TIMEOUT seconds of CPU time (a hang: exit code 3).
 * Before the random campaigns, fixed regressions on the time grid's extremes (grid_extremes): steps
 * of 1e296 s and DBL_MAX, a tiny first step then a normal one, restored states whose grid fields
 * are extreme (a tiny step on the current point, the index at 2^53 or where (n + 1) h_ns
 * overflows, a huge step, NaN or huge origin); each call must be refused with a message or
 * succeed, with the complete sanitizer set watching every conversion.
 * Crashes and sanitizer reports end the process (non-zero exit, ASan/UBSan message on stderr).
 *
 * Built with -DFUZZ_FMI3, the same campaign runs on the FMU's FMI 3.0 entry points (fuzz_fmi3.h).
 *
 * usage: fuzz_fmu SEED NSEQUENCES NMUTATIONS [TIMEOUT_S]
 * Prints one line "fuzz_fmu <model>: ... violations=N" and exits 0 iff N == 0.
 */
#define _POSIX_C_SOURCE 200809L
#include <float.h>
#include <limits.h>
#include <signal.h>
#include <stddef.h>
#include <sys/time.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "fuzz_common.h"

/* ---------------------------------------------------------------- random numbers */

/** xorshift64* generator state (the harness is single-threaded; the FMU code has no globals). */
static uint64_t rng_state = 88172645463325252ull;

/** Next 64 random bits. */
static uint64_t rnd(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 2685821657736338717ull;
}

/** Uniform integer in [0, n). */
static unsigned rndn(unsigned n) { return n ? (unsigned)(rnd() % n) : 0u; }

/** Uniform double in [0, 1). */
static double rndu(void) { return (double)(rnd() >> 11) * (1.0 / 9007199254740992.0); }

/* ---------------------------------------------------------------- bookkeeping */

/** Counters of the campaign. */
typedef struct Stats {
    long calls;        /**< FMI calls made */
    long errors;       /**< calls that returned fmi2Error (expected and unexpected) */
    long steps_ok;     /**< fmi2DoStep calls that returned fmi2OK/fmi2Warning */
    long restored;     /**< mutated states accepted by fmi2DeSerializeFMUstate and fmi2SetFMUstate */
    long refused;      /**< mutated states refused */
    long violations;   /**< broken expectations (the campaign fails if > 0) */
} Stats;

/** Campaign counters (harness state only). */
static Stats stats;
/** Where the current sequence started, for the hang message. */
static volatile sig_atomic_t current_seq = -1;
/** Which campaign is running (0 sequences, 1 mutations, 2 grid extremes), for the messages. */
static volatile sig_atomic_t current_kind = 0;

/** Records a violation with its context. */
static void violation(const char *fmt, ...)
{
    va_list ap;
    stats.violations++;
    if (stats.violations > 20) return; /* enough said */
    fprintf(stderr, "VIOLATION (%s %ld): ", current_kind == 2 ? "grid extreme" : current_kind ? "mutation" : "sequence",
            (long)current_seq);
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
}

/** Arms the hang detector: SIGVTALRM after `seconds` of CPU time (0: disarm). CPU time, not wall
 *  time: on a shared machine a wall-clock limit would measure the other jobs. */
static void watchdog(unsigned seconds)
{
    struct itimerval it;
    memset(&it, 0, sizeof it);
    it.it_value.tv_sec = (time_t)seconds;
    setitimer(ITIMER_VIRTUAL, &it, NULL);
}

/** SIGVTALRM: a sequence took longer than the timeout. */
static void on_alarm(int sig)
{
    static const char msg[] = "HANG: a sequence exceeded the time limit\n";
    (void)sig;
    if (write(2, msg, sizeof msg - 1) < 0) _exit(3);
    _exit(3);
}

/* ---------------------------------------------------------------- the shadow state machine */

/** Shadow of one instance: the FMI state the harness expects, and the master's clock. */
typedef struct Shadow {
    fmi2Component c; /**< the instance */
    Env env;         /**< its logger's record */
    FMUPhase phase;  /**< expected FMI state */
    double t0;       /**< start time (s) */
    double time;     /**< current communication point (s) */
} Shadow;

/** Allowed-state masks of the FMI 2.0 CS state machine (the standard's table, written independently of fmi2_cs.c). */
#define S_ANY (FMU_INSTANTIATED | FMU_INIT_MODE | FMU_STEP_COMPLETE | FMU_TERMINATED | FMU_ERROR)
#define S_GET (FMU_INIT_MODE | FMU_STEP_COMPLETE | FMU_TERMINATED | FMU_ERROR)
#define S_SET (FMU_INSTANTIATED | FMU_INIT_MODE | FMU_STEP_COMPLETE)

/** Checks the outcome of a call: legal-state rule, logged errors; updates the shadow. Returns st. */
static fmi2Status outcome(Shadow *sh, const char *func, unsigned allowed, fmi2Status st, long errors_before)
{
    stats.calls++;
    if (st != fmi2OK && st != fmi2Warning && st != fmi2Error)
        violation("%s returned status %d", func, (int)st);
    if (!(sh->phase & allowed) && st != fmi2Error)
        violation("%s accepted in state %#x (state-machine bypass)", func, (unsigned)sh->phase);
    if (st == fmi2Error) {
        stats.errors++;
        if (sh->env.n_errors == errors_before) violation("%s returned fmi2Error without logging a message", func);
        sh->phase = FMU_ERROR;
    }
    return st;
}

/** Calls `expr` (an FMI call on sh->c), checks it with outcome() and yields its status
 *  (needs a `long errs` in scope). */
#define CALL(sh, func, allowed, expr) ((errs = (sh)->env.n_errors), outcome((sh), func, (allowed), (expr), errs))

/* ---------------------------------------------------------------- hostile values */

/** A hostile or ordinary double for variable row v (or none). */
static double hostile_real(const FMUVariable *v)
{
    static const double special[] = {0.0, -0.0, 1.0, -1.0, DBL_MAX, -DBL_MAX, 1e300, -1e300, 5e-324, -5e-324,
                                     1e-12, 1e-300, 2.25e12, 1e20, -1e20, 1e8, 7.0, 40.0, 999999999.0};
    const unsigned r = rndn(16);
    if (r == 0) return NAN;
    if (r == 1) return rndn(2) ? HUGE_VAL : -HUGE_VAL;
    if (r < 5) return special[rndn(sizeof special / sizeof special[0])];
    if (v && isfinite(v->min) && isfinite(v->max)) {
        const double span = v->max - v->min;
        switch (r) {
        case 5: return v->min;
        case 6: return v->max;
        case 7: return v->min - fmax(fabs(v->min) * 1e-9, 1e-300);
        case 8: return v->max + fmax(fabs(v->max) * 1e-9, 1e-300);
        case 9: return v->min + span * rndu() * rndu() * rndu(); /* near the lower end */
        case 10: return v->max - span * rndu() * rndu() * rndu(); /* near the upper end */
        default: return v->min + span * rndu();
        }
    }
    return (rndu() - 0.5) * pow(10.0, (double)rndn(12));
}

/** A hostile or ordinary int for variable row v (or none). */
static int hostile_int(const FMUVariable *v)
{
    static const int special[] = {0, 1, -1, 2, 6, 7, 8, 9, 40, 999999999, INT_MAX, INT_MIN, 100000000, 10000, 1000, 1001};
    const unsigned r = rndn(8);
    if (r < 3) return special[rndn(sizeof special / sizeof special[0])];
    if (v && isfinite(v->min) && isfinite(v->max) && v->max - v->min < 4e9) {
        if (r == 3) return (int)v->min;
        if (r == 4) return (int)v->max;
        return (int)(v->min + rndn((unsigned)(v->max - v->min) + 1u));
    }
    return (int)rnd();
}

/** A random variable row of the model. */
static const FMUVariable *random_row(void) { return &MODEL_INFO.vars[rndn((unsigned)MODEL_INFO.nvars)]; }

/** A value reference: mostly valid (element of row v), sometimes unknown. */
static fmi2ValueReference random_vr(const FMUVariable *v)
{
    if (rndn(40) == 0) return rndn(2) ? MODEL_INFO.nvr + rndn(100) : 0xffffffffu;
    return v->vr + (v->count ? rndn((unsigned)v->count) : 0u);
}

/** Is variable v settable in state p? (FMI 2.0 CS: inputs in Instantiated, Init and StepComplete;
 *  fixed parameters only before initialisation ends; no String variables here.) */
static int settable(const FMUVariable *v, FMUPhase p)
{
    if (!(p & S_SET)) return 0;
    if (v->causality == FMU_CAUS_input) return 1;
    if (v->causality != FMU_CAUS_parameter) return 0;
    return p != FMU_STEP_COMPLETE || v->variability == FMU_VAR_tunable;
}

/* ---------------------------------------------------------------- reading everything back */

/** All value references of Real variables (filled once). */
static fmi2ValueReference *real_vrs;
/** Number of entries in real_vrs. */
static size_t n_real;

/** Lists the Real value references. */
static void list_reals(void)
{
    size_t i;
    real_vrs = (fmi2ValueReference *)calloc(MODEL_INFO.nvr, sizeof *real_vrs);
    for (i = 0; i < MODEL_INFO.nvars; i++) {
        const FMUVariable *v = &MODEL_INFO.vars[i];
        int k;
        if (v->type != FMU_Real) continue;
        for (k = 0; k < (v->count ? v->count : 1); k++) real_vrs[n_real++] = v->vr + (unsigned)k;
    }
}

/** Gets every Real (if the state allows gets); every value returned with OK/Warning must be finite. */
static void get_all(Shadow *sh, double *buf)
{
    long errs;
    fmi2Status st;
    size_t i;
    if (!(sh->phase & S_GET)) return;
    st = CALL(sh, "fmi2GetReal(all)", S_GET, fmi2GetReal(sh->c, real_vrs, n_real, buf));
    if (st == fmi2OK || st == fmi2Warning)
        for (i = 0; i < n_real; i++)
            if (!isfinite(buf[i])) {
                int k;
                const FMUVariable *v = fmu_find_variable(&MODEL_INFO, real_vrs[i], &k);
                violation("fmi2GetReal returned %s[%d] = %g with status %d", v ? v->name : "?", k + 1, buf[i], (int)st);
                break;
            }
}

/* ---------------------------------------------------------------- one random call */

/** The FMU's documented maximum step (FUZZ_BASELINE: building against older sources
 *  whose ModelInfo has no max_step, to show what the campaign finds there). */
#ifdef FUZZ_BASELINE
#define FUZZ_MAX_STEP 1.0
#else
#define FUZZ_MAX_STEP MODEL_INFO.max_step
#endif

/** Up to this many FMU states held by a sequence. */
#define NSTATES 4

/** After a restore was accepted: the shadow takes the state's FMI state and clock; a phase that
 *  is not exactly one legal state is a state-machine bypass. */
static void restored(Shadow *sh, const void *state)
{
    const uint32_t p = phase_of(state);
    if (!one_legal_phase(p)) {
        violation("a state with phase %#x was restored (state-machine bypass)", p);
        sh->phase = FMU_ERROR;
        return;
    }
    sh->phase = (FMUPhase)p;
    memcpy(&sh->t0, (const char *)state + T0_OFFSET, sizeof sh->t0);
    memcpy(&sh->time, (const char *)state + TIME_OFFSET, sizeof sh->time);
}

/** A communication step: mostly k times the default, sometimes hostile. */
static double random_step(void)
{
    static const double bad[] = {DBL_MAX, 1e300, 2.25e12, 1e6, 1.0, 1.0000000001, 10.0, 0.0, -0.00025, 5e-324, 1e-12,
                                 0.000125, 0.00025 * 4001, 0.00025 * 10001, 0.3333, 1e296};
    const unsigned r = rndn(20);
    if (r < 14) return MODEL_INFO.default_step * (1 + rndn(r < 10 ? 4 : 40));
    if (r == 14) return NAN;
    if (r == 15) return HUGE_VAL;
    if (r == 16) return FUZZ_MAX_STEP * (rndn(2) ? 1.0 : 1.0 + 1e-12);
    return bad[rndn(sizeof bad / sizeof bad[0])];
}

/** One random FMI call on sh, with the states held in st[]. */
static void random_call(Shadow *sh, fmi2FMUstate st[NSTATES], double *buf)
{
    long errs;
    const unsigned op = rndn(100);
    if (sh->phase == FMU_ERROR && rndn(2)) { /* recover, to reach deeper: reset and initialise again */
        CALL(sh, "fmi2Reset", S_ANY, fmi2Reset(sh->c));
        sh->phase = FMU_INSTANTIATED;
        sh->t0 = sh->time = 0.0;
        CALL(sh, "fmi2SetupExperiment", FMU_INSTANTIATED, fmi2SetupExperiment(sh->c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        if (CALL(sh, "fmi2EnterInitializationMode", FMU_INSTANTIATED, fmi2EnterInitializationMode(sh->c)) != fmi2Error)
            sh->phase = FMU_INIT_MODE;
        if (rndn(2) && CALL(sh, "fmi2ExitInitializationMode", FMU_INIT_MODE, fmi2ExitInitializationMode(sh->c)) != fmi2Error)
            sh->phase = FMU_STEP_COMPLETE;
        return;
    }
    if (sh->phase == FMU_STEP_COMPLETE && rndn(3) == 0) { /* go deeper: a legal step, then read everything */
        const double h = MODEL_INFO.default_step * (1 + rndn(4));
        if (CALL(sh, "fmi2DoStep", FMU_STEP_COMPLETE, fmi2DoStep(sh->c, sh->time, h, fmi2False)) != fmi2Error) {
            stats.steps_ok++;
            sh->time += h;
        }
        get_all(sh, buf);
        return;
    }
    if (op < 8) { /* setup experiment */
        const double t0 = rndn(4) ? 0.0 : hostile_real(NULL), tend = rndn(2) ? t0 + 1.0 : hostile_real(NULL);
        if (CALL(sh, "fmi2SetupExperiment", FMU_INSTANTIATED,
                 fmi2SetupExperiment(sh->c, fmi2False, 0.0, t0, (fmi2Boolean)rndn(2), tend)) != fmi2Error)
            sh->t0 = sh->time = t0;
    } else if (op < 14) {
        if (CALL(sh, "fmi2EnterInitializationMode", FMU_INSTANTIATED, fmi2EnterInitializationMode(sh->c)) != fmi2Error)
            sh->phase = FMU_INIT_MODE;
    } else if (op < 20) {
        if (CALL(sh, "fmi2ExitInitializationMode", FMU_INIT_MODE, fmi2ExitInitializationMode(sh->c)) != fmi2Error)
            sh->phase = FMU_STEP_COMPLETE;
    } else if (op < 40) { /* steps */
        const double h = random_step();
        const double t = rndn(30) ? sh->time : hostile_real(NULL);
        if (CALL(sh, "fmi2DoStep", FMU_STEP_COMPLETE, fmi2DoStep(sh->c, t, h, fmi2False)) != fmi2Error) {
            stats.steps_ok++;
            sh->time = t + h;
        }
    } else if (op < 41) {
        if (CALL(sh, "fmi2Terminate", FMU_STEP_COMPLETE, fmi2Terminate(sh->c)) != fmi2Error) sh->phase = FMU_TERMINATED;
    } else if (op < 44) {
        if (CALL(sh, "fmi2Reset", S_ANY, fmi2Reset(sh->c)) != fmi2Error) {
            sh->phase = FMU_INSTANTIATED;
            sh->t0 = sh->time = 0.0;
        }
    } else if (op < 62) { /* set one to three elements of one row, sometimes with the wrong type */
        const FMUVariable *v = random_row();
        fmi2ValueReference vr[3];
        double xr[3];
        int xi[3], ok = 1;
        const size_t n = 1 + rndn(3);
        size_t i;
        const unsigned ty = rndn(10) == 0 ? rndn(3) : (unsigned)v->type;
        for (i = 0; i < n; i++) {
            vr[i] = random_vr(v);
            xr[i] = hostile_real(v);
            xi[i] = ty == FMU_Boolean && rndn(4) ? (int)rndn(2) : hostile_int(v);
            if (vr[i] >= MODEL_INFO.nvr) ok = 0;
        }
        if (ty != (unsigned)v->type || !settable(v, sh->phase)) ok = 0;
        if (ty == FMU_Real) CALL(sh, "fmi2SetReal", ok ? S_ANY : 0u, fmi2SetReal(sh->c, vr, n, xr));
        else if (ty == FMU_Integer) CALL(sh, "fmi2SetInteger", ok ? S_ANY : 0u, fmi2SetInteger(sh->c, vr, n, xi));
        else CALL(sh, "fmi2SetBoolean", ok ? S_ANY : 0u, fmi2SetBoolean(sh->c, vr, n, xi));
    } else if (op < 70) { /* get one element of a random row */
        const FMUVariable *v = random_row();
        fmi2ValueReference vr = random_vr(v);
        double x = 0.0;
        int xi = 0;
        fmi2Status s;
        if (v->type == FMU_Real) {
            s = CALL(sh, "fmi2GetReal", S_GET, fmi2GetReal(sh->c, &vr, 1, &x));
            if (s != fmi2Error && !isfinite(x)) violation("fmi2GetReal returned %s = %g with status %d", v->name, x, (int)s);
        } else if (v->type == FMU_Integer) {
            CALL(sh, "fmi2GetInteger", S_GET, fmi2GetInteger(sh->c, &vr, 1, &xi));
        } else {
            CALL(sh, "fmi2GetBoolean", S_GET, fmi2GetBoolean(sh->c, &vr, 1, &xi));
        }
    } else if (op < 74) {
        get_all(sh, buf);
    } else if (op < 80) { /* take a state (into a fresh or a reused one) */
        CALL(sh, "fmi2GetFMUstate", S_ANY, fmi2GetFMUstate(sh->c, &st[rndn(NSTATES)]));
    } else if (op < 86) { /* restore a state */
        const unsigned k = rndn(NSTATES);
        if (st[k] && CALL(sh, "fmi2SetFMUstate", S_ANY, fmi2SetFMUstate(sh->c, st[k])) != fmi2Error) restored(sh, st[k]);
    } else if (op < 89) { /* free a state */
        const unsigned k = rndn(NSTATES);
        CALL(sh, "fmi2FreeFMUstate", S_ANY, fmi2FreeFMUstate(sh->c, &st[k]));
        if (st[k]) violation("fmi2FreeFMUstate left the pointer non-NULL");
    } else if (op < 94) { /* serialize and deserialize a state, sometimes into an existing one */
        const unsigned k = rndn(NSTATES), j = rndn(NSTATES);
        size_t size = 0;
        if (st[k] && CALL(sh, "fmi2SerializedFMUstateSize", S_ANY, fmi2SerializedFMUstateSize(sh->c, st[k], &size)) != fmi2Error &&
            size > 0 && size < (1u << 20)) {
            fmi2Byte *bytes = (fmi2Byte *)malloc(size);
            if (CALL(sh, "fmi2SerializeFMUstate", S_ANY, fmi2SerializeFMUstate(sh->c, st[k], bytes, size)) != fmi2Error)
                CALL(sh, "fmi2DeSerializeFMUstate", S_ANY, fmi2DeSerializeFMUstate(sh->c, bytes, size, &st[j]));
            free(bytes);
        }
    } else if (op < 96) {
        const fmi2String cats[2] = {"logStatusError", rndn(2) ? "logEvents" : "noSuchCategory"};
        CALL(sh, "fmi2SetDebugLogging", S_ANY, fmi2SetDebugLogging(sh->c, (fmi2Boolean)rndn(2), rndn(3), cats));
    } else if (op < 97) {
#ifndef FUZZ_FMI3
        fmi2Real t;
        fmi2Boolean b;
        CALL(sh, "fmi2GetRealStatus", FMU_STEP_COMPLETE | FMU_TERMINATED,
             fmi2GetRealStatus(sh->c, rndn(2) ? fmi2LastSuccessfulTime : fmi2DoStepStatus, &t));
        CALL(sh, "fmi2GetBooleanStatus", FMU_STEP_COMPLETE | FMU_TERMINATED, fmi2GetBooleanStatus(sh->c, fmi2Terminated, &b));
#else /* FMI 3.0 has no status functions: its functions for what these FMUs lack, always errors */
        CALL(sh, "fmi3EnterEventMode", 0u, (fmi2Status)fmi3EnterEventMode(FZ3(sh->c)));
        CALL(sh, "fmi3EnterStepMode", 0u, (fmi2Status)fmi3EnterStepMode(FZ3(sh->c)));
        CALL(sh, "fmi3EnterConfigurationMode", 0u, (fmi2Status)fmi3EnterConfigurationMode(FZ3(sh->c)));
        CALL(sh, "fmi3GetFloat64(nValues)", 0u, (fmi2Status)fmi3GetFloat64(FZ3(sh->c), real_vrs, 1, buf, 2));
#endif
    } else if (op < 98) { /* NULL arrays, functions not provided: always errors */
        CALL(sh, "fmi2SetReal(NULL)", 0u, fmi2SetReal(sh->c, NULL, 1, NULL));
        CALL(sh, "fmi2GetDirectionalDerivative", 0u, fmi2GetDirectionalDerivative(sh->c, NULL, 0, NULL, 0, NULL, NULL));
#ifndef FUZZ_FMI3
        CALL(sh, "fmi2CancelStep", 0u, fmi2CancelStep(sh->c));
#endif
        CALL(sh, "fmi2SetTime", 0u, fmi2SetTime(sh->c, 1.0));
    } else { /* a forged in-memory state: this instance's state with a mutated phase word */
        fmi2FMUstate forged = NULL;
        const uint32_t p = rndn(3) == 0 ? 0x7eu
                           : rndn(2)    ? 0xffffffffu
                                        : (uint32_t)(1u << rndn(8)) | (uint32_t)(1u << rndn(8));
        const uint32_t ours = FMU_INSTANTIATED;
        if (CALL(sh, "fmi2GetFMUstate", S_ANY, fmi2GetFMUstate(sh->c, &forged)) == fmi2Error) return;
        memcpy((char *)forged + PHASE_OFFSET, &p, sizeof p);
        if (CALL(sh, "fmi2SetFMUstate", S_ANY, fmi2SetFMUstate(sh->c, forged)) != fmi2Error) restored(sh, forged);
        memcpy((char *)forged + PHASE_OFFSET, &ours, sizeof ours);
        CALL(sh, "fmi2FreeFMUstate", S_ANY, fmi2FreeFMUstate(sh->c, &forged));
    }
}

/* ---------------------------------------------------------------- campaigns */

/** Instantiates sh (logging on or off at random). Returns 0 on failure (a violation). */
static int start(Shadow *sh, fmi2CallbackFunctions *cb)
{
    memset(&sh->env, 0, sizeof sh->env);
    sh->env.verbose = getenv("FUZZ_VERBOSE") != NULL;
    *cb = callbacks(&sh->env);
    sh->c = fmi2Instantiate("fuzz", fmi2CoSimulation, MODEL_GUID, "", cb, fmi2False, (fmi2Boolean)rndn(2));
    sh->phase = FMU_INSTANTIATED;
    sh->t0 = sh->time = 0.0;
    if (!sh->c) violation("fmi2Instantiate failed");
    return sh->c != NULL;
}

/** Random call sequences. */
static void sequences(long n, unsigned timeout)
{
    double *buf = (double *)calloc(n_real + 1, sizeof(double));
    long q;
    current_kind = 0;
    for (q = 0; q < n; q++) {
        Shadow sh;
        fmi2CallbackFunctions cb;
        fmi2FMUstate st[NSTATES] = {NULL, NULL, NULL, NULL};
        int k, len = 4 + (int)rndn(40);
        current_seq = q;
        watchdog(timeout);
        if (!start(&sh, &cb)) continue;
        if (rndn(2)) { /* half of the sequences start from an initialised instance */
            long errs;
            CALL(&sh, "fmi2SetupExperiment", FMU_INSTANTIATED, fmi2SetupExperiment(sh.c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
            if (CALL(&sh, "fmi2EnterInitializationMode", FMU_INSTANTIATED, fmi2EnterInitializationMode(sh.c)) != fmi2Error)
                sh.phase = FMU_INIT_MODE;
            for (k = (int)rndn(3); k > 0; k--) random_call(&sh, st, buf);
            if (sh.phase == FMU_INIT_MODE &&
                CALL(&sh, "fmi2ExitInitializationMode", FMU_INIT_MODE, fmi2ExitInitializationMode(sh.c)) != fmi2Error)
                sh.phase = FMU_STEP_COMPLETE;
        }
        for (k = 0; k < len; k++) random_call(&sh, st, buf);
        get_all(&sh, buf);
        for (k = 0; k < NSTATES; k++)
            if (st[k]) fmi2FreeFMUstate(sh.c, &st[k]);
        fmi2FreeInstance(sh.c);
    }
    watchdog(0);
    free(buf);
}

/** Writes n bytes of v at byte offset off of b (of size bytes), clipped. */
static void poke(fmi2Byte *b, size_t size, size_t off, const void *v, size_t n)
{
    if (off >= size) return;
    if (off + n > size) n = size - off;
    memcpy(b + off, v, n);
}

/** Applies 1-4 random mutations to a copy of a serialized state. */
static void mutate(fmi2Byte *b, size_t size)
{
    const size_t header = size - MODEL_INFO.model_size;
    int m, nm = 1 + (int)rndn(4);
    for (m = 0; m < nm; m++) {
        const unsigned kind = rndn(10);
        if (kind < 4) { /* a variable's value */
            const FMUVariable *v = random_row();
            const int k = v->count ? (int)rndn((unsigned)v->count) : 0;
            const size_t off = header + v->offset + (size_t)k * (v->type == FMU_Real ? sizeof(double) : sizeof(int));
            if (v->type == FMU_Real) {
                const double x = hostile_real(v);
                poke(b, size, off, &x, sizeof x);
            } else {
                const int x = hostile_int(v);
                poke(b, size, off, &x, sizeof x);
            }
        } else if (kind < 6) { /* any 8-byte slot of the model memory: a hostile double */
            const double x = hostile_real(NULL);
            poke(b, size, header + 8 * rndn((unsigned)(MODEL_INFO.model_size / 8)), &x, sizeof x);
        } else if (kind < 8) { /* any 4-byte slot: a hostile int */
            const int x = hostile_int(NULL);
            poke(b, size, header + 4 * rndn((unsigned)(MODEL_INFO.model_size / 4)), &x, sizeof x);
        } else if (kind < 9) { /* the header: phase, clock, anything */
            const uint32_t p = rndn(2) ? (uint32_t)rnd() : (uint32_t)(1u << rndn(8)) | (uint32_t)(1u << rndn(8));
            if (rndn(2)) poke(b, size, PHASE_OFFSET, &p, sizeof p);
            else {
                const double x = hostile_real(NULL);
                poke(b, size, 8 * rndn((unsigned)(header / 8)), &x, sizeof x);
            }
        } else { /* random bit flips anywhere */
            int f, nf = 1 + (int)rndn(8);
            for (f = 0; f < nf; f++) b[rndn((unsigned)size)] ^= (fmi2Byte)(1u << rndn(8));
        }
    }
}

/** Mutated serialized states: deserialize, restore, then use the instance. */
static void mutations(long n, unsigned timeout)
{
    Base base;
    double *buf = (double *)calloc(n_real + 1, sizeof(double));
    fmi2Byte *b;
    long q;
    current_kind = 1;
    if (!make_bases(&base)) {
        violation("could not make the base states");
        return;
    }
    b = (fmi2Byte *)malloc(base.size);
    for (q = 0; q < n; q++) {
        Shadow sh;
        fmi2CallbackFunctions cb;
        fmi2FMUstate s[NSTATES] = {NULL, NULL, NULL, NULL}, theirs = NULL;
        long errs;
        int ok, j;
        const unsigned which = rndn(3) ? 2u : rndn(NBASE);
        current_seq = q;
        watchdog(timeout);
        memcpy(b, base.bytes[which], base.size);
        mutate(b, base.size);
        if (!start(&sh, &cb)) continue;
        if (rndn(4) == 0) { /* an importer's own non-NULL pointer: must be neither freed nor written to */
            theirs = malloc(64);
            memset(theirs, 0x5a, 64);
            s[0] = theirs;
        }
        ok = CALL(&sh, "fmi2DeSerializeFMUstate", S_ANY, fmi2DeSerializeFMUstate(sh.c, b, base.size, &s[0])) != fmi2Error;
        if (theirs) {
            const unsigned char *t = (const unsigned char *)theirs;
            int i;
            for (i = 0; i < 64; i++)
                if (t[i] != 0x5a) {
                    violation("fmi2DeSerializeFMUstate wrote into the importer's foreign *FMUstate");
                    break;
                }
            free(theirs); /* ASan reports a double free if the FMU freed it */
            if (s[0] == theirs) s[0] = NULL;
        }
        if (ok) ok = CALL(&sh, "fmi2SetFMUstate", S_ANY, fmi2SetFMUstate(sh.c, s[0])) != fmi2Error;
        if (!ok) {
            stats.refused++;
        } else {
            int k;
            stats.restored++;
            restored(&sh, b);
            get_all(&sh, buf);
            if (sh.phase == FMU_STEP_COMPLETE) { /* a fixed parameter must still be refused after initialisation */
                size_t r;
                for (r = 0; r < MODEL_INFO.nvars; r++) {
                    const FMUVariable *v = &MODEL_INFO.vars[r];
                    if (v->causality == FMU_CAUS_parameter && v->variability == FMU_VAR_fixed && v->type == FMU_Real) {
                        const double x = v->min;
                        const fmi2ValueReference vr = v->vr;
                        CALL(&sh, "fmi2SetReal(fixed parameter)", 0u, fmi2SetReal(sh.c, &vr, 1, &x));
                        break;
                    }
                }
                if (CALL(&sh, "fmi2SetFMUstate", S_ANY, fmi2SetFMUstate(sh.c, s[0])) != fmi2Error) restored(&sh, b);
            }
            for (k = 0; k < 6 && sh.phase == FMU_STEP_COMPLETE; k++) {
                const double h = k < 4 ? MODEL_INFO.default_step : random_step();
                if (CALL(&sh, "fmi2DoStep", FMU_STEP_COMPLETE, fmi2DoStep(sh.c, sh.time, h, fmi2False)) != fmi2Error) {
                    stats.steps_ok++;
                    sh.time += h;
                }
                get_all(&sh, buf);
            }
            for (k = 0; k < 3; k++) random_call(&sh, s, buf);
        }
        for (j = 0; j < NSTATES; j++)
            if (s[j]) fmi2FreeFMUstate(sh.c, &s[j]);
        fmi2FreeInstance(sh.c);
    }
    watchdog(0);
    free(b);
    for (q = 0; q < NBASE; q++) free(base.bytes[q]);
    free(buf);
}

/* ---------------------------------------------------------------- regressions: the grid's extremes */

/** Byte offset of the FMUGrid in serialized state b (size bytes, header first) after steps of
 *  MODEL_INFO.default_step: where its step and whole-nanosecond step follow each other; 0 if none.
 *  (Searched in steps of 4: the model memory starts at the header's flexible array member.) */
static size_t grid_offset(const fmi2Byte *b, size_t size)
{
    const double h = MODEL_INFO.default_step;
    const long long h_ns = 250000; /* default_step = 0.25 ms in whole nanoseconds */
    size_t o;
    for (o = size - MODEL_INFO.model_size - 8; o + sizeof(FMUGrid) <= size; o += 4)
        if (memcmp(b + o + offsetof(FMUGrid, h), &h, sizeof h) == 0 &&
            memcmp(b + o + offsetof(FMUGrid, h_ns), &h_ns, sizeof h_ns) == 0)
            return o;
    return 0;
}

/** Extreme grid case c (0, 1, ...) written into g, whose communication point is `time` (s);
 *  0 when there are no more cases. */
static int extreme_grid(int c, FMUGrid *g, double time)
{
    static const double tiny[] = {5e-324, 1e-300, 1e-200, 1e-20};
    const long long n_max = 9007199254740992LL; /* 2^53 */
    switch (c) {
    case 0: case 1: case 2: case 3: /* a tiny learned step on the current point: (t + h - t_n) / h is huge or inf */
        g->t0 = time; g->h = tiny[c]; g->h_ns = 0; g->n = 0;
        return 1;
    case 4: /* the same at the largest index */
        g->t0 = time; g->h = 1e-300; g->h_ns = 0; g->n = n_max;
        return 1;
    case 5: /* the index where (n + 1) h_ns overflows */
        g->n = LLONG_MAX / g->h_ns;
        g->t0 = time - (double)(g->n * g->h_ns) / 1e9;
        return 1;
    case 6: g->n = n_max; return 1;
    case 7: g->n = LLONG_MAX; return 1;
    case 8: g->n = -1; return 1;
    case 9: g->h = DBL_MAX; g->h_ns = 0; return 1;
    case 10: g->h = 1e296; g->h_ns = 0; return 1;
    case 11: g->h_ns = LLONG_MAX; g->h = (double)LLONG_MAX / 1e9; return 1;
    case 12: g->t0 = -DBL_MAX; return 1;
    case 13: g->t0 = NAN; return 1;
    case 14: g->t0 = HUGE_VAL; return 1;
    case 15: g->fixed = 2; return 1;
    default: return 0;
    }
}

/** Steps tried on a restored extreme grid: normal, huge, tiny, the maximum. */
static const double EXTREME_STEPS[] = {0.00025, 1e296, DBL_MAX, 5e-324, 1.0, 0.00025};

/** The grid regressions (see the header); prints one line with their counts. */
static void grid_extremes(void)
{
    Base base;
    double *buf = (double *)calloc(n_real + 1, sizeof(double));
    fmi2Byte *b;
    size_t off;
    long errs, cases = 0, restored_n = 0, stepped = 0;
    int c;
    unsigned i;
    Shadow sh;
    fmi2CallbackFunctions cb;
    current_kind = 2;
    /* steps of 1e296 s and DBL_MAX on an initialised instance: refused; a tiny first step, then normal ones */
    for (i = 0; i < 3; i++) {
        const double h = i == 0 ? 1e296 : i == 1 ? DBL_MAX : 5e-324;
        if (!start(&sh, &cb)) break;
        CALL(&sh, "fmi2SetupExperiment", FMU_INSTANTIATED, fmi2SetupExperiment(sh.c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        CALL(&sh, "fmi2EnterInitializationMode", FMU_INSTANTIATED, fmi2EnterInitializationMode(sh.c));
        sh.phase = FMU_INIT_MODE;
        if (CALL(&sh, "fmi2ExitInitializationMode", FMU_INIT_MODE, fmi2ExitInitializationMode(sh.c)) != fmi2Error)
            sh.phase = FMU_STEP_COMPLETE;
        cases++;
        if (CALL(&sh, "fmi2DoStep", FMU_STEP_COMPLETE, fmi2DoStep(sh.c, 0.0, h, fmi2False)) != fmi2Error) {
            if (i < 2) violation("fmi2DoStep accepted h = %g s (more than the maximum step)", h);
            sh.time = h;
            for (c = 0; c < 3 && sh.phase == FMU_STEP_COMPLETE; c++) {
                if (CALL(&sh, "fmi2DoStep", FMU_STEP_COMPLETE, fmi2DoStep(sh.c, sh.time, 0.00025, fmi2False)) != fmi2Error) {
                    sh.time += 0.00025;
                    stepped++;
                }
                get_all(&sh, buf);
            }
        }
        fmi2FreeInstance(sh.c);
    }
    /* restored states with extreme grid fields */
    if (!make_bases(&base)) {
        violation("could not make the base states");
        return;
    }
    off = grid_offset(base.bytes[2], base.size);
    if (!off) violation("the grid was not found in the model memory");
    b = (fmi2Byte *)malloc(base.size);
    for (c = 0; off; c++) {
        FMUGrid g;
        fmi2FMUstate s = NULL;
        double time;
        memcpy(b, base.bytes[2], base.size);
        memcpy(&g, b + off, sizeof g);
        memcpy(&time, b + TIME_OFFSET, sizeof time);
        if (!extreme_grid(c, &g, time)) break;
        memcpy(b + off, &g, sizeof g);
        current_seq = c;
        cases++;
        if (!start(&sh, &cb)) break;
        if (CALL(&sh, "fmi2DeSerializeFMUstate", S_ANY, fmi2DeSerializeFMUstate(sh.c, b, base.size, &s)) != fmi2Error &&
            CALL(&sh, "fmi2SetFMUstate", S_ANY, fmi2SetFMUstate(sh.c, s)) != fmi2Error) {
            restored(&sh, b);
            restored_n++;
            for (i = 0; i < sizeof EXTREME_STEPS / sizeof EXTREME_STEPS[0] && sh.phase == FMU_STEP_COMPLETE; i++) {
                const double h = EXTREME_STEPS[i];
                if (CALL(&sh, "fmi2DoStep", FMU_STEP_COMPLETE, fmi2DoStep(sh.c, sh.time, h, fmi2False)) != fmi2Error) {
                    if (h > MODEL_INFO.max_step) violation("fmi2DoStep accepted h = %g s on a restored grid", h);
                    sh.time += h;
                    stepped++;
                }
                get_all(&sh, buf);
            }
        }
        if (s) fmi2FreeFMUstate(sh.c, &s);
        fmi2FreeInstance(sh.c);
    }
    printf("grid extremes %s: cases=%ld restored=%ld steps_ok=%ld\n", MODEL_INFO.identifier, cases, restored_n, stepped);
    free(b);
    for (c = 0; c < NBASE; c++) free(base.bytes[c]);
    free(buf);
}

#ifndef FUZZ_FMI3
/** Instantiation without memory callbacks but with a logger: NULL, with a message. */
static void instantiate_checks(void)
{
    Env env = {0, 0};
    fmi2CallbackFunctions cb = callbacks(&env);
    cb.allocateMemory = NULL;
    if (fmi2Instantiate("x", fmi2CoSimulation, MODEL_GUID, "", &cb, fmi2False, fmi2False) != NULL)
        violation("fmi2Instantiate accepted allocateMemory = NULL");
    if (env.n_errors == 0) violation("fmi2Instantiate with allocateMemory = NULL returned NULL without logging");
}
#endif

int main(int argc, char **argv)
{
    const long seed = argc > 1 ? atol(argv[1]) : 1, nseq = argc > 2 ? atol(argv[2]) : 1000,
               nmut = argc > 3 ? atol(argv[3]) : 1000;
    const unsigned timeout = argc > 4 ? (unsigned)atoi(argv[4]) : 2u;
    struct timespec t0, t1;
    signal(SIGVTALRM, on_alarm);
    rng_state ^= (uint64_t)seed * 0x9e3779b97f4a7c15ull;
    if (!rng_state) rng_state = 1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    list_reals();
#ifndef FUZZ_FMI3 /* FMI 3.0 has no memory callbacks */
    instantiate_checks();
#endif
    grid_extremes();
    sequences(nseq, timeout);
    mutations(nmut, timeout);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    printf("fuzz_fmu %s: seed=%ld sequences=%ld mutations=%ld calls=%ld errors=%ld steps_ok=%ld restored=%ld "
           "refused=%ld violations=%ld time=%.1fs\n",
           MODEL_INFO.identifier, seed, nseq, nmut, stats.calls, stats.errors, stats.steps_ok, stats.restored,
           stats.refused, stats.violations, (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec));
    free(real_vrs);
    return stats.violations ? 1 : 0;
}
