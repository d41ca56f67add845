/*
 * gen_model_description.c — host tool: a model's variable table -> modelDescription.xml,
 * guid.h and documentation/index.html.
 *
 * Linked with the model's sources, it reads the same const table and defaults the FMU binary
 * is compiled from, so the XML start values are the compiled defaults by construction. The
 * GUID is a 128-bit FNV-1a hash of the description text (written with an empty guid), so it
 * changes exactly when the description does.
 *
 * usage: gen_model_description XML GUID_H INDEX_HTML [SOURCE_FILE ...]              (FMI 2.0)
 *        gen_model_description --fmi3 XML GUID_H INDEX_HTML BUILD_DESCRIPTION_XML CFLAGS [SOURCE_FILE ...]
 *
 * The second mode writes the FMI 3.0 description (instantiationToken: the same hash rule) and
 * sources/buildDescription.xml, FMI 3.0's description of the source build.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_framework.h"
#include "units.h"

/** A growable text buffer. */
typedef struct Text {
    char *s;    /**< contents, NUL terminated */
    size_t n;   /**< characters used */
    size_t cap; /**< bytes allocated */
} Text;

/** Appends formatted text to t (exits on out-of-memory: this is a build tool). */
static void put(Text *t, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

#include <stdarg.h>
static void put(Text *t, const char *fmt, ...)
{
    va_list ap;
    int k;
    for (;;) {
        size_t room = t->cap - t->n;
        va_start(ap, fmt);
        k = vsnprintf(t->s + t->n, room, fmt, ap);
        va_end(ap);
        if (k < 0) exit(2);
        if ((size_t)k < room) {
            t->n += (size_t)k;
            return;
        }
        t->cap = 2 * t->cap + (size_t)k + 1;
        t->s = (char *)realloc(t->s, t->cap);
        if (!t->s) exit(2);
    }
}

/** Appends s with XML special characters escaped. */
static void put_escaped(Text *t, const char *s)
{
    for (; *s; s++) {
        switch (*s) {
        case '&': put(t, "&amp;"); break;
        case '<': put(t, "&lt;"); break;
        case '>': put(t, "&gt;"); break;
        case '"': put(t, "&quot;"); break;
        default: put(t, "%c", *s);
        }
    }
}

/** The unit row named `name`, or NULL. */
static const FMUUnit *find_unit(const char *name)
{
    size_t i;
    for (i = 0; i < FMU_NUNITS; i++)
        if (strcmp(FMU_UNITS[i].name, name) == 0) return &FMU_UNITS[i];
    return NULL;
}

static const char *const CAUSALITY[] = {"parameter", "calculatedParameter", "input", "output", "local"};
static const char *const VARIABILITY[] = {"constant", "fixed", "tunable", "discrete", "continuous"};
static const char *const INITIAL[] = {"", "exact", "approx", "calculated"};
static const char *const TYPE[] = {"Real", "Integer", "Boolean"};

/** Does the XML carry a start value for this variable? */
static int has_start(const FMUVariable *v)
{
    return v->causality == FMU_CAUS_input || v->initial == FMU_INIT_exact || v->initial == FMU_INIT_approx;
}

/** Appends the value of element k of v (from the defaults in model memory m) as XML text. */
static void put_value(Text *t, const FMUVariable *v, const void *m, int k)
{
    const char *p = (const char *)m + v->offset;
    if (v->type == FMU_Real) put(t, "%.17g", ((const double *)p)[k]);
    else if (v->type == FMU_Integer) put(t, "%d", ((const int *)p)[k]);
    else put(t, "%s", ((const int *)p)[k] ? "true" : "false");
}

/** 64-bit FNV-1a of s from basis h. */
static uint64_t fnv1a(const char *s, uint64_t h)
{
    for (; *s; s++) {
        h ^= (unsigned char)*s;
        h *= 1099511628211ull;
    }
    return h;
}

/** Appends <UnitDefinitions> (the units the table uses) and <LogCategories>: the same in FMI 2.0 and 3.0. */
static void units_and_categories(Text *t, const ModelInfo *mi)
{
    size_t i;
    int k;
    put(t, "  <UnitDefinitions>\n");
    for (i = 0; i < FMU_NUNITS; i++) {
        const FMUUnit *u = &FMU_UNITS[i];
        size_t j;
        int used = 0;
        for (j = 0; j < mi->nvars; j++) used |= strcmp(mi->vars[j].unit, u->name) == 0;
        if (!used) continue;
        put(t, "    <Unit name=\"%s\">\n      <BaseUnit", u->name);
        if (u->kg) put(t, " kg=\"%d\"", u->kg);
        if (u->m) put(t, " m=\"%d\"", u->m);
        if (u->s) put(t, " s=\"%d\"", u->s);
        if (u->A) put(t, " A=\"%d\"", u->A);
        if (u->rad) put(t, " rad=\"%d\"", u->rad);
        put(t, "/>\n");
        if (u->display) put(t, "      <DisplayUnit name=\"%s\" factor=\"%.17g\"/>\n", u->display, u->factor);
        put(t, "    </Unit>\n");
    }
    put(t, "  </UnitDefinitions>\n  <LogCategories>\n");
    for (k = 0; k < FMU_NLOG; k++)
        put(t, "    <Category name=\"%s\" description=\"%s\"/>\n", FMU_LOG_NAMES[k], FMU_LOG_DESCRIPTIONS[k]);
    put(t, "  </LogCategories>\n");
}

/** The unit of v (NULL for none); exits if the table names an undeclared unit. */
static const FMUUnit *unit_of(const FMUVariable *v)
{
    const FMUUnit *u = v->unit[0] ? find_unit(v->unit) : NULL;
    if (v->unit[0] && !u) {
        fprintf(stderr, "gen_model_description: variable %s has undeclared unit \"%s\"\n", v->name, v->unit);
        exit(1);
    }
    return u;
}

/** Writes the model description with the given guid into t. */
static void description(Text *t, const ModelInfo *mi, const void *defaults, const char *guid, int nsrc, char **src)
{
    size_t i;
    int k, index = 0;
    put(t, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    put(t, "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"%s\" guid=\"%s\"\n  description=\"", mi->identifier, guid);
    put_escaped(t, mi->description);
    put(t, "\"\n  generationTool=\"ejcosim gen_model_description\" version=\"0.1.0\"\n"
           "  variableNamingConvention=\"structured\" numberOfEventIndicators=\"0\">\n");
    put(t, "  <CoSimulation modelIdentifier=\"%s\" canHandleVariableCommunicationStepSize=\"true\"\n"
           "    canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" canInterpolateInputs=\"false\"\n"
           "    maxOutputDerivativeOrder=\"0\" canRunAsynchronuously=\"false\"\n"
           "    canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"false\"\n"
           "    providesDirectionalDerivative=\"false\">\n", mi->identifier);
    if (nsrc > 0) {
        put(t, "    <SourceFiles>\n");
        for (k = 0; k < nsrc; k++) put(t, "      <File name=\"%s\"/>\n", src[k]);
        put(t, "    </SourceFiles>\n");
    }
    put(t, "  </CoSimulation>\n");
    units_and_categories(t, mi);
    put(t, "  <DefaultExperiment startTime=\"0\" stopTime=\"%.17g\" stepSize=\"%.17g\"/>\n", mi->default_stop_time,
        mi->default_step);
    put(t, "  <ModelVariables>\n");
    for (i = 0; i < mi->nvars; i++) {
        const FMUVariable *v = &mi->vars[i];
        int n = v->count ? v->count : 1;
        const FMUUnit *u = unit_of(v);
        for (k = 0; k < n; k++) {
            ++index;
            put(t, "    <!-- %d -->\n    <ScalarVariable name=\"%s", index, v->name);
            if (v->count) put(t, "[%d]", k + 1);
            put(t, "\" valueReference=\"%u\" causality=\"%s\" variability=\"%s\"", v->vr + (unsigned)k,
                CAUSALITY[v->causality], VARIABILITY[v->variability]);
            if (v->initial != FMU_INIT_none) put(t, " initial=\"%s\"", INITIAL[v->initial]);
            put(t, "\n      description=\"");
            put_escaped(t, v->description);
            put(t, "\">\n      <%s", TYPE[v->type]);
            if (v->type == FMU_Real && u) {
                put(t, " unit=\"%s\"", u->name);
                if (u->display) put(t, " displayUnit=\"%s\"", u->display);
            }
            if (v->type != FMU_Boolean) {
                if (v->min > -FMU_INF) put(t, v->type == FMU_Real ? " min=\"%.17g\"" : " min=\"%.0f\"", v->min);
                if (v->max < FMU_INF) put(t, v->type == FMU_Real ? " max=\"%.17g\"" : " max=\"%.0f\"", v->max);
            }
            if (has_start(v)) {
                put(t, " start=\"");
                put_value(t, v, defaults, k);
                put(t, "\"");
            }
            put(t, "/>\n    </ScalarVariable>\n");
        }
    }
    put(t, "  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    for (index = 0, i = 0; i < mi->nvars; i++) {
        const FMUVariable *v = &mi->vars[i];
        int n = v->count ? v->count : 1;
        for (k = 0; k < n; k++) {
            ++index;
            if (v->causality == FMU_CAUS_output)
                put(t, "      <Unknown index=\"%d\"%s/>\n", index, mi->outputs_feedthrough ? "" : " dependencies=\"\"");
        }
    }
    put(t, "    </Outputs>\n    <InitialUnknowns>\n");
    for (index = 0, i = 0; i < mi->nvars; i++) {
        const FMUVariable *v = &mi->vars[i];
        int n = v->count ? v->count : 1;
        for (k = 0; k < n; k++) {
            ++index;
            if ((v->causality == FMU_CAUS_output && v->initial != FMU_INIT_exact) ||
                v->causality == FMU_CAUS_calculatedParameter)
                put(t, "      <Unknown index=\"%d\"/>\n", index);
        }
    }
    put(t, "    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
}

/* ---------------------------------------------------------------- FMI 3.0 */

/** FMI 3.0 element name of each base type. */
static const char *const TYPE3[] = {"Float64", "Int32", "Boolean"};

/**
 * The model's own fixed internal step (s) for fixedInternalStepSize, or 0 if the model steps with
 * the master: the default of a parameter named Ts in the table (the sampling period that a fixed
 * grid, fmu_grid_init with the model's period, steps on; a model whose grid is learned from the
 * master has none).
 */
static double fixed_internal_step(const ModelInfo *mi, const void *defaults)
{
    size_t i;
    for (i = 0; i < mi->nvars; i++) {
        const FMUVariable *v = &mi->vars[i];
        if (strcmp(v->name, "Ts") == 0 && v->causality == FMU_CAUS_parameter && v->type == FMU_Real && !v->count &&
            strcmp(v->unit, "s") == 0)
            return *(const double *)((const char *)defaults + v->offset);
    }
    return 0.0;
}

/**
 * Writes the FMI 3.0 model description with instantiation token `token` into t: the same table,
 * units, ranges and start values as FMI 2.0; each element of an array is a scalar variable
 * name[k] with the FMI 2.0 value reference (docs/spec.md says why), Float64/Int32/Boolean for
 * Real/Integer/Boolean, ModelStructure by value reference, and the independent variable time
 * (value reference nvr, which fmi3GetFloat64 answers with the communication point).
 */
static void description3(Text *t, const ModelInfo *mi, const void *defaults, const char *token)
{
    size_t i;
    int k;
    const double fixed = fixed_internal_step(mi, defaults);
    put(t, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    put(t, "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"%s\" instantiationToken=\"%s\"\n  description=\"",
        mi->identifier, token);
    put_escaped(t, mi->description);
    put(t, "\"\n  generationTool=\"ejcosim gen_model_description\" version=\"0.1.0\"\n"
           "  variableNamingConvention=\"structured\">\n");
    put(t, "  <CoSimulation modelIdentifier=\"%s\" canHandleVariableCommunicationStepSize=\"true\"\n"
           "    canGetAndSetFMUState=\"true\" canSerializeFMUState=\"true\" providesDirectionalDerivatives=\"false\"\n"
           "    providesAdjointDerivatives=\"false\" canBeInstantiatedOnlyOncePerProcess=\"false\"\n"
           "    maxOutputDerivativeOrder=\"0\" providesIntermediateUpdate=\"false\" mightReturnEarlyFromDoStep=\"false\"\n"
           "    canReturnEarlyAfterIntermediateUpdate=\"false\" hasEventMode=\"false\"\n"
           "    providesEvaluateDiscreteStates=\"false\"", mi->identifier);
    if (fixed > 0) put(t, " fixedInternalStepSize=\"%.17g\"", fixed);
    put(t, "/>\n");
    units_and_categories(t, mi);
    put(t, "  <DefaultExperiment startTime=\"0\" stopTime=\"%.17g\" stepSize=\"%.17g\"/>\n", mi->default_stop_time,
        mi->default_step);
    put(t, "  <ModelVariables>\n");
    /* FMI 3.0 needs exactly one independent variable: time, value reference one past the table's */
    put(t, "    <Float64 name=\"time\" valueReference=\"%u\" causality=\"independent\" variability=\"continuous\"\n"
           "      description=\"simulation time (s): the current communication point\"/>\n", mi->nvr);
    for (i = 0; i < mi->nvars; i++) {
        const FMUVariable *v = &mi->vars[i];
        const FMUUnit *u = unit_of(v);
        for (k = 0; k < (v->count ? v->count : 1); k++) {
            put(t, "    <%s name=\"%s", TYPE3[v->type], v->name);
            if (v->count) put(t, "[%d]", k + 1);
            put(t, "\" valueReference=\"%u\" causality=\"%s\" variability=\"%s\"", v->vr + (unsigned)k,
                CAUSALITY[v->causality], VARIABILITY[v->variability]);
            if (v->initial != FMU_INIT_none) put(t, " initial=\"%s\"", INITIAL[v->initial]);
            put(t, "\n      description=\"");
            put_escaped(t, v->description);
            put(t, "\"");
            if (v->type == FMU_Real && u) {
                put(t, " unit=\"%s\"", u->name);
                if (u->display) put(t, " displayUnit=\"%s\"", u->display);
            }
            if (v->type != FMU_Boolean) {
                if (v->min > -FMU_INF) put(t, v->type == FMU_Real ? " min=\"%.17g\"" : " min=\"%.0f\"", v->min);
                if (v->max < FMU_INF) put(t, v->type == FMU_Real ? " max=\"%.17g\"" : " max=\"%.0f\"", v->max);
            }
            if (has_start(v)) {
                put(t, " start=\"");
                put_value(t, v, defaults, k);
                put(t, "\"");
            }
            put(t, "/>\n");
        }
    }
    put(t, "  </ModelVariables>\n  <ModelStructure>\n");
    for (i = 0; i < mi->nvars; i++) {
        const FMUVariable *v = &mi->vars[i];
        for (k = 0; k < (v->count ? v->count : 1); k++)
            if (v->causality == FMU_CAUS_output)
                put(t, "    <Output valueReference=\"%u\"%s/>\n", v->vr + (unsigned)k,
                    mi->outputs_feedthrough ? "" : " dependencies=\"\"");
    }
    for (i = 0; i < mi->nvars; i++) {
        const FMUVariable *v = &mi->vars[i];
        for (k = 0; k < (v->count ? v->count : 1); k++)
            if ((v->causality == FMU_CAUS_output && v->initial != FMU_INIT_exact) ||
                v->causality == FMU_CAUS_calculatedParameter)
                put(t, "    <InitialUnknown valueReference=\"%u\"/>\n", v->vr + (unsigned)k);
    }
    put(t, "  </ModelStructure>\n</fmiModelDescription>\n");
}

/** Writes sources/buildDescription.xml (FMI 3.0 source build): the nsrc C99 files, compiled with
 *  the code-generation flags `cflags` (part of the model), headers beside them, the maths library. */
static void build_description(Text *t, const ModelInfo *mi, const char *cflags, int nsrc, char **src)
{
    int k;
    put(t, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiBuildDescription fmiVersion=\"3.0\">\n");
    put(t, "  <BuildConfiguration modelIdentifier=\"%s\"\n    description=\"", mi->identifier);
    put_escaped(t, "C99; needs the standard FMI 3.0 and FMI 2.0 headers (the framework's internal types are "
                   "FMI 2.0's) and the C maths library (-lm) only");
    put(t, "\">\n    <SourceFileSet language=\"C99\" compilerOptions=\"");
    put_escaped(t, cflags);
    put(t, "\">\n");
    for (k = 0; k < nsrc; k++) put(t, "      <SourceFile name=\"%s\"/>\n", src[k]);
    put(t, "      <IncludeDirectory name=\".\"/>\n    </SourceFileSet>\n");
    put(t, "    <Library name=\"m\" external=\"true\" description=\"the C maths library\"/>\n");
    put(t, "  </BuildConfiguration>\n</fmiBuildDescription>\n");
}

/** Writes the HTML documentation: the model description and its variable table. */
static void documentation(Text *t, const ModelInfo *mi, const void *defaults, const char *guid, int fmi3)
{
    size_t i;
    int k;
    put(t, "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>%s</title>\n"
           "<style>body{font-family:sans-serif;max-width:70em}td,th{padding:2px 8px;text-align:left}"
           "tr:nth-child(even){background:#f2f2f2}</style></head><body>\n<h1>%s</h1>\n<p>", mi->identifier, mi->identifier);
    put_escaped(t, mi->description);
    put(t, "</p>\n<p>FMI %s co-simulation, %s <code>%s</code>. Default experiment: 0 … %g s, step %g s. "
           "Largest step per %s: %g s. Every parameter and input is refused outside its range "
           "(table below), by %s and in a restored FMU state.</p>\n",
        fmi3 ? "3.0" : "2.0", fmi3 ? "instantiation token" : "GUID", guid, mi->default_stop_time, mi->default_step,
        fmi3 ? "fmi3DoStep" : "fmi2DoStep", mi->max_step, fmi3 ? "fmi3SetXXX" : "fmi2SetXXX");
    put(t, "<h2>Variables</h2>\n<table>\n<tr><th>name</th><th>causality</th><th>type</th><th>unit</th>"
           "<th>start</th><th>range</th><th>description</th></tr>\n");
    for (i = 0; i < mi->nvars; i++) {
        const FMUVariable *v = &mi->vars[i];
        put(t, "<tr><td><code>%s%s</code></td><td>%s</td><td>%s</td><td>%s</td><td>", v->name,
            v->count ? "[…]" : "", CAUSALITY[v->causality], TYPE[v->type], v->unit);
        if (has_start(v))
            for (k = 0; k < (v->count ? v->count : 1); k++) {
                if (k) put(t, ", ");
                put_value(t, v, defaults, k);
            }
        put(t, "</td><td>");
        if (v->min > -FMU_INF || v->max < FMU_INF) put(t, "[%g, %g]", v->min, v->max);
        put(t, "</td><td>");
        put_escaped(t, v->description);
        put(t, "</td></tr>\n");
    }
    put(t, "</table>\n<p>Generated from the model's variable table by gen_model_description.</p>\n</body></html>\n");
}

/** Writes text to a file or exits with a message. */
static void write_file(const char *path, const Text *t)
{
    FILE *f = fopen(path, "wb");
    if (!f || fwrite(t->s, 1, t->n, f) != t->n || fclose(f) != 0) {
        fprintf(stderr, "gen_model_description: cannot write %s\n", path);
        exit(1);
    }
}

/** Checks the table: sorted value references, consistent attribute combinations. */
static void check_table(const ModelInfo *mi)
{
    size_t i;
    unsigned next = 0;
    for (i = 0; i < mi->nvars; i++) {
        const FMUVariable *v = &mi->vars[i];
        int bad = 0;
        if (v->vr != next) bad = 1;
        next = v->vr + (unsigned)(v->count ? v->count : 1);
        if (v->causality == FMU_CAUS_input && v->initial != FMU_INIT_none) bad = 2;
        if (v->causality == FMU_CAUS_parameter && v->initial != FMU_INIT_exact) bad = 3;
        if (v->causality == FMU_CAUS_output && v->initial == FMU_INIT_none) bad = 4;
        if (bad) {
            fprintf(stderr, "gen_model_description: variable %s: inconsistent table row (%d)\n", v->name, bad);
            exit(1);
        }
        /* every value an importer can set has a finite, declared range, enforced by
         * fmi2SetXXX and on every restored state from this one row */
        if ((v->causality == FMU_CAUS_parameter || v->causality == FMU_CAUS_input) &&
            !(isfinite(v->min) && isfinite(v->max) && v->min <= v->max)) {
            fprintf(stderr, "gen_model_description: variable %s: a parameter or input needs a finite range min <= max "
                            "in its table row (realistic limits, not -FMU_INF/FMU_INF)\n", v->name);
            exit(1);
        }
    }
    if (next != mi->nvr) {
        fprintf(stderr, "gen_model_description: %u value references, table covers %u\n", mi->nvr, next);
        exit(1);
    }
}

/** Checks that every start value (compiled default) lies within its variable's range. */
static void check_defaults(const ModelInfo *mi, const void *defaults)
{
    size_t i;
    int k;
    for (i = 0; i < mi->nvars; i++) {
        const FMUVariable *v = &mi->vars[i];
        const char *p = (const char *)defaults + v->offset;
        if (!has_start(v)) continue;
        for (k = 0; k < (v->count ? v->count : 1); k++) {
            const double x = v->type == FMU_Real ? ((const double *)p)[k] : (double)((const int *)p)[k];
            if (!(x >= v->min && x <= v->max)) {
                fprintf(stderr, "gen_model_description: the default of %s[%d] = %.17g is outside its range [%g, %g]\n",
                        v->name, k + 1, x, v->min, v->max);
                exit(1);
            }
        }
    }
}

/** The instantiation token / GUID of a description text (written with an empty token): a 128-bit
 *  FNV-1a hash, so it changes exactly when the description does. */
static void token_of(const Text *t, char *guid, size_t n)
{
    const uint64_t h1 = fnv1a(t->s, 14695981039346656037ull), h2 = fnv1a(t->s, h1 ^ 0x9e3779b97f4a7c15ull);
    snprintf(guid, n, "{%08x-%04x-%04x-%04x-%012llx}", (unsigned)(h1 >> 32), (unsigned)((h1 >> 16) & 0xffff),
             (unsigned)(h1 & 0xffff), (unsigned)(h2 >> 48), (unsigned long long)(h2 & 0xffffffffffffull));
}

int main(int argc, char **argv)
{
    Text t = {NULL, 0, 0}, d = {NULL, 0, 0}, g = {NULL, 0, 0}, b = {NULL, 0, 0};
    void *defaults;
    char guid[40];
    const int fmi3 = argc > 1 && strcmp(argv[1], "--fmi3") == 0;
    const int nfixed = fmi3 ? 7 : 4; /* arguments before the source files, with the program name */
    if (argc < nfixed) {
        fprintf(stderr, "usage: %s XML GUID_H INDEX_HTML [SOURCE_FILE ...]\n"
                        "       %s --fmi3 XML GUID_H INDEX_HTML BUILD_DESCRIPTION_XML CFLAGS [SOURCE_FILE ...]\n",
                argv[0], argv[0]);
        return 2;
    }
    argv += fmi3; /* argv[1..3]: XML GUID_H INDEX_HTML in both modes */
    argc -= fmi3;
    check_table(&MODEL_INFO);
    defaults = calloc(1, MODEL_INFO.model_size);
    if (!defaults) return 2;
    MODEL_INFO.set_defaults(defaults);
    check_defaults(&MODEL_INFO, defaults);
    if (!(MODEL_INFO.max_step > 0) || !MODEL_INFO.validate_state) {
        fprintf(stderr, "gen_model_description: ModelInfo needs max_step > 0 and a validate_state hook\n");
        return 1;
    }
    if (fmi3) {
        description3(&t, &MODEL_INFO, defaults, "");
        token_of(&t, guid, sizeof guid);
        t.n = 0;
        description3(&t, &MODEL_INFO, defaults, guid);
        build_description(&b, &MODEL_INFO, argv[5], argc - 6, argv + 6);
        write_file(argv[4], &b);
    } else {
        description(&t, &MODEL_INFO, defaults, "", argc - 4, argv + 4);
        token_of(&t, guid, sizeof guid);
        t.n = 0;
        description(&t, &MODEL_INFO, defaults, guid, argc - 4, argv + 4);
    }
    write_file(argv[1], &t);
    put(&g, "/* generated by gen_model_description from the variable table: do not edit */\n"
            "#define MODEL_GUID \"%s\"\n", guid);
    write_file(argv[2], &g);
    documentation(&d, &MODEL_INFO, defaults, guid, fmi3);
    write_file(argv[3], &d);
    free(defaults);
    free(t.s);
    free(d.s);
    free(g.s);
    free(b.s);
    return 0;
}
