/* Internal declarations of the FMI 2.0 Co-Simulation shim put in front of pythonfmu's binary.
 *
 * The shim is compiled once per FMU by buildtools/shim.py together with a generated variable
 * table (shim_model_table, taken from the FMU's final modelDescription.xml) and shipped as
 * binaries/linux64/<modelIdentifier>.so; pythonfmu's original library ships beside it as
 * binaries/linux64/<modelIdentifier>_pythonfmu.so and receives every call the shim accepts.
 * See docs/fmi-import.md for what the shim adds and why.
 */
#ifndef SCV_SHIM_H
#define SCV_SHIM_H

#include <stddef.h>

#include "fmi2Functions.h"

#define SHIM_HIDDEN __attribute__((visibility("hidden")))

enum shim_type { SHIM_REAL, SHIM_INTEGER, SHIM_BOOLEAN, SHIM_STRING, SHIM_ENUMERATION };
enum shim_causality { CAUS_PARAMETER, CAUS_CALCULATED_PARAMETER, CAUS_INPUT, CAUS_OUTPUT,
                      CAUS_LOCAL, CAUS_INDEPENDENT };
enum shim_variability { VAR_CONSTANT, VAR_FIXED, VAR_TUNABLE, VAR_DISCRETE, VAR_CONTINUOUS };
enum shim_initial { INIT_NONE, INIT_EXACT, INIT_APPROX, INIT_CALCULATED };

/* One ScalarVariable of the modelDescription (aliases appear once per name). */
typedef struct {
    const char *name;
    fmi2ValueReference vr;
    unsigned char type, causality, variability, initial, has_min, has_max;
    double min, max;
} shim_var;

/* What the build knows about the FMU; generated as <model>_shim_table.c. */
typedef struct {
    const char *model_identifier;
    const char *guid;
    const char *inner_library;   /* file name of pythonfmu's binary beside the shim */
    const char *build_libpython; /* libpython of the build interpreter (fallback), or "" */
    const char *build_python;    /* python executable of the build environment, or "" */
    double time_tolerance;       /* relative tolerance on currentCommunicationPoint */
    size_t n_vars;
    const shim_var *vars;        /* sorted by (type, vr) */
    size_t n_categories;
    const char *const *categories;
} shim_model;

extern const shim_model shim_model_table SHIM_HIDDEN;

/* Phases of the FMI 2.0 Co-Simulation state machine (bit masks). */
typedef enum {
    PH_INSTANTIATED = 1, PH_INIT = 2, PH_STEP_COMPLETE = 4, PH_STEP_FAILED = 8,
    PH_TERMINATED = 16, PH_ERROR = 32
} shim_phase;
#define PH_ANY (PH_INSTANTIATED | PH_INIT | PH_STEP_COMPLETE | PH_STEP_FAILED | PH_TERMINATED | PH_ERROR)
#define PH_GET (PH_INIT | PH_STEP_COMPLETE | PH_STEP_FAILED | PH_TERMINATED | PH_ERROR)
#define PH_SET (PH_INSTANTIATED | PH_INIT | PH_STEP_COMPLETE)

/* The FMI functions whose call the state machine checks: index of shim_calls[] (shim_fmi2.c),
 * the one table of the phases each may be called in. */
typedef enum {
    CALL_SET_DEBUG_LOGGING, CALL_SETUP_EXPERIMENT, CALL_ENTER_INIT, CALL_EXIT_INIT,
    CALL_TERMINATE, CALL_RESET, CALL_DO_STEP, CALL_GET, CALL_SET, CALL_GET_REAL_STATUS,
    CALL_GET_BOOLEAN_STATUS, CALL_GET_FMU_STATE, CALL_SET_FMU_STATE, CALL_FREE_FMU_STATE,
    CALL_SERIALIZED_SIZE, CALL_SERIALIZE, CALL_DESERIALIZE, CALL_COUNT
} shim_call;

typedef struct {
    const char *name;   /* FMI function name, as logged ("fmi2Get<T>" for every getter) */
    int phases;         /* bit mask of shim_phase values in which the call is allowed */
} shim_call_rule;

extern const shim_call_rule shim_calls[CALL_COUNT] SHIM_HIDDEN;

/* The inner (pythonfmu) library's entry points. */
typedef struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2DoStepTYPE *DoStep;
} inner_api;

typedef struct shim_state shim_state;   /* shim_state.c */

typedef struct {
    fmi2CallbackFunctions host;      /* copy of the importer's callbacks */
    fmi2CallbackFunctions inner_cb;  /* what the inner library gets: our logger, us as env */
    const inner_api *api;
    char *name;
    char *resources;                 /* decoded absolute path of the resources folder */
    fmi2Boolean visible;
    fmi2Component inner;
    int inner_dead;                  /* the inner instance raised a Python exception */
    shim_phase phase;
    double t_start, t_next;          /* experiment start, expected next communication point */
    int logging_on;
    char **categories;
    size_t n_categories;
    fmi2Status logged;               /* worst status the inner logged during the current call */
    shim_state *states;              /* live FMU states handed out by this instance */
} shim_instance;

/* shim_boot.c */
/* Load libpython, start Python (C hosts), load pythonfmu's library; NULL and ``why`` on failure.
 * ``warning`` gets a problem worth telling the host once (e.g. a Python minor-version mismatch). */
const inner_api *shim_boot(char *why, size_t why_size, char *warning, size_t warning_size) SHIM_HIDDEN;
int shim_exiting(void) SHIM_HIDDEN;
void shim_count_instance(int delta) SHIM_HIDDEN;

/* shim_support.c */
void shim_host_log(const fmi2CallbackFunctions *cb, const char *name, fmi2Status status,
                   const char *fmt, ...) SHIM_HIDDEN __attribute__((format(printf, 4, 5)));
void shim_log(shim_instance *s, fmi2Status status, const char *fmt, ...) SHIM_HIDDEN
    __attribute__((format(printf, 3, 4)));
fmi2Status shim_refuse(shim_instance *s, const char *fmt, ...) SHIM_HIDDEN
    __attribute__((format(printf, 2, 3)));
void shim_inner_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                       fmi2String category, fmi2String message, ...) SHIM_HIDDEN;
char *shim_resource_path(const char *uri, char *why, size_t why_size) SHIM_HIDDEN;
const shim_var *shim_find(int type, fmi2ValueReference vr) SHIM_HIDDEN;
const char *shim_phase_name(shim_phase phase) SHIM_HIDDEN;
const char *shim_not_settable(const shim_var *v, shim_phase phase) SHIM_HIDDEN;
int shim_known_category(const char *category) SHIM_HIDDEN;
char *shim_strdup(const char *text) SHIM_HIDDEN;

/* shim_state.c */
void shim_free_states(shim_instance *s) SHIM_HIDDEN;

/* shim_fmi2.c */
int shim_allowed(shim_instance *s, shim_call call, const char *function) SHIM_HIDDEN;
fmi2Status shim_finish(shim_instance *s, const char *function, fmi2Status status) SHIM_HIDDEN;
int shim_revive(shim_instance *s, const char *function) SHIM_HIDDEN;

#endif
