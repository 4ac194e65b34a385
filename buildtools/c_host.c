/* A minimal FMI 2.0 Co-Simulation host in C (about 90 lines): what a C tool does to an FMU.
 *
 *   c_host UNZIPPED_FMU_DIR MODEL_IDENTIFIER [STEPS [STEP_SIZE [NAME=VALUE|NAME=@ ...]]]
 *
 * dlopens <dir>/binaries/linux64/<model>.so, instantiates with the GUID of
 * <dir>/modelDescription.xml and the resource URI file://<dir>/resources (override with
 * C_HOST_URI; C_HOST_LOGGING=1 turns logging on), sets Real/Boolean variables given as
 * VR:TYPE=VALUE (TYPE r or b) before initialisation, runs STEPS doSteps (default 10) of STEP_SIZE
 * (default 0.008), prints every status, terminates, frees, dlcloses and returns 0 when every
 * call answered fmi2OK. Used by tests/fmu/test_interop_shim.py (C-host exit behaviour) and
 * documented in docs/fmi-import.md. Not part of any FMU.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void host_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    va_list args;
    (void)env;
    printf("log [%s] status=%d category=%s: ", name ? name : "?", (int)status,
           category ? category : "");
    va_start(args, message);
    vprintf(message, args);
    va_end(args);
    printf("\n");
}

/* The guid attribute of <dir>/modelDescription.xml (enough for the FMUs of this project). */
static void read_guid(const char *dir, char *guid, size_t size) {
    char path[4096], text[65536];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    FILE *f = fopen(path, "r");
    if (!f) return;
    size_t n = fread(text, 1, sizeof text - 1, f);
    fclose(f);
    text[n] = '\0';
    char *p = strstr(text, "guid=\"");
    if (!p) return;
    p += 6;
    size_t i = 0;
    while (p[i] && p[i] != '"' && i + 1 < size) { guid[i] = p[i]; i++; }
    guid[i] = '\0';
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name); \
    if (!name) { printf("missing symbol %s\n", #name); return 3; }

#define CHECK(call) do { fmi2Status s_ = (call); printf("%s -> %d\n", #call, (int)s_); \
    if (s_ != fmi2OK) failures++; } while (0)

int main(int argc, char **argv) {
    char path[4096], uri[4200];
    int failures = 0, steps = argc > 3 ? atoi(argv[3]) : 10;
    double h = argc > 4 ? atof(argv[4]) : 0.008, t = 0.0;
    if (argc < 3) { fprintf(stderr, "usage: %s FMU_DIR MODEL [STEPS [H [VR:TYPE=VALUE ...]]]\n", argv[0]); return 2; }
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("dlopen failed: %s\n", dlerror()); return 3; }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)
    LOAD(fmi2SetReal) LOAD(fmi2SetBoolean)
    if (getenv("C_HOST_URI")) snprintf(uri, sizeof uri, "%s", getenv("C_HOST_URI"));
    else snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    fmi2CallbackFunctions cb = {host_logger, calloc, free, NULL, NULL};
    char guid[256] = "";
    read_guid(argv[1], guid, sizeof guid);
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, guid, uri, &cb, fmi2False,
                                      getenv("C_HOST_LOGGING") ? fmi2True : fmi2False);
    printf("fmi2Instantiate -> %s\n", c ? "instance" : "NULL");
    if (!c) { dlclose(lib); return 4; }
    for (int i = 5; i < argc; i++) {
        unsigned vr; char type; double value;
        if (sscanf(argv[i], "%u:%c=%lf", &vr, &type, &value) != 3) { printf("bad argument %s\n", argv[i]); return 2; }
        if (type == 'b') { fmi2Boolean b = value != 0.0; CHECK(fmi2SetBoolean(c, &vr, 1, &b)); }
        else CHECK(fmi2SetReal(c, &vr, 1, &value));
    }
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(fmi2EnterInitializationMode(c));
    CHECK(fmi2ExitInitializationMode(c));
    for (int k = 0; k < steps; k++) { CHECK(fmi2DoStep(c, t, h, fmi2True)); t = (k + 1) * h; }
    CHECK(fmi2Terminate(c));
    fmi2FreeInstance(c);
    printf("fmi2FreeInstance done\n");
    if (!getenv("C_HOST_NO_DLCLOSE")) { printf("dlclose -> %d\n", dlclose(lib)); }
    printf("host exits with %d\n", failures ? 1 : 0);
    fflush(stdout);
    return failures ? 1 : 0;
}
