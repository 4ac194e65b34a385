/* The FMI 2.0 Co-Simulation functions of the shim: check, forward to pythonfmu, map the answer.
 *
 * Policy (docs/fmi-import.md):
 * - the FMI 2.0 CS state machine (section 4.2.4) is enforced; an illegal call, a bad argument or
 *   a refused value answers fmi2Error with a logged reason, and the instance enters the error
 *   state, from which fmi2Reset, fmi2SetFMUstate, fmi2FreeInstance and the getters lead on;
 * - a value reference must exist for the call's type; fmi2Set<T> follows the causality,
 *   variability and initial rules of the state; Real values must be finite and parameters
 *   and inputs within their declared min/max; doStep needs h > 0 and currentCommunicationPoint equal to the end of the
 *   previous step (relative tolerance from the table);
 * - an error the Python layer logs during a call turns the call's answer into fmi2Error
 *   (pythonfmu ignores what the Python methods return);
 * - pythonfmu's fmi2Fatal (a Python exception; pythonfmu has then released the instance's
 *   Python objects) becomes fmi2Error: the dead inner instance is never called again (not even
 *   freed: its destructor would release the same objects twice), fmi2Reset and fmi2SetFMUstate
 *   create a fresh one, other instances are unaffected;
 * - this FMU never answers fmi2Fatal.
 */
#define _GNU_SOURCE
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "shim.h"

#define SELF shim_instance *s = (shim_instance *)c; if (!s) return fmi2Error
#define REFUSE shim_refuse

static const char *type_names[] = {"Real", "Integer", "Boolean", "String", "Enumeration"};

/* FMI 2.0 Co-Simulation, section 4.2.4: in which phases each function may be called. The one
 * place the call sequence is decided; the Python layer behind the shim has no copy of it.
 * fmi2FreeInstance is allowed in every phase; the functions this FMU does not provide
 * (asynchronous steps, derivatives) answer fmi2Error in every phase. */
const shim_call_rule shim_calls[CALL_COUNT] = {
    [CALL_SET_DEBUG_LOGGING] = {"fmi2SetDebugLogging", PH_ANY},
    [CALL_SETUP_EXPERIMENT] = {"fmi2SetupExperiment", PH_INSTANTIATED},
    [CALL_ENTER_INIT] = {"fmi2EnterInitializationMode", PH_INSTANTIATED},
    [CALL_EXIT_INIT] = {"fmi2ExitInitializationMode", PH_INIT},
    [CALL_TERMINATE] = {"fmi2Terminate", PH_STEP_COMPLETE | PH_STEP_FAILED},
    [CALL_RESET] = {"fmi2Reset", PH_ANY},
    [CALL_DO_STEP] = {"fmi2DoStep", PH_STEP_COMPLETE},
    [CALL_GET] = {"fmi2Get<T>", PH_GET},
    [CALL_SET] = {"fmi2Set<T>", PH_SET},
    [CALL_GET_REAL_STATUS] = {"fmi2GetRealStatus", PH_STEP_COMPLETE | PH_STEP_FAILED | PH_TERMINATED},
    [CALL_GET_BOOLEAN_STATUS] = {"fmi2GetBooleanStatus", PH_STEP_COMPLETE | PH_STEP_FAILED | PH_TERMINATED},
    [CALL_GET_FMU_STATE] = {"fmi2GetFMUstate", PH_ANY},
    [CALL_SET_FMU_STATE] = {"fmi2SetFMUstate", PH_ANY},
    [CALL_FREE_FMU_STATE] = {"fmi2FreeFMUstate", PH_ANY},
    [CALL_SERIALIZED_SIZE] = {"fmi2SerializedFMUstateSize", PH_ANY},
    [CALL_SERIALIZE] = {"fmi2SerializeFMUstate", PH_ANY},
    [CALL_DESERIALIZE] = {"fmi2DeSerializeFMUstate", PH_ANY},
};

/* May ``call`` (logged as ``function``) run now? Else log why and enter the error state. */
int shim_allowed(shim_instance *s, shim_call call, const char *function) {
    int mask = shim_calls[call].phases;
    if (shim_exiting()) {
        shim_log(s, fmi2Error, "%s: the process is exiting", function);
        return 0;
    }
    if (!(s->phase & mask)) {
        shim_log(s, fmi2Error, "%s: illegal call in state '%s'%s", function, shim_phase_name(s->phase),
                 s->phase == PH_ERROR ? " (an earlier call answered fmi2Error; fmi2Reset or "
                                        "fmi2SetFMUstate lead on)" : "");
        s->phase = PH_ERROR;
        return 0;
    }
    if (s->inner_dead) {
        shim_log(s, fmi2Error, "%s: this instance lost its Python object in an earlier Python "
                 "exception; call fmi2Reset or fmi2SetFMUstate first", function);
        s->phase = PH_ERROR;
        return 0;
    }
    s->logged = fmi2OK;
    return 1;
}

fmi2Status shim_finish(shim_instance *s, const char *function, fmi2Status status) {
    if (status == fmi2Fatal) {
        s->inner_dead = 1;
        shim_log(s, fmi2Error, "%s: pythonfmu answered fmi2Fatal after a Python exception "
                 "(reported above); answered fmi2Error instead: this instance is unusable until "
                 "fmi2Reset or fmi2SetFMUstate, other instances are not affected", function);
        status = fmi2Error;
    } else if (status < fmi2Error && s->logged >= fmi2Error) {
        shim_log(s, fmi2Error, "%s: the model reported an error (above); answered fmi2Error", function);
        status = fmi2Error;
    } else if (status == fmi2OK && s->logged == fmi2Warning) {
        status = fmi2Warning;
    } else if (status > fmi2Fatal || status < fmi2OK) {
        shim_log(s, fmi2Error, "%s: pythonfmu answered the unknown status %d", function, (int)status);
        status = fmi2Error;
    }
    if (status >= fmi2Error) s->phase = PH_ERROR;
    s->logged = fmi2OK;
    return status;
}

/* After a Python exception the inner instance is gone: make a fresh one (fmi2Reset, SetFMUstate). */
int shim_revive(shim_instance *s, const char *function) {
    if (!s->inner_dead) return 1;
    s->logged = fmi2OK;
    fmi2Component fresh = s->api->Instantiate(s->name, fmi2CoSimulation, shim_model_table.guid,
                                              s->resources, &s->inner_cb, s->visible, fmi2True);
    if (!fresh) {
        shim_log(s, fmi2Error, "%s: could not re-create the Python instance", function);
        return 0;
    }
    s->inner = fresh;   /* the dead one is deliberately leaked (a few hundred bytes) */
    s->inner_dead = 0;
    shim_log(s, fmi2OK, "%s: re-created the Python instance lost in a Python exception", function);
    return 1;
}

/* ------------------------------------------------------------------ common */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    SELF;
    if (!shim_allowed(s, CALL_SET_DEBUG_LOGGING, "fmi2SetDebugLogging")) return fmi2Error;
    if (nCategories > 0 && !categories) return REFUSE(s, "fmi2SetDebugLogging: categories is NULL");
    for (size_t i = 0; i < nCategories; i++) {
        if (!shim_known_category(categories[i]))
            return REFUSE(s, "fmi2SetDebugLogging: unknown log category '%s'",
                          categories[i] ? categories[i] : "(null)");
    }
    for (size_t i = 0; i < s->n_categories; i++) free(s->categories[i]);
    free(s->categories);
    s->categories = nCategories ? calloc(nCategories, sizeof(char *)) : NULL;
    s->n_categories = s->categories ? nCategories : 0;
    for (size_t i = 0; i < s->n_categories; i++) s->categories[i] = shim_strdup(categories[i]);
    s->logging_on = loggingOn == fmi2True;
    return fmi2OK;   /* pythonfmu keeps logging everything to the shim, which filters */
}

static int check_resources(const fmi2CallbackFunctions *cb, const char *name, const char *uri,
                           const char *path) {
    char marker[4200];
    if (access(path, F_OK) != 0) {
        shim_host_log(cb, name, fmi2Error, "fmi2Instantiate: the resources folder '%s' (from "
                      "fmuResourceLocation '%s') does not exist", path, uri);
        return 0;
    }
    snprintf(marker, sizeof marker, "%s/slavemodule.txt", path);
    if (access(marker, R_OK) != 0) {
        shim_host_log(cb, name, fmi2Error, "fmi2Instantiate: '%s' (from fmuResourceLocation '%s') "
                      "is not this FMU's resources folder: it has no slavemodule.txt", path, uri);
        return 0;
    }
    return 1;
}

static int check_instantiate(const fmi2CallbackFunctions *cb, fmi2String name, fmi2Type type,
                             fmi2String guid) {
    if (!name || !*name) {
        shim_host_log(cb, "", fmi2Error, "fmi2Instantiate: instanceName is missing");
        return 0;
    }
    if (type != fmi2CoSimulation) {
        shim_host_log(cb, name, fmi2Error, "fmi2Instantiate: %s implements Co-Simulation only",
                      shim_model_table.model_identifier);
        return 0;
    }
    if (!guid || strcmp(guid, shim_model_table.guid) != 0) {
        shim_host_log(cb, name, fmi2Error, "fmi2Instantiate: GUID '%s' is not this FMU's '%s'",
                      guid ? guid : "(null)", shim_model_table.guid);
        return 0;
    }
    if (shim_exiting()) return 0;
    return 1;
}

static void free_instance(shim_instance *s) {
    for (size_t i = 0; i < s->n_categories; i++) free(s->categories[i]);
    free(s->categories);
    free(s->name);
    free(s->resources);
    free(s);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    char why[2048] = "", warning[1024] = "";
    if (!functions || !check_instantiate(functions, instanceName, fmuType, fmuGUID)) return NULL;
    char *path = shim_resource_path(fmuResourceLocation, why, sizeof why);
    if (!path) {
        shim_host_log(functions, instanceName, fmi2Error, "fmi2Instantiate: %s", why);
        return NULL;
    }
    const inner_api *api = check_resources(functions, instanceName, fmuResourceLocation, path)
                               ? shim_boot(why, sizeof why, warning, sizeof warning) : NULL;
    if (*warning) shim_host_log(functions, instanceName, fmi2Warning, "fmi2Instantiate: %s", warning);
    shim_instance *s = api ? calloc(1, sizeof *s) : NULL;
    if (!s) {
        if (api) snprintf(why, sizeof why, "out of memory");
        if (*why) shim_host_log(functions, instanceName, fmi2Error, "fmi2Instantiate: %s", why);
        free(path);
        return NULL;
    }
    s->host = *functions;
    s->inner_cb = (fmi2CallbackFunctions){shim_inner_logger,
                                          functions->allocateMemory ? functions->allocateMemory : calloc,
                                          functions->freeMemory ? functions->freeMemory : free, NULL, s};
    s->api = api;
    s->name = shim_strdup(instanceName);
    s->resources = path;
    s->visible = visible;
    s->logging_on = loggingOn == fmi2True;
    s->phase = PH_INSTANTIATED;
    s->inner = api->Instantiate(instanceName, fmi2CoSimulation, fmuGUID, path, &s->inner_cb,
                                visible, fmi2True);
    if (!s->inner) {
        shim_log(s, fmi2Error, "fmi2Instantiate: pythonfmu could not create the instance (above)");
        free_instance(s);
        return NULL;
    }
    shim_count_instance(+1);
    return s;
}

void fmi2FreeInstance(fmi2Component c) {
    shim_instance *s = (shim_instance *)c;
    if (!s) return;
    shim_free_states(s);   /* states the host did not free die with their instance */
    if (!s->inner_dead && !shim_exiting()) s->api->FreeInstance(s->inner);
    shim_count_instance(-1);
    free_instance(s);
}

/* ------------------------------------------------------------------ life cycle */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    SELF;
    const char *fn = "fmi2SetupExperiment";
    if (!shim_allowed(s, CALL_SETUP_EXPERIMENT, fn)) return fmi2Error;
    if (!isfinite(startTime)) return REFUSE(s, "%s: startTime %g is not finite", fn, startTime);
    if (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime))
        return REFUSE(s, "%s: stopTime %g is not a finite time >= startTime %g", fn, stopTime, startTime);
    if (toleranceDefined && !(isfinite(tolerance) && tolerance > 0.0))
        return REFUSE(s, "%s: tolerance %g is not > 0", fn, tolerance);
    fmi2Status status = shim_finish(s, fn, s->api->SetupExperiment(
        s->inner, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime));
    if (status <= fmi2Warning) s->t_start = s->t_next = startTime;
    return status;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    SELF;
    if (!shim_allowed(s, CALL_ENTER_INIT, "fmi2EnterInitializationMode")) return fmi2Error;
    fmi2Status status = shim_finish(s, "fmi2EnterInitializationMode",
                                    s->api->EnterInitializationMode(s->inner));
    if (status <= fmi2Warning) s->phase = PH_INIT;
    return status;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    SELF;
    if (!shim_allowed(s, CALL_EXIT_INIT, "fmi2ExitInitializationMode")) return fmi2Error;
    fmi2Status status = shim_finish(s, "fmi2ExitInitializationMode",
                                    s->api->ExitInitializationMode(s->inner));
    if (status <= fmi2Warning) {
        s->phase = PH_STEP_COMPLETE;
        s->t_next = s->t_start;
    }
    return status;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    SELF;
    if (!shim_allowed(s, CALL_TERMINATE, "fmi2Terminate")) return fmi2Error;
    fmi2Status status = shim_finish(s, "fmi2Terminate", s->api->Terminate(s->inner));
    if (status <= fmi2Warning) s->phase = PH_TERMINATED;
    return status;
}

fmi2Status fmi2Reset(fmi2Component c) {
    SELF;
    if (shim_exiting()) return fmi2Error;
    if (!(shim_calls[CALL_RESET].phases & s->phase))
        return REFUSE(s, "fmi2Reset: illegal call in state '%s'", shim_phase_name(s->phase));
    fmi2Status status;
    if (s->inner_dead) {
        status = shim_revive(s, "fmi2Reset") ? fmi2OK : fmi2Error;
    } else {
        s->logged = fmi2OK;
        status = shim_finish(s, "fmi2Reset", s->api->Reset(s->inner));
    }
    if (status <= fmi2Warning) {
        s->phase = PH_INSTANTIATED;
        s->t_start = s->t_next = 0.0;
    } else {
        s->phase = PH_ERROR;
    }
    return status;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    SELF;
    const char *fn = "fmi2DoStep";
    double t = currentCommunicationPoint, h = communicationStepSize;
    if (!shim_allowed(s, CALL_DO_STEP, fn)) return fmi2Error;
    if (!(isfinite(h) && h > 0.0))
        return REFUSE(s, "%s: communicationStepSize must be > 0, got %.17g", fn, h);
    double scale = fmax(1.0, fmax(fabs(s->t_next), 1e3 * h));
    if (!isfinite(t) || fabs(t - s->t_next) > shim_model_table.time_tolerance * scale)
        return REFUSE(s, "%s: currentCommunicationPoint %.17g differs from the expected %.17g (the "
                      "end of the previous step); time gaps and rewinds need fmi2SetFMUstate",
                      fn, t, s->t_next);
    fmi2Status status = shim_finish(s, fn, s->api->DoStep(s->inner, t, h,
                                                          noSetFMUStatePriorToCurrentPoint));
    if (status <= fmi2Warning) s->t_next = t + h;
    else if (status == fmi2Discard) s->phase = PH_STEP_FAILED;
    return status;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    SELF;
    return REFUSE(s, "fmi2CancelStep: no asynchronous step is in progress (doStep never answers fmi2Pending)");
}

/* ------------------------------------------------------------------ get / set */

static int check_refs(shim_instance *s, const char *fn, int type, const fmi2ValueReference vr[],
                      size_t nvr, const void *values) {
    if (nvr > 0 && (!vr || !values)) {
        REFUSE(s, "%s: value reference or value array is NULL", fn);
        return 0;
    }
    for (size_t i = 0; i < nvr; i++) {
        if (!shim_find(type, vr[i])) {
            REFUSE(s, "%s: no %s variable has value reference %u", fn, type_names[type], vr[i]);
            return 0;
        }
    }
    return 1;
}

static const char *bad_value(const shim_var *v, int type, const void *values, size_t i, char *buf,
                             size_t size) {
    int parameter = v->causality == CAUS_PARAMETER || v->causality == CAUS_INPUT;  /* ranged */
    double x;
    if (type == SHIM_REAL) x = ((const fmi2Real *)values)[i];
    else if (type == SHIM_INTEGER) x = ((const fmi2Integer *)values)[i];
    else if (type == SHIM_STRING) return ((const fmi2String *)values)[i] ? NULL : "is a NULL string";
    else return NULL;
    if (!isfinite(x)) snprintf(buf, size, "= %g is not finite", x);
    else if (parameter && v->has_min && x < v->min) snprintf(buf, size, "= %.17g is below its min %.17g", x, v->min);
    else if (parameter && v->has_max && x > v->max) snprintf(buf, size, "= %.17g is above its max %.17g", x, v->max);
    else return NULL;
    return buf;
}

static int check_set(shim_instance *s, const char *fn, int type, const fmi2ValueReference vr[],
                     size_t nvr, const void *values) {
    char buf[160];
    if (!shim_allowed(s, CALL_SET, fn) || !check_refs(s, fn, type, vr, nvr, values)) return 0;
    for (size_t i = 0; i < nvr; i++) {
        const shim_var *v = shim_find(type, vr[i]);
        const char *why = shim_not_settable(v, s->phase);
        if (!why) why = bad_value(v, type, values, i, buf, sizeof buf);
        if (why) {
            REFUSE(s, "%s: '%s' %s (state '%s'); no value of this call was set", fn, v->name, why,
                   shim_phase_name(s->phase));
            return 0;
        }
    }
    return 1;
}

#define GETTER(T, TYPE)                                                                        \
    fmi2Status fmi2Get##T(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,          \
                          fmi2##T value[]) {                                                   \
        SELF;                                                                                  \
        if (!shim_allowed(s, CALL_GET, "fmi2Get" #T)                                             \
            || !check_refs(s, "fmi2Get" #T, TYPE, vr, nvr, value)) return fmi2Error;           \
        return shim_finish(s, "fmi2Get" #T, s->api->Get##T(s->inner, vr, nvr, value));       \
    }

#define SETTER(T, TYPE)                                                                        \
    fmi2Status fmi2Set##T(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,          \
                          const fmi2##T value[]) {                                             \
        SELF;                                                                                  \
        if (!check_set(s, "fmi2Set" #T, TYPE, vr, nvr, value)) return fmi2Error;               \
        if (nvr == 0) return fmi2OK;                                                           \
        return shim_finish(s, "fmi2Set" #T, s->api->Set##T(s->inner, vr, nvr, value));        \
    }

GETTER(Real, SHIM_REAL)
GETTER(Integer, SHIM_INTEGER)
GETTER(Boolean, SHIM_BOOLEAN)
GETTER(String, SHIM_STRING)
SETTER(Real, SHIM_REAL)
SETTER(Integer, SHIM_INTEGER)
SETTER(Boolean, SHIM_BOOLEAN)
SETTER(String, SHIM_STRING)

/* ------------------------------------------------------------------ status, derivatives */

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Status *value) {
    SELF;
    (void)kind;
    (void)value;
    return REFUSE(s, "fmi2GetStatus: no asynchronous step is pending (doStep never answers fmi2Pending)");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Real *value) {
    SELF;
    if (!shim_allowed(s, CALL_GET_REAL_STATUS, "fmi2GetRealStatus"))
        return fmi2Error;
    if (kind != fmi2LastSuccessfulTime || !value)
        return REFUSE(s, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is a Real status");
    *value = s->t_next;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Integer *value) {
    SELF;
    (void)kind;
    (void)value;
    return REFUSE(s, "fmi2GetIntegerStatus: FMI 2.0 defines no Integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Boolean *value) {
    SELF;
    if (!shim_allowed(s, CALL_GET_BOOLEAN_STATUS, "fmi2GetBooleanStatus"))
        return fmi2Error;
    if (kind != fmi2Terminated || !value)
        return REFUSE(s, "fmi2GetBooleanStatus: only fmi2Terminated is a Boolean status");
    *value = s->phase == PH_STEP_FAILED ? fmi2True : fmi2False;   /* a discarded step ends the run */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind kind, fmi2String *value) {
    SELF;
    (void)kind;
    (void)value;
    return REFUSE(s, "fmi2GetStringStatus: no asynchronous step is pending");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    SELF;
    (void)vUnknown; (void)nUnknown; (void)vKnown; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return REFUSE(s, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative is false)");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    SELF;
    (void)vr; (void)nvr; (void)order; (void)value;
    return REFUSE(s, "fmi2SetRealInputDerivatives: not provided (canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    SELF;
    (void)vr; (void)nvr; (void)order; (void)value;
    return REFUSE(s, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder is 0)");
}
