/* Loading what the shim stands in front of: libpython, the Python interpreter, pythonfmu's binary.
 *
 * - A Python importer (fmpy, libcosimpy) already has libpython and an initialised interpreter:
 *   nothing is loaded or initialised here.
 * - A C importer (FMU Compliance Checker, OMSimulator, a plain dlopen host) has neither. The shim
 *   then loads libpython with RTLD_GLOBAL ($PYTHONFMU_LIBPYTHON, else the build interpreter's
 *   library if it exists; LD_PRELOAD works too) and initialises the interpreter itself, with the
 *   program name set to $PYTHONFMU_PYTHON (else the build environment's python if it exists) so
 *   that a virtual environment's site-packages are found. Because the interpreter is initialised
 *   before pythonfmu's first instance, pythonfmu never finalises it (its PyState only finalises
 *   an interpreter it started itself).
 * - pythonfmu's library is dlopened RTLD_LOCAL from beside the shim (found with dladdr).
 * - Exit: pythonfmu's library (never unloaded: it has STB_GNU_UNIQUE symbols) destroys its
 *   static `std::shared_ptr<PyState> pyState` in the C++ static-destructor pass and then, in its
 *   ELF destructor onLibraryUnload(), assigns nullptr to that destroyed shared_ptr: a
 *   use-after-free (valgrind: "Invalid read of size 4 in finalizePythonInterpreter") that in a C
 *   host corrupts the heap and aborts the process in a later destructor (libgfortran's
 *   close_units: "free(): corrupted unsorted chunks", exit 134). The shim registers an atexit
 *   handler right after loading the library, which therefore runs before those destructors, and
 *   calls the library's own finalizePythonInterpreter() while pyState is still alive; both later
 *   destructors then see an empty shared_ptr and do nothing.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <wchar.h>

#include "shim.h"

/* Bind to the oldest symbol versions so the shim needs no newer glibc than pythonfmu's binary. */
__asm__(".symver dlopen,dlopen@GLIBC_2.2.5");
__asm__(".symver dlsym,dlsym@GLIBC_2.2.5");
__asm__(".symver dladdr,dladdr@GLIBC_2.2.5");
__asm__(".symver dlerror,dlerror@GLIBC_2.2.5");

typedef int py_is_initialized_t(void);
typedef void py_initialize_ex_t(int);
typedef void *py_save_thread_t(void);
typedef void py_set_program_name_t(const wchar_t *);
typedef int py_gil_ensure_t(void);
typedef void py_gil_release_t(int);
typedef int py_run_string_t(const char *);

static pthread_mutex_t boot_lock = PTHREAD_MUTEX_INITIALIZER;
static inner_api api;
static int booted;
static int we_initialised_python;
static volatile int exiting;
static int live_instances;
static void (*inner_finalize)(void);
static wchar_t program_name[4096];

int shim_exiting(void) { return exiting; }

void shim_count_instance(int delta) { __sync_fetch_and_add(&live_instances, delta); }

static void flush_python_stdio(void) {
    py_is_initialized_t *is_init = (py_is_initialized_t *)dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    py_gil_ensure_t *ensure = (py_gil_ensure_t *)dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    py_gil_release_t *release = (py_gil_release_t *)dlsym(RTLD_DEFAULT, "PyGILState_Release");
    py_run_string_t *run = (py_run_string_t *)dlsym(RTLD_DEFAULT, "PyRun_SimpleString");
    if (!is_init || !ensure || !release || !run || !is_init()) return;
    int gil = ensure();
    run("import sys\nfor _f in (sys.stdout, sys.stderr):\n    _f is not None and _f.flush()\n");
    release(gil);
}

static void shim_at_exit(void) {
    exiting = 1;
    if (we_initialised_python && __sync_fetch_and_add(&live_instances, 0) == 0) flush_python_stdio();
    if (inner_finalize) inner_finalize();
}

/* Directory of this shared object (dladdr of one of its functions), without trailing slash. */
static int shim_directory(char *dir, size_t size) {
    Dl_info info;
    char resolved[4096];
    if (!dladdr((void *)&shim_boot, &info) || !info.dli_fname) return 0;
    if (!realpath(info.dli_fname, resolved)) snprintf(resolved, sizeof resolved, "%s", info.dli_fname);
    char *slash = strrchr(resolved, '/');
    if (!slash) return 0;
    *slash = '\0';
    snprintf(dir, size, "%s", resolved);
    return 1;
}

static int load_libpython(char *why, size_t why_size) {
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized")) return 1;
    const char *candidates[2] = {getenv("PYTHONFMU_LIBPYTHON"), shim_model_table.build_libpython};
    for (int i = 0; i < 2; i++) {
        if (candidates[i] && *candidates[i] && dlopen(candidates[i], RTLD_NOW | RTLD_GLOBAL))
            return 1;
    }
    snprintf(why, why_size,
             "libpython is not loaded in this process and could not be loaded (tried "
             "$PYTHONFMU_LIBPYTHON='%s' and the build interpreter's '%s'): start the importer with "
             "LD_PRELOAD=<libpython3.X.so of a Python that has numpy, scipy, cvxpy, clarabel> or "
             "set PYTHONFMU_LIBPYTHON (see docs/fmi-import.md)",
             candidates[0] ? candidates[0] : "", shim_model_table.build_libpython);
    return 0;
}

static char boot_warning[1024];   /* said once, by the fmi2Instantiate that started Python */

/* The interpreter looks for <prefix>/lib/python3.X with the X of the loaded libpython: an
 * environment of another minor version silently contributes no packages, which reads as
 * "No module named 'numpy'". Say so instead. */
static void check_minor_version(const char *python) {
    typedef const char *py_get_version_t(void);
    py_get_version_t *version = (py_get_version_t *)dlsym(RTLD_DEFAULT, "Py_GetVersion");
    int major, minor;
    char root[4096], want[4200];
    if (!version || sscanf(version(), "%d.%d", &major, &minor) != 2) return;
    snprintf(root, sizeof root, "%s", python);
    for (int i = 0; i < 2; i++) {   /* <root>/bin/python -> <root> */
        char *slash = strrchr(root, '/');
        if (!slash) return;
        *slash = '\0';
    }
    /* Only where that folder decides: a virtual environment (pyvenv.cfg), or an interpreter
     * that is not a symlink (its prefix is <root>); a bare symlink is resolved by Python. */
    char target[16];
    snprintf(want, sizeof want, "%s/pyvenv.cfg", root);
    int venv = access(want, F_OK) == 0;
    if (!venv && readlink(python, target, sizeof target) >= 0) return;   /* a symlink */
    snprintf(want, sizeof want, "%s/lib/python%d.%d", root, major, minor);
    if (access(want, F_OK) == 0) return;
    snprintf(boot_warning, sizeof boot_warning,
             "the Python environment of '%s' has no lib/python%d.%d, but the loaded libpython "
             "is %d.%d: its packages will not be found (\"No module named ...\"); set "
             "PYTHONFMU_PYTHON to an environment of Python %d.%d, or load the libpython of that "
             "environment's version (see docs/fmi-import.md)", python, major, minor, major, minor,
             major, minor);
}

static void set_program_name(void) {
    const char *python = getenv("PYTHONFMU_PYTHON");
    if (!python || !*python) python = shim_model_table.build_python;
    if (!python || !*python || access(python, X_OK) != 0) return;
    check_minor_version(python);
    py_set_program_name_t *set = (py_set_program_name_t *)dlsym(RTLD_DEFAULT, "Py_SetProgramName");
    if (!set || mbstowcs(program_name, python, 4095) == (size_t)-1) return;
    program_name[4095] = L'\0';
    set(program_name);
}

static int start_python(char *why, size_t why_size) {
    py_is_initialized_t *is_init = (py_is_initialized_t *)dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    py_initialize_ex_t *init = (py_initialize_ex_t *)dlsym(RTLD_DEFAULT, "Py_InitializeEx");
    py_save_thread_t *save = (py_save_thread_t *)dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    if (!is_init || !init || !save) {
        snprintf(why, why_size, "the loaded libpython lacks Py_IsInitialized/Py_InitializeEx");
        return 0;
    }
    if (is_init()) return 1;   /* a Python importer, or another FMU, started it */
    set_program_name();
    init(0);                   /* 0: leave the importer's signal handlers alone */
    save();                    /* release the GIL; pythonfmu takes it per call */
    we_initialised_python = 1;
    return 1;
}

#define BIND(field, symbol) \
    if (!(api.field = (symbol##TYPE *)dlsym(handle, #symbol))) missing = #symbol;

static int load_inner(char *why, size_t why_size) {
    char dir[4096], path[4352];
    const char *missing = NULL;
    if (!shim_directory(dir, sizeof dir)) {
        snprintf(why, why_size, "cannot locate the shim library itself (dladdr failed)");
        return 0;
    }
    snprintf(path, sizeof path, "%s/%s", dir, shim_model_table.inner_library);
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
    if (!handle) {
        snprintf(why, why_size, "cannot load pythonfmu's library: %s", dlerror());
        return 0;
    }
    BIND(Instantiate, fmi2Instantiate) BIND(FreeInstance, fmi2FreeInstance)
    BIND(SetupExperiment, fmi2SetupExperiment)
    BIND(EnterInitializationMode, fmi2EnterInitializationMode)
    BIND(ExitInitializationMode, fmi2ExitInitializationMode) BIND(Terminate, fmi2Terminate)
    BIND(Reset, fmi2Reset) BIND(GetReal, fmi2GetReal) BIND(GetInteger, fmi2GetInteger)
    BIND(GetBoolean, fmi2GetBoolean) BIND(GetString, fmi2GetString) BIND(SetReal, fmi2SetReal)
    BIND(SetInteger, fmi2SetInteger) BIND(SetBoolean, fmi2SetBoolean) BIND(SetString, fmi2SetString)
    BIND(GetFMUstate, fmi2GetFMUstate) BIND(SetFMUstate, fmi2SetFMUstate)
    BIND(FreeFMUstate, fmi2FreeFMUstate) BIND(SerializedFMUstateSize, fmi2SerializedFMUstateSize)
    BIND(SerializeFMUstate, fmi2SerializeFMUstate) BIND(DeSerializeFMUstate, fmi2DeSerializeFMUstate)
    BIND(DoStep, fmi2DoStep)
    if (missing) {
        snprintf(why, why_size, "pythonfmu's library %s lacks %s", path, missing);
        return 0;
    }
    inner_finalize = (void (*)(void))dlsym(handle, "finalizePythonInterpreter");
    atexit(shim_at_exit);   /* after the library's own registrations: runs before them */
    return 1;
}

const inner_api *shim_boot(char *why, size_t why_size, char *warning, size_t warning_size) {
    const inner_api *result = NULL;
    pthread_mutex_lock(&boot_lock);
    if (booted || (load_libpython(why, why_size) && start_python(why, why_size)
                   && load_inner(why, why_size))) {
        booted = 1;
        result = &api;
        snprintf(warning, warning_size, "%s", boot_warning);
        boot_warning[0] = '\0';
    }
    pthread_mutex_unlock(&boot_lock);
    return result;
}
