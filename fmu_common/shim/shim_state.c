/* FMU state: pythonfmu's state (the Python layer's full state) wrapped with the shim's own
 * (phase, start time, expected next communication point), so that fmi2SetFMUstate also restores
 * where the state machine and the time check stand.
 *
 * Serialised form (native byte order, x86-64 little endian):
 *   "SCVSHIM1"  uint32 phase  double t_start  double t_next  uint32 n_guid  guid[n_guid]
 *   uint64 n_inner  inner[n_inner]   (inner = pythonfmu's serialisation of the Python state)
 * A byte string of another FMU (other GUID) or another format is refused with fmi2Error.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "shim.h"

#define SELF shim_instance *s = (shim_instance *)c; if (!s) return fmi2Error
#define REFUSE shim_refuse

static const char MAGIC[8] = {'S', 'C', 'V', 'S', 'H', 'I', 'M', '1'};

typedef struct {
    char magic[8];
    const char *guid;
    shim_phase phase;
    double t_start, t_next;
    fmi2FMUstate inner;
} shim_state;

static shim_state *as_state(fmi2FMUstate state) {
    shim_state *w = (shim_state *)state;
    if (!w || memcmp(w->magic, MAGIC, sizeof MAGIC) != 0) return NULL;
    if (strcmp(w->guid, shim_model_table.guid) != 0) return NULL;
    return w;
}

static size_t header_size(void) {
    return sizeof MAGIC + 4 + 8 + 8 + 4 + strlen(shim_model_table.guid) + 8;
}

static shim_state *new_state(void) {
    shim_state *w = calloc(1, sizeof *w);
    if (w) {
        memcpy(w->magic, MAGIC, sizeof MAGIC);
        w->guid = shim_model_table.guid;
    }
    return w;
}

static void record(shim_state *w, const shim_instance *s) {
    w->phase = s->phase;
    w->t_start = s->t_start;
    w->t_next = s->t_next;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    SELF;
    const char *fn = "fmi2GetFMUstate";
    if (!shim_allowed(s, PH_ANY, fn)) return fmi2Error;
    if (!state) return REFUSE(s, "%s: FMUstate pointer is NULL", fn);
    shim_state *w = *state ? as_state(*state) : NULL;
    if (*state && !w) return REFUSE(s, "%s: *FMUstate is not a state of this FMU", fn);
    fmi2FMUstate fresh = NULL;
    fmi2Status status = shim_finish(s, fn, s->api->GetFMUstate(s->inner, &fresh));
    if (status >= fmi2Error) {
        if (fresh && !s->inner_dead) s->api->FreeFMUstate(s->inner, &fresh);
        return status;
    }
    if (!w && !(w = new_state())) {
        s->api->FreeFMUstate(s->inner, &fresh);
        return REFUSE(s, "%s: out of memory", fn);
    }
    if (w->inner) s->api->FreeFMUstate(s->inner, &w->inner);
    w->inner = fresh;
    record(w, s);
    *state = w;
    return status;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    SELF;
    const char *fn = "fmi2SetFMUstate";
    shim_state *w = as_state(state);
    if (shim_exiting()) return fmi2Error;
    if (!w || !w->inner) return REFUSE(s, "%s: not a state of this FMU", fn);
    if (!shim_revive(s, fn)) {
        s->phase = PH_ERROR;
        return fmi2Error;
    }
    s->logged = fmi2OK;
    fmi2Status status = shim_finish(s, fn, s->api->SetFMUstate(s->inner, w->inner));
    if (status < fmi2Error) {
        s->phase = w->phase;
        s->t_start = w->t_start;
        s->t_next = w->t_next;
    }
    return status;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    SELF;
    if (!state || !*state) return fmi2OK;
    shim_state *w = as_state(*state);
    if (!w) return REFUSE(s, "fmi2FreeFMUstate: not a state of this FMU");
    /* The inner state is a Python object; releasing it needs no live Python instance. */
    if (w->inner && !shim_exiting()) s->api->FreeFMUstate(s->inner, &w->inner);
    memset(w->magic, 0, sizeof w->magic);
    free(w);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    SELF;
    const char *fn = "fmi2SerializedFMUstateSize";
    shim_state *w = as_state(state);
    if (!shim_allowed(s, PH_ANY, fn)) return fmi2Error;
    if (!w || !w->inner || !size) return REFUSE(s, "%s: not a state of this FMU", fn);
    size_t inner = 0;
    fmi2Status status = shim_finish(s, fn, s->api->SerializedFMUstateSize(s->inner, w->inner, &inner));
    if (status < fmi2Error) *size = header_size() + inner;
    return status;
}

static char *put(char *p, const void *data, size_t n) {
    memcpy(p, data, n);
    return p + n;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    SELF;
    const char *fn = "fmi2SerializeFMUstate";
    shim_state *w = as_state(state);
    size_t inner = 0;
    if (!shim_allowed(s, PH_ANY, fn)) return fmi2Error;
    if (!w || !w->inner || !bytes) return REFUSE(s, "%s: not a state of this FMU", fn);
    fmi2Status status = shim_finish(s, fn, s->api->SerializedFMUstateSize(s->inner, w->inner, &inner));
    if (status >= fmi2Error) return status;
    if (size != header_size() + inner)
        return REFUSE(s, "%s: size %zu differs from fmi2SerializedFMUstateSize %zu", fn, size,
                      header_size() + inner);
    uint32_t phase = (uint32_t)w->phase, n_guid = (uint32_t)strlen(w->guid);
    uint64_t n_inner = inner;
    char *p = bytes;
    p = put(p, MAGIC, sizeof MAGIC);
    p = put(p, &phase, 4);
    p = put(p, &w->t_start, 8);
    p = put(p, &w->t_next, 8);
    p = put(p, &n_guid, 4);
    p = put(p, w->guid, n_guid);
    p = put(p, &n_inner, 8);
    return shim_finish(s, fn, s->api->SerializeFMUstate(s->inner, w->inner, p, inner));
}

static int valid_phase(uint32_t phase) {
    return phase == PH_INSTANTIATED || phase == PH_INIT || phase == PH_STEP_COMPLETE
        || phase == PH_STEP_FAILED || phase == PH_TERMINATED || phase == PH_ERROR;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state) {
    SELF;
    const char *fn = "fmi2DeSerializeFMUstate";
    uint32_t phase, n_guid;
    uint64_t n_inner;
    if (!shim_allowed(s, PH_ANY, fn)) return fmi2Error;
    if (!bytes || !state) return REFUSE(s, "%s: bytes or FMUstate pointer is NULL", fn);
    size_t guid_len = strlen(shim_model_table.guid), head = header_size();
    if (size < head || memcmp(bytes, MAGIC, sizeof MAGIC) != 0)
        return REFUSE(s, "%s: not a serialised FMU state of this FMU (format)", fn);
    memcpy(&phase, bytes + 8, 4);
    memcpy(&n_guid, bytes + 28, 4);
    if (n_guid != guid_len || memcmp(bytes + 32, shim_model_table.guid, guid_len) != 0)
        return REFUSE(s, "%s: a serialised state of another FMU (GUID differs)", fn);
    memcpy(&n_inner, bytes + 32 + guid_len, 8);
    if (!valid_phase(phase) || n_inner != size - head)
        return REFUSE(s, "%s: corrupt serialised FMU state (phase or length)", fn);
    int reuse = *state != NULL;
    shim_state *w = reuse ? as_state(*state) : new_state();
    if (!w) return REFUSE(s, "%s: *FMUstate is not a state of this FMU, or out of memory", fn);
    fmi2FMUstate fresh = NULL;
    fmi2Status status = shim_finish(s, fn, s->api->DeSerializeFMUstate(s->inner, bytes + head,
                                                                       (size_t)n_inner, &fresh));
    if (status >= fmi2Error) {
        if (fresh && !s->inner_dead) s->api->FreeFMUstate(s->inner, &fresh);
        if (!reuse) free(w);
        return status;
    }
    if (w->inner) s->api->FreeFMUstate(s->inner, &w->inner);
    w->inner = fresh;
    w->phase = (shim_phase)phase;
    memcpy(&w->t_start, bytes + 12, 8);
    memcpy(&w->t_next, bytes + 20, 8);
    *state = w;
    return status;
}
