/* Logging, resource URIs and the variable rules of the shim. */
#define _GNU_SOURCE
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "shim.h"

char *shim_strdup(const char *text) {
    size_t n = strlen(text ? text : "") + 1;
    char *copy = malloc(n);
    if (copy) memcpy(copy, text ? text : "", n);
    return copy;
}

/* ------------------------------------------------------------------ logging */

/* The logger's message is a printf format (FMI 2.0, 2.1.5): a literal '%' must be doubled. */
static char *escape_percent(const char *text) {
    size_t n = 0;
    for (const char *p = text; *p; p++) n += (*p == '%') ? 2 : 1;
    char *out = malloc(n + 1), *q = out;
    if (!out) return NULL;
    for (const char *p = text; *p; p++) {
        *q++ = *p;
        if (*p == '%') *q++ = '%';
    }
    *q = '\0';
    return out;
}

static char *vformat(const char *fmt, va_list args) {
    va_list copy;
    va_copy(copy, args);
    int n = vsnprintf(NULL, 0, fmt, copy);
    va_end(copy);
    if (n < 0) return NULL;
    char *text = malloc((size_t)n + 1);
    if (text) vsnprintf(text, (size_t)n + 1, fmt, args);
    return text;
}

static const char *status_category(fmi2Status status) {
    static const char *names[] = {"logStatusOK", "logStatusWarning", "logStatusDiscard",
                                  "logStatusError", "logStatusFatal", "logStatusPending"};
    const char *name = (status >= 0 && status <= 5) ? names[status] : "logAll";
    return shim_known_category(name) ? name : "logAll";
}

static void emit(const fmi2CallbackFunctions *cb, const char *name, fmi2Status status,
                 const char *category, const char *text) {
    if (!cb || !cb->logger || !text) return;
    char *escaped = escape_percent(text);
    if (!escaped) return;
    if (status == fmi2Fatal) status = fmi2Error;   /* this FMU never answers fmi2Fatal */
    cb->logger(cb->componentEnvironment, name ? name : "", status, category, escaped);
    free(escaped);
}

void shim_host_log(const fmi2CallbackFunctions *cb, const char *name, fmi2Status status,
                   const char *fmt, ...) {
    va_list args;
    va_start(args, fmt);
    char *text = vformat(fmt, args);
    va_end(args);
    emit(cb, name, status, status_category(status), text);
    free(text);
}

static int wanted(const shim_instance *s, fmi2Status status, const char *category) {
    if (status >= fmi2Warning) return 1;   /* warnings and errors: always, logging on or off */
    if (!s->logging_on) return 0;
    if (s->n_categories == 0) return 1;
    for (size_t i = 0; i < s->n_categories; i++) {
        if (category && strcmp(category, s->categories[i]) == 0) return 1;
        if (strcmp(s->categories[i], "logAll") == 0) return 1;
    }
    return 0;
}

void shim_log(shim_instance *s, fmi2Status status, const char *fmt, ...) {
    const char *category = status_category(status);
    if (!wanted(s, status, category)) return;
    va_list args;
    va_start(args, fmt);
    char *text = vformat(fmt, args);
    va_end(args);
    emit(&s->host, s->name, status, category, text);
    free(text);
}

/* Log an error, put the instance into the error state, answer fmi2Error. */
fmi2Status shim_refuse(shim_instance *s, const char *fmt, ...) {
    va_list args;
    va_start(args, fmt);
    char *text = vformat(fmt, args);
    va_end(args);
    emit(&s->host, s->name, fmi2Error, status_category(fmi2Error), text);
    free(text);
    s->phase = PH_ERROR;
    return fmi2Error;
}

/* pythonfmu calls this with the already formatted message as the format and no arguments. */
void shim_inner_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                       fmi2String category, fmi2String message, ...) {
    shim_instance *s = (shim_instance *)env;
    (void)name;
    if (!s) return;
    if (status > s->logged && status <= fmi2Fatal) s->logged = status;
    if (!category || !*category) category = status_category(status);
    if (wanted(s, status, category)) emit(&s->host, s->name, status, category, message);
}

/* ------------------------------------------------------------------ resource URI */

static int hex(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* Path part of a file URI: file:///p, file:/p, file://localhost/p; a bare absolute path is
 * accepted too (some importers pass one). NULL and a reason for anything else. */
static const char *uri_path_part(const char *uri, char *why, size_t why_size) {
    if (!uri || !*uri) {
        snprintf(why, why_size, "no fmuResourceLocation given (this FMU needs its resources)");
        return NULL;
    }
    if (uri[0] == '/') return uri;
    if (strncasecmp(uri, "file:", 5) != 0) {
        snprintf(why, why_size, "fmuResourceLocation '%s' is not a file URI", uri);
        return NULL;
    }
    const char *p = uri + 5;
    if (strncmp(p, "///", 3) == 0) return p + 2;
    if (strncasecmp(p, "//localhost/", 12) == 0) return p + 11;
    if (strncmp(p, "//", 2) == 0) {
        snprintf(why, why_size, "fmuResourceLocation '%s' names a remote host", uri);
        return NULL;
    }
    if (p[0] == '/') return p;
    snprintf(why, why_size, "fmuResourceLocation '%s' is not an absolute file URI", uri);
    return NULL;
}

char *shim_resource_path(const char *uri, char *why, size_t why_size) {
    const char *p = uri_path_part(uri, why, why_size);
    if (!p) return NULL;
    char *path = malloc(strlen(p) + 1), *q = path;
    if (!path) return NULL;
    for (; *p; p++) {
        if (*p == '%' && hex(p[1]) >= 0 && hex(p[2]) >= 0) {
            char c = (char)(hex(p[1]) * 16 + hex(p[2]));
            if (c == '\0') break;
            *q++ = c;
            p += 2;
        } else {
            *q++ = *p;
        }
    }
    *q = '\0';
    for (size_t n = strlen(path); n > 1 && path[n - 1] == '/'; n--) path[n - 1] = '\0';
    if (strstr(path, "%20")) {   /* pythonfmu would turn it into a space */
        snprintf(why, why_size, "resource path '%s' contains a literal '%%20'", path);
        free(path);
        return NULL;
    }
    return path;
}

/* ------------------------------------------------------------------ variables */

static int compare_key(const void *key, const void *element) {
    const shim_var *k = key, *v = element;
    if (k->type != v->type) return k->type < v->type ? -1 : 1;
    if (k->vr != v->vr) return k->vr < v->vr ? -1 : 1;
    return 0;
}

const shim_var *shim_find(int type, fmi2ValueReference vr) {
    shim_var key;
    memset(&key, 0, sizeof key);
    key.type = (unsigned char)type;
    key.vr = vr;
    return bsearch(&key, shim_model_table.vars, shim_model_table.n_vars, sizeof(shim_var),
                   compare_key);
}

const char *shim_phase_name(shim_phase phase) {
    switch (phase) {
    case PH_INSTANTIATED: return "instantiated";
    case PH_INIT: return "initialization mode";
    case PH_STEP_COMPLETE: return "step complete";
    case PH_STEP_FAILED: return "step failed";
    case PH_TERMINATED: return "terminated";
    case PH_ERROR: return "error";
    }
    return "?";
}

/* FMI 2.0 CS, table of section 4.2.4 and its footnotes: NULL when fmi2Set<T> may set v now. */
const char *shim_not_settable(const shim_var *v, shim_phase phase) {
    int input = v->causality == CAUS_INPUT;
    if (v->variability == VAR_CONSTANT) return "is a constant";
    switch (phase) {
    case PH_INSTANTIATED:
        if (input || v->initial == INIT_EXACT || v->initial == INIT_APPROX) return NULL;
        return v->causality == CAUS_OUTPUT ? "is an output (initial = calculated)"
                                           : "has initial = calculated";
    case PH_INIT:
        if (input || v->initial == INIT_EXACT) return NULL;
        return v->causality == CAUS_OUTPUT ? "is an output" : "has no initial = exact";
    case PH_STEP_COMPLETE:
        if (input || (v->causality == CAUS_PARAMETER && v->variability == VAR_TUNABLE)) return NULL;
        if (v->causality == CAUS_PARAMETER) return "is a fixed parameter (settable only before fmi2ExitInitializationMode)";
        return v->causality == CAUS_OUTPUT ? "is an output" : "is neither an input nor a tunable parameter";
    default:
        return "cannot be set in this state";
    }
}

int shim_known_category(const char *category) {
    for (size_t i = 0; i < shim_model_table.n_categories; i++)
        if (category && strcmp(category, shim_model_table.categories[i]) == 0) return 1;
    return 0;
}
