/*
 * ejcosim_loop.c — the stepping loop of the fmpy master (ejcosim.master.loops) in compiled code:
 * one call steps a whole chunk of communication steps.
 *
 * fmpy loads the FMUs' binaries, instantiates, sets the parameters and initialises; the master
 * then hands this loop the FMI function pointers of the loaded binaries, the component handles
 * and its plan (ejcosim.master.recording.plan: value references, buffers, order), and the loop
 * makes exactly the FMI calls of the master's Python loop (ejcosim.master.loops.python_loop), in
 * the same order, with the same value references, times and buffers. Per step k:
 *
 *   - the stimuli of step k: one fmi2SetReal of one value each;
 *   - Gauss-Seidel, per component in step order: one fmi2GetReal per source group into the
 *     component's input row, its unit conversions on that row, one fmi2SetReal of its inputs and
 *     its fmi2DoStep(t_k, h_k);
 *   - Jacobi: every component's gets first (every output at t_k is read before any input is
 *     set), then per component its conversions, its fmi2SetReal and its fmi2DoStep(t_k, h_k);
 *   - one fmi2GetReal per recorder (recorded outputs no transfer carries) into its row.
 *
 * A component's input row is row (k - kbuf) of its history buffer (row = doubles per row) or,
 * without history (row = 0), one fixed buffer. The loop stops at the first call that returns
 * more than fmi2Warning and reports the step, the component and the call, from which the master
 * raises the same MasterError as its Python loop.
 *
 * Each component is called through its own FMI version's functions (its v3 flag): FMI 3.0's
 * fmi3GetFloat64 / fmi3SetFloat64 (with nValues = the number of value references: every variable
 * is a scalar) and fmi3DoStep (whose event, terminate and early-return results the package's FMUs
 * never set), with the same arguments otherwise, so that one system may mix both versions.
 *
 * Compiled at first use by ejcosim.master.cbuild (C99, -Wall -Wextra -Wpedantic -Werror); no global
 * mutable state: everything is in the caller's plan and state.
 */
#include <stddef.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

/** Version of the structures below; the Python side (ejcosim/master/_loop/__init__.py) checks it. */
#define EJL_ABI 3

/** A function pointer of either FMI version, stored untyped and called through its own type. */
typedef void (*EjlFn)(void);

/** Call codes reported in EjlState.call when a call fails. */
enum {
    EJL_GET = 0,      /**< fmi2GetReal of a source group (component: the source) at t_k */
    EJL_SET = 1,      /**< fmi2SetReal of a component's inputs at t_k */
    EJL_STEP = 2,     /**< fmi2DoStep at t_k */
    EJL_STIMULUS = 3, /**< fmi2SetReal of a stimulus at t_k */
    EJL_RECORD = 4    /**< fmi2GetReal of a recorder at t_{k+1} */
};

/** One source group of a component's inputs: one fmi2GetReal of n outputs of one source. */
typedef struct EjlGroup {
    fmi2Component src;            /**< the source instance */
    EjlFn get;                    /**< the source's fmi2GetReal / fmi3GetFloat64 */
    const fmi2ValueReference *vr; /**< the source's output value references (n) */
    size_t n;                     /**< number of values fetched (inputs, then recorded outputs) */
    size_t off;                   /**< offset of the values in the destination's row (doubles) */
    int src_index;                /**< the source's index in step order (for error reports) */
    int v3;                       /**< 1: the source is an FMI 3.0 FMU */
} EjlGroup;

/** A unit conversion of one input value in a component's row, before its fmi2SetReal:
 *  value_to = (value_from * factor_from + offset_from - offset_to) / factor_to (SSP 1.0 units). */
typedef struct EjlScale {
    size_t index;       /**< the value's index in the row (doubles) */
    double factor_from; /**< the source unit's factor to SI (SI per unit) */
    double offset_from; /**< the source unit's offset (SI) */
    double offset_to;   /**< the destination unit's offset (SI) */
    double factor_to;   /**< the destination unit's factor to SI (SI per unit) */
} EjlScale;

/** One component in step order: its instance, functions, inputs and their buffer. */
typedef struct EjlComp {
    fmi2Component c;                 /**< the instance */
    EjlFn set;                       /**< its fmi2SetReal / fmi3SetFloat64 */
    EjlFn step;                      /**< its fmi2DoStep / fmi3DoStep */
    const fmi2ValueReference *in_vr; /**< its connected Real inputs (n_in; the row's first values) */
    size_t n_in;                     /**< number of connected inputs (0: no fmi2SetReal) */
    double *base;                    /**< the input buffer: row 0 of the history, or the fixed row */
    size_t row;                      /**< doubles per history row; 0: one fixed row for every step */
    const EjlGroup *groups;          /**< its source groups (ng) */
    size_t ng;                       /**< number of source groups */
    int v3;                          /**< 1: an FMI 3.0 FMU */
    const EjlScale *scale;           /**< unit conversions of row values before the set (nscale) */
    size_t nscale;                   /**< number of conversions */
} EjlComp;

/** Recorded outputs of one component that no transfer carries: one fmi2GetReal per step. */
typedef struct EjlRecorder {
    fmi2Component c;              /**< the instance */
    EjlFn get;                    /**< its fmi2GetReal / fmi3GetFloat64 */
    const fmi2ValueReference *vr; /**< the outputs' value references (n) */
    size_t n;                     /**< number of outputs (the row width, doubles) */
    double *base;                 /**< row 0 of the buffer (rows of n doubles, row k - kbuf) */
    int comp;                     /**< the component's index in step order (for error reports) */
    int v3;                       /**< 1: an FMI 3.0 FMU */
} EjlRecorder;

/** A stimulus: one value set into an unconnected Real input before the transfers of a step. */
typedef struct EjlEvent {
    long step;             /**< step index k at which it is applied */
    fmi2Component c;       /**< the instance */
    EjlFn set;             /**< its fmi2SetReal / fmi3SetFloat64 */
    fmi2ValueReference vr; /**< the input's value reference */
    double value;          /**< the value (the input's unit) */
    int comp;              /**< the component's index in step order (for error reports) */
    int v3;                /**< 1: an FMI 3.0 FMU */
} EjlEvent;

/** The whole plan of a run: components, recorders, stimuli and the clock. */
typedef struct EjlPlan {
    const EjlComp *comps;    /**< the components in step order (ncomp) */
    size_t ncomp;            /**< number of components */
    int jacobi;              /**< 1: Jacobi (all transfers, then all steps); 0: Gauss-Seidel */
    const EjlRecorder *rec;  /**< the recorders (nrec) */
    size_t nrec;             /**< number of recorders */
    const EjlEvent *events;  /**< the stimuli sorted by step (nev) */
    size_t nev;              /**< number of stimuli */
    const double *t;         /**< communication points t_0 ... t_n (s) */
    const double *h;         /**< step sizes h_0 ... h_{n-1} passed to fmi2DoStep (s) */
} EjlPlan;

/** The loop's running state, kept by the caller between chunks, and the failure report. */
typedef struct EjlState {
    size_t ev; /**< next stimulus to apply (index into EjlPlan.events) */
    long k;    /**< on failure: the step index at which the call failed */
    int comp;  /**< on failure: the index (step order) of the component whose call failed */
    int call;  /**< on failure: the call (EJL_GET ... EJL_RECORD) */
} EjlState;

/** The structure version EJL_ABI, for the caller's check. */
int ejl_abi(void);
/** sizeof of structure `which` (0 group, 1 comp, 2 recorder, 3 event, 4 plan, 5 state, 6 scale); 0 else. */
size_t ejl_sizeof(int which);
/** Steps k0 <= k < k1 (rows k - kbuf of the buffers); 0 if every call succeeded, else 1 with the
 *  failure in *s. */
int ejl_run(const EjlPlan *p, long kbuf, long k0, long k1, EjlState *s);

int ejl_abi(void) { return EJL_ABI; }

size_t ejl_sizeof(int which)
{
    switch (which) {
    case 0: return sizeof(EjlGroup);
    case 1: return sizeof(EjlComp);
    case 2: return sizeof(EjlRecorder);
    case 3: return sizeof(EjlEvent);
    case 4: return sizeof(EjlPlan);
    case 5: return sizeof(EjlState);
    case 6: return sizeof(EjlScale);
    default: return 0;
    }
}

/** fmi2GetReal / fmi3GetFloat64 `get` of n values; 1 if it returned more than a warning. */
static int get_real(EjlFn get, int v3, fmi2Component c, const fmi2ValueReference *vr, size_t n, double *out)
{
    if (v3) return (int)((fmi3GetFloat64TYPE *)get)(c, vr, n, out, n) > (int)fmi3Warning;
    return (int)((fmi2GetRealTYPE *)get)(c, vr, n, out) > (int)fmi2Warning;
}

/** fmi2SetReal / fmi3SetFloat64 `set` of n values; 1 if it returned more than a warning. */
static int set_real(EjlFn set, int v3, fmi2Component c, const fmi2ValueReference *vr, size_t n, const double *in)
{
    if (v3) return (int)((fmi3SetFloat64TYPE *)set)(c, vr, n, in, n) > (int)fmi3Warning;
    return (int)((fmi2SetRealTYPE *)set)(c, vr, n, in) > (int)fmi2Warning;
}

/** fmi2DoStep / fmi3DoStep of component cp from t over h (s); 1 if it returned more than a warning. */
static int do_step(const EjlComp *cp, double t, double h)
{
    if (cp->v3) {
        fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
        fmi3Float64 last = t;
        return (int)((fmi3DoStepTYPE *)cp->step)(cp->c, t, h, fmi3True, &event, &terminate, &early, &last) >
               (int)fmi3Warning;
    }
    return (int)((fmi2DoStepTYPE *)cp->step)(cp->c, t, h, fmi2True) > (int)fmi2Warning;
}

/** Records a failure of call `call` of component `comp` at step k in *s; returns 1. */
static int fail(EjlState *s, long k, int comp, int call)
{
    s->k = k;
    s->comp = comp;
    s->call = call;
    return 1;
}

/** Component i's gets of step k into row r: one per source group. */
static int fetch(const EjlPlan *p, size_t i, size_t r, long k, EjlState *s)
{
    const EjlComp *c = &p->comps[i];
    double *row = c->base + r * c->row;
    size_t g;
    for (g = 0; g < c->ng; g++) {
        const EjlGroup *gr = &c->groups[g];
        if (get_real(gr->get, gr->v3, gr->src, gr->vr, gr->n, row + gr->off)) return fail(s, k, gr->src_index, EJL_GET);
    }
    return 0;
}

/** Component i's inputs of step k from row r: its unit conversions, then its fmi2SetReal. */
static int put(const EjlPlan *p, size_t i, size_t r, long k, EjlState *s)
{
    const EjlComp *c = &p->comps[i];
    double *row = c->base + r * c->row;
    size_t j;
    for (j = 0; j < c->nscale; j++) {
        const EjlScale *sc = &c->scale[j];
        row[sc->index] = (row[sc->index] * sc->factor_from + sc->offset_from - sc->offset_to) / sc->factor_to;
    }
    if (c->n_in && set_real(c->set, c->v3, c->c, c->in_vr, c->n_in, row)) return fail(s, k, (int)i, EJL_SET);
    return 0;
}

int ejl_run(const EjlPlan *p, long kbuf, long k0, long k1, EjlState *s)
{
    long k;
    size_t i;
    for (k = k0; k < k1; k++) {
        const size_t r = (size_t)(k - kbuf); /* this step's row in the buffers */
        const double t = p->t[k], h = p->h[k];
        while (s->ev < p->nev && p->events[s->ev].step == k) { /* stimuli of step k */
            const EjlEvent *e = &p->events[s->ev];
            if (set_real(e->set, e->v3, e->c, &e->vr, 1, &e->value)) return fail(s, k, e->comp, EJL_STIMULUS);
            s->ev++;
        }
        if (p->jacobi) { /* every output at t_k read before any input is set, then set and step */
            for (i = 0; i < p->ncomp; i++)
                if (fetch(p, i, r, k, s)) return 1;
            for (i = 0; i < p->ncomp; i++) {
                if (put(p, i, r, k, s)) return 1;
                if (do_step(&p->comps[i], t, h)) return fail(s, k, (int)i, EJL_STEP);
            }
        } else { /* Gauss-Seidel: each takes the latest outputs just before its own step */
            for (i = 0; i < p->ncomp; i++) {
                if (fetch(p, i, r, k, s) || put(p, i, r, k, s)) return 1;
                if (do_step(&p->comps[i], t, h)) return fail(s, k, (int)i, EJL_STEP);
            }
        }
        for (i = 0; i < p->nrec; i++) { /* recorded outputs no transfer carries, at t_{k+1} */
            const EjlRecorder *rc = &p->rec[i];
            if (get_real(rc->get, rc->v3, rc->c, rc->vr, rc->n, rc->base + r * rc->n)) return fail(s, k, rc->comp, EJL_RECORD);
        }
    }
    return 0;
}
