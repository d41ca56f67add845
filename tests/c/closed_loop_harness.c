/*
 * closed_loop_harness.c — the floor of the fmpy master's cost: a minimal C master that loads the
 * built FMUs (dlopen of their binaries) and steps them exactly as the master (ejcosim.master) does,
 * with the same FMI calls in the same order on the same value references (`make bench` runs both
 * in one process run, interleaved, and prints the ratio; tests/test_master_loops.py checks that
 * both give bit-identical results).
 *
 * usage: closed_loop_harness PLAN OUT [REPEAT]
 *   PLAN  a plan written by ejcosim.master.harness.write_plan (text, whitespace separated):
 *           ncomp algorithm(0 Gauss-Seidel, 1 Jacobi) clock(0 float, 1 ns, 2 accumulated) t0 h
 *           nsteps ncols
 *         then per component, in step order:
 *           name so_path guid resource_uri
 *           nparams { type(0 Real, 1 Integer, 2 Boolean) vr value }
 *           nin { dst_vr } history(0/1) ngroups { src_index n_connected n { src_vr } }
 *           nextra { vr }                 outputs read by one extra fmi2GetReal per step
 *           nrec col { vr }               all recorded outputs (read at t0 and at the end)
 *         and last the result columns carried by transfers and extra gets:
 *           nflush { component buffer(0 input history, 1 extra gets) column result_column shift }
 *         and the stimuli, sorted by step (one fmi2SetReal of one value before step k's transfers):
 *           nev { step component vr value }
 *         A group's first n_connected values are the destination's inputs (they follow the
 *         previous group's values); the rest are recorded outputs fetched with them. With
 *         history, each step's inputs go to a new row of the component's history buffer (the
 *         master's chunked buffers), from which the recorded columns are copied at the end
 *         (row k + shift: shift 1 for values fetched after their source's step).
 *   OUT   binary file: (nsteps + 1) rows of ncols doubles, the recorded outputs (row-major).
 *   REPEAT runs of the whole simulation (instantiate ... free); the best stepping time is printed.
 * Prints "loop_s <seconds>" (best stepping time, wall clock) and "setup_s <seconds>".
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

/** Largest number of components, connected inputs per component, groups and recorded outputs. */
#define MAXC 8
#define MAXV 256
#define MAXG 8
#define MAXP 256
/** Largest number of stimuli. */
#define MAXE 4096

/** A stimulus: one value set into a component's input before the transfers of a step. */
typedef struct Event {
    long step;             /**< step index k */
    int comp;              /**< the component (step order) */
    fmi2ValueReference vr; /**< the input's value reference */
    double value;          /**< the value (the input's unit) */
} Event;

/** One source group of a component's inputs: one fmi2GetReal of `n` outputs of component `src`. */
typedef struct Group {
    int src;                     /**< index of the source component (step order) */
    size_t nconn;                /**< values that are the destination's inputs (the first ones) */
    size_t n;                    /**< number of values fetched (inputs, then recorded outputs) */
    fmi2ValueReference vr[MAXV]; /**< the source's output value references */
    int off;                     /**< offset of the values in the destination's input buffer */
} Group;

/** A component: its FMI functions, instance, parameters, wiring and buffers. */
typedef struct Comp {
    char name[64];                  /**< instance name */
    char so[4096];                  /**< path of the shared library */
    char guid[128];                 /**< GUID of the model description */
    char uri[4096];                 /**< resource location URI */
    void *lib;                      /**< dlopen handle */
    fmi2InstantiateTYPE *inst;      /**< fmi2Instantiate */
    fmi2FreeInstanceTYPE *free_;    /**< fmi2FreeInstance */
    fmi2SetupExperimentTYPE *setup; /**< fmi2SetupExperiment */
    fmi2EnterInitializationModeTYPE *enter; /**< fmi2EnterInitializationMode */
    fmi2ExitInitializationModeTYPE *exit_;  /**< fmi2ExitInitializationMode */
    fmi2TerminateTYPE *term;        /**< fmi2Terminate */
    fmi2GetRealTYPE *get;           /**< fmi2GetReal */
    fmi2SetRealTYPE *set;           /**< fmi2SetReal */
    fmi2SetIntegerTYPE *seti;       /**< fmi2SetInteger */
    fmi2SetBooleanTYPE *setb;       /**< fmi2SetBoolean */
    fmi2DoStepTYPE *step;           /**< fmi2DoStep */
    fmi2Component c;                /**< the instance */
    int np;                         /**< number of parameters set before initialisation */
    int ptype[MAXP];                /**< their types (0 Real, 1 Integer, 2 Boolean) */
    fmi2ValueReference pvr[MAXP];   /**< their value references */
    double pval[MAXP];              /**< their values */
    size_t nin;                     /**< connected Real inputs */
    fmi2ValueReference in_vr[MAXV]; /**< their value references */
    double in_val[MAXV];            /**< their values at initialisation (filled by the groups' gets) */
    int hist;                       /**< 1: each step's fetched values go to a new row of hbuf */
    int width;                      /**< values fetched per step (all groups, extras included) */
    double *hbuf;                   /**< fetched values: nsteps rows of width (1 row if !hist) */
    int ng;                         /**< number of source groups */
    Group g[MAXG];                  /**< the source groups */
    size_t nx;                      /**< outputs read by an extra fmi2GetReal per step */
    fmi2ValueReference x_vr[MAXV];  /**< their value references */
    double *xbuf;                   /**< their values: nsteps rows of nx */
    size_t nrec;                    /**< recorded outputs */
    int rec_col;                    /**< their first column in the result */
    fmi2ValueReference rec_vr[MAXV]; /**< their value references */
} Comp;

/** Memory callback. */
static void *alloc(size_t n, size_t size) { return calloc(n, size); }

/** Logger callback: prints warnings and errors. */
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String cat, fmi2String msg, ...)
{
    (void)env;
    if (status >= fmi2Warning) fprintf(stderr, "%s [%s]: %s\n", name, cat, msg);
}

/** Wall clock (s). */
static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/** Reads one whitespace-separated token as unsigned / int / double / string; exits on failure. */
static void rd(FILE *f, const char *fmt, void *p)
{
    if (fscanf(f, fmt, p) != 1) {
        fprintf(stderr, "closed_loop_harness: malformed plan (reading %s)\n", fmt);
        exit(2);
    }
}

/** Reads a count and checks it against the capacity `cap`. */
static size_t rd_count(FILE *f, size_t cap)
{
    unsigned n;
    rd(f, "%u", &n);
    if (n > cap) {
        fprintf(stderr, "closed_loop_harness: plan count %u exceeds %zu\n", n, cap);
        exit(2);
    }
    return n;
}

/** Looks a symbol up in a component's library; exits if missing. */
static void *sym(Comp *c, const char *name)
{
    void *p = dlsym(c->lib, name);
    if (!p) {
        fprintf(stderr, "%s: %s not found in %s\n", c->name, name, c->so);
        exit(2);
    }
    return p;
}

/** Fails with the component, call and time. */
static void fail(const Comp *c, const char *call, double t)
{
    fprintf(stderr, "%s: %s at t = %.6f s failed\n", c->name, call, t);
    exit(1);
}

/** Initial inputs of component i from the current outputs of its sources, then one fmi2SetReal. */
static void transfer_initial(Comp *comp, int i, double t)
{
    Comp *c = &comp[i];
    int g, off = 0;
    for (g = 0; g < c->ng; g++) {
        Comp *s = &comp[c->g[g].src];
        if (s->get(s->c, c->g[g].vr, c->g[g].nconn, c->in_val + off) > fmi2Warning) fail(s, "fmi2GetReal", t);
        off += (int)c->g[g].nconn;
    }
    if (c->nin && c->set(c->c, c->in_vr, c->nin, c->in_val) > fmi2Warning) fail(c, "fmi2SetReal", t);
}

/** Component i's input row of step k. */
static double *input_row(Comp *comp, int i, long k)
{
    Comp *c = &comp[i];
    return c->hbuf + (c->hist ? (size_t)k * (size_t)c->width : 0);
}

/** Step k's outputs of component i's sources into its input row (with the recorded outputs fetched along). */
static void fetch(Comp *comp, int i, long k, double t)
{
    Comp *c = &comp[i];
    double *row = input_row(comp, i, k);
    int g;
    for (g = 0; g < c->ng; g++) {
        Comp *s = &comp[c->g[g].src];
        if (s->get(s->c, c->g[g].vr, c->g[g].n, row + c->g[g].off) > fmi2Warning) fail(s, "fmi2GetReal", t);
    }
}

/** Step k's inputs of component i from its input row: one fmi2SetReal. */
static void put(Comp *comp, int i, long k, double t)
{
    Comp *c = &comp[i];
    if (c->nin && c->set(c->c, c->in_vr, c->nin, input_row(comp, i, k)) > fmi2Warning) fail(c, "fmi2SetReal", t);
}

/** Recorded outputs of every component into row `row` of the result. */
static void record(Comp *comp, int nc, double *row, double t)
{
    int i;
    for (i = 0; i < nc; i++)
        if (comp[i].nrec && comp[i].get(comp[i].c, comp[i].rec_vr, comp[i].nrec, row + comp[i].rec_col) > fmi2Warning)
            fail(&comp[i], "fmi2GetReal", t);
}

int main(int argc, char **argv)
{
    Comp *comp = (Comp *)calloc(MAXC, sizeof *comp);                   /* the components */
    int(*flush)[5] = (int(*)[5])calloc(MAXC * MAXV, sizeof *flush); /* the plan's flush entries */
    Event *ev = (Event *)calloc(MAXE, sizeof *ev);                   /* the plan's stimuli */
    int nflush, nev;
    const fmi2CallbackFunctions cb = {logger, alloc, free, NULL, NULL};
    FILE *f;
    int nc, alg, clk, ncols, i, j, rep, nrep = argc > 3 ? atoi(argv[3]) : 1;
    long nsteps, k;
    double t0, h, best = HUGE_VAL, setup_best = HUGE_VAL, *data;
    if (!comp || !flush || !ev) return 2;
    if (argc < 3) {
        fprintf(stderr, "usage: closed_loop_harness PLAN OUT [REPEAT]\n");
        return 2;
    }
    f = fopen(argv[1], "r");
    if (!f) {
        perror(argv[1]);
        return 2;
    }
    nc = (int)rd_count(f, MAXC);
    rd(f, "%d", &alg);
    rd(f, "%d", &clk);
    rd(f, "%lf", &t0);
    rd(f, "%lf", &h);
    rd(f, "%ld", &nsteps);
    rd(f, "%d", &ncols);
    for (i = 0; i < nc; i++) {
        Comp *c = &comp[i];
        int off = 0;
        rd(f, "%63s", c->name);
        rd(f, "%4095s", c->so);
        rd(f, "%127s", c->guid);
        rd(f, "%4095s", c->uri);
        c->np = (int)rd_count(f, MAXP);
        for (j = 0; j < c->np; j++) {
            rd(f, "%d", &c->ptype[j]);
            rd(f, "%u", &c->pvr[j]);
            rd(f, "%lf", &c->pval[j]);
        }
        c->nin = rd_count(f, MAXV);
        for (j = 0; j < (int)c->nin; j++) rd(f, "%u", &c->in_vr[j]);
        rd(f, "%d", &c->hist);
        c->ng = (int)rd_count(f, MAXG);
        for (j = 0; j < c->ng; j++) {
            size_t m;
            rd(f, "%d", &c->g[j].src);
            if (c->g[j].src < 0 || c->g[j].src >= nc) {
                fprintf(stderr, "closed_loop_harness: group source %d out of range\n", c->g[j].src);
                return 2;
            }
            c->g[j].nconn = rd_count(f, MAXV);
            c->g[j].n = rd_count(f, MAXV);
            for (m = 0; m < c->g[j].n; m++) rd(f, "%u", &c->g[j].vr[m]);
            c->g[j].off = off;
            off += (int)c->g[j].n;
        }
        c->width = off;
        c->nx = rd_count(f, MAXV);
        for (j = 0; j < (int)c->nx; j++) rd(f, "%u", &c->x_vr[j]);
        c->nrec = rd_count(f, MAXV);
        rd(f, "%d", &c->rec_col);
        for (j = 0; j < (int)c->nrec; j++) rd(f, "%u", &c->rec_vr[j]);
        c->lib = dlopen(c->so, RTLD_NOW | RTLD_LOCAL);
        if (!c->lib) {
            fprintf(stderr, "%s: %s\n", c->name, dlerror());
            return 2;
        }
        /* POSIX: a data pointer from dlsym converts to a function pointer (C99 leaves it open) */
        *(void **)&c->inst = sym(c, "fmi2Instantiate");
        *(void **)&c->free_ = sym(c, "fmi2FreeInstance");
        *(void **)&c->setup = sym(c, "fmi2SetupExperiment");
        *(void **)&c->enter = sym(c, "fmi2EnterInitializationMode");
        *(void **)&c->exit_ = sym(c, "fmi2ExitInitializationMode");
        *(void **)&c->term = sym(c, "fmi2Terminate");
        *(void **)&c->get = sym(c, "fmi2GetReal");
        *(void **)&c->set = sym(c, "fmi2SetReal");
        *(void **)&c->seti = sym(c, "fmi2SetInteger");
        *(void **)&c->setb = sym(c, "fmi2SetBoolean");
        *(void **)&c->step = sym(c, "fmi2DoStep");
    }
    nflush = (int)rd_count(f, MAXC * MAXV);
    for (j = 0; j < nflush; j++) {
        int *fl = flush[j];
        rd(f, "%d", &fl[0]);
        rd(f, "%d", &fl[1]);
        rd(f, "%d", &fl[2]);
        rd(f, "%d", &fl[3]);
        rd(f, "%d", &fl[4]);
        if (fl[0] < 0 || fl[0] >= nc || fl[3] < 0 || fl[3] >= ncols || fl[2] < 0 ||
            fl[2] >= (fl[1] ? (int)comp[fl[0]].nx : comp[fl[0]].width)) {
            fprintf(stderr, "closed_loop_harness: flush entry %d out of range\n", j);
            return 2;
        }
    }
    nev = (int)rd_count(f, MAXE);
    for (j = 0; j < nev; j++) {
        rd(f, "%ld", &ev[j].step);
        rd(f, "%d", &ev[j].comp);
        rd(f, "%u", &ev[j].vr);
        rd(f, "%lf", &ev[j].value);
        if (ev[j].comp < 0 || ev[j].comp >= nc || (j && ev[j].step < ev[j - 1].step)) {
            fprintf(stderr, "closed_loop_harness: stimulus %d out of range or order\n", j);
            return 2;
        }
    }
    fclose(f);
    data = (double *)calloc((size_t)(nsteps + 1) * (size_t)(ncols ? ncols : 1), sizeof(double));
    if (!data) return 2;
    for (i = 0; i < nc; i++) {
        Comp *c = &comp[i];
        c->hbuf = (double *)calloc((size_t)(c->hist ? nsteps : 1) * (size_t)(c->width ? c->width : 1), sizeof(double));
        c->xbuf = (double *)calloc((size_t)nsteps * (c->nx ? c->nx : 1), sizeof(double));
        if (!c->hbuf || !c->xbuf) return 2;
    }
    for (rep = 0; rep < nrep; rep++) {
        const long long t0_ns = llround(t0 * 1e9), h_ns = llround(h * 1e9);
        double w0 = now(), w1, w2, acc = t0; /* acc: the accumulated clock t += h */
        int e = 0;                            /* next stimulus */
        for (i = 0; i < nc; i++) { /* instantiate, parameters, initialisation mode */
            Comp *c = &comp[i];
            c->c = c->inst(c->name, fmi2CoSimulation, c->guid, c->uri, &cb, fmi2False, fmi2False);
            if (!c->c) fail(c, "fmi2Instantiate", t0);
            for (j = 0; j < c->np; j++) {
                fmi2Status s;
                if (c->ptype[j] == 0) s = c->set(c->c, &c->pvr[j], 1, &c->pval[j]);
                else {
                    fmi2Integer v = (fmi2Integer)c->pval[j];
                    s = c->ptype[j] == 1 ? c->seti(c->c, &c->pvr[j], 1, &v) : c->setb(c->c, &c->pvr[j], 1, &v);
                }
                if (s > fmi2Warning) fail(c, "fmi2Set (parameter)", t0);
            }
        }
        for (i = 0; i < nc; i++) {
            if (comp[i].setup(comp[i].c, fmi2False, 0.0, t0, fmi2False, 0.0) > fmi2Warning) fail(&comp[i], "fmi2SetupExperiment", t0);
            if (comp[i].enter(comp[i].c) > fmi2Warning) fail(&comp[i], "fmi2EnterInitializationMode", t0);
        }
        for (j = 0; j < 2; j++) /* propagate initial values (outputs -> inputs) in order */
            for (i = 0; i < nc; i++) transfer_initial(comp, i, t0);
        for (i = 0; i < nc; i++)
            if (comp[i].exit_(comp[i].c) > fmi2Warning) fail(&comp[i], "fmi2ExitInitializationMode", t0);
        w1 = now();
        record(comp, nc, data, t0);
        for (k = 0; k < nsteps; k++) {
            double t, hk = h;
            if (clk == 1) { /* libcosim: t_k = (t0 + k h) in integer ns, the step t_{k+1} - t_k */
                t = (double)(t0_ns + k * h_ns) / 1e9;
                hk = (double)(t0_ns + (k + 1) * h_ns) / 1e9 - t;
            } else if (clk == 2) { /* Ecos, FMUComplianceChecker: t_{k+1} = t_k + h */
                t = acc;
                acc += h;
            } else {
                t = t0 + (double)k * h;
            }
            for (; e < nev && ev[e].step == k; e++) { /* stimuli of step k */
                Comp *c = &comp[ev[e].comp];
                if (c->set(c->c, &ev[e].vr, 1, &ev[e].value) > fmi2Warning) fail(c, "fmi2SetReal (stimulus)", t);
            }
            if (alg == 1) { /* Jacobi: every output at t read before any input is set, then set and step */
                for (i = 0; i < nc; i++) fetch(comp, i, k, t);
                for (i = 0; i < nc; i++) {
                    put(comp, i, k, t);
                    if (comp[i].step(comp[i].c, t, hk, fmi2True) > fmi2Warning) fail(&comp[i], "fmi2DoStep", t);
                }
            } else { /* Gauss-Seidel: each takes the latest outputs just before its own step */
                for (i = 0; i < nc; i++) {
                    fetch(comp, i, k, t);
                    put(comp, i, k, t);
                    if (comp[i].step(comp[i].c, t, hk, fmi2True) > fmi2Warning) fail(&comp[i], "fmi2DoStep", t);
                }
            }
            for (i = 0; i < nc; i++) /* outputs no transfer carries */
                if (comp[i].nx && comp[i].get(comp[i].c, comp[i].x_vr, comp[i].nx, comp[i].xbuf + (size_t)k * comp[i].nx) > fmi2Warning)
                    fail(&comp[i], "fmi2GetReal", t + hk);
        }
        w2 = now();
        for (j = 0; j < nflush; j++) { /* the recorded columns from the buffers */
            const int *fl = flush[j];
            const Comp *c = &comp[fl[0]];
            const double *b = fl[1] ? c->xbuf : c->hbuf;
            const size_t w = fl[1] ? c->nx : (size_t)c->width;
            for (k = 0; k < nsteps; k++) data[(size_t)(k + fl[4]) * (size_t)ncols + (size_t)fl[3]] = b[(size_t)k * w + (size_t)fl[2]];
        }
        record(comp, nc, data + (size_t)nsteps * (size_t)ncols, t0 + (double)nsteps * h);
        for (i = 0; i < nc; i++) {
            comp[i].term(comp[i].c);
            comp[i].free_(comp[i].c);
        }
        if (w2 - w1 < best) best = w2 - w1;
        if (w1 - w0 < setup_best) setup_best = w1 - w0;
    }
    f = fopen(argv[2], "wb");
    if (!f || fwrite(data, sizeof(double), (size_t)(nsteps + 1) * (size_t)ncols, f) != (size_t)(nsteps + 1) * (size_t)ncols) {
        perror(argv[2]);
        return 2;
    }
    fclose(f);
    for (i = 0; i < nc; i++) {
        free(comp[i].hbuf);
        free(comp[i].xbuf);
    }
    free(data);
    free(flush);
    free(ev);
    free(comp);
    printf("loop_s %.9f\nsetup_s %.9f\n", best, setup_best);
    return 0;
}
