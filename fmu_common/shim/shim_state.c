/* FMU state: pythonfmu's state (the Python layer's full state) wrapped with the shim's own
 * (phase, start time, expected next communication point), so that fmi2SetFMUstate also restores
 * where the state machine and the time check stand.
 *
 * Pointers: every state this shim hands out is kept in its instance's list of live states, and
 * every fmi2FMUstate a host passes is looked up there *before* it is dereferenced. A pointer that
 * is not a live state of that instance (freed, of another instance, garbage) answers fmi2Error
 * with a reason instead of crashing; so does fmi2FreeFMUstate given the state itself instead of
 * its address (a bug of fmusim v0.0.39). fmi2FreeInstance frees the states still alive.
 *
 * Serialised form, version 2 (little endian, independent of the host's byte order):
 *   offset 0       "SCVSTATE"                 magic
 *          8       uint32 version (= 2)
 *          12      uint32 n_guid, then guid[n_guid] (the FMU's GUID)
 *          16+g    uint32 phase, double t_start, double t_next
 *          36+g    uint64 n_inner, then inner[n_inner] (pythonfmu's serialisation)
 *          44+g+n  uint32 CRC-32 (IEEE 802.3, as zlib.crc32) of every byte before it
 * fmi2DeSerializeFMUstate checks magic, version, GUID, lengths, checksum and phase before
 * anything reaches Python: corrupted, truncated, foreign or older bytes answer fmi2Error with
 * the reason and change nothing (neither the instance nor a state passed for reuse).
 * Refusing a state argument leaves the instance's phase as it was: no model data was touched.
 */
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "shim.h"

#define SELF shim_instance *s = (shim_instance *)c; if (!s) return fmi2Error

#define FORMAT_VERSION 2u
static const char MAGIC[8] = {'S', 'C', 'V', 'S', 'T', 'A', 'T', 'E'};
static const char MAGIC_V1[8] = {'S', 'C', 'V', 'S', 'H', 'I', 'M', '1'};

struct shim_state {
    struct shim_state *next;     /* the instance's list of live states */
    shim_phase phase;
    double t_start, t_next;
    fmi2FMUstate inner;
};

/* Log an error about a state argument; the instance stays where it was. */
__attribute__((format(printf, 2, 3)))
static fmi2Status reject(shim_instance *s, const char *fmt, ...) {
    char text[1024];
    va_list args;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    shim_log(s, fmi2Error, "%s", text);
    return fmi2Error;
}

/* The live state of ``s`` that ``p`` points to, or NULL; ``p`` itself is never dereferenced. */
static shim_state *live(const shim_instance *s, const void *p) {
    for (shim_state *w = s->states; w && p; w = w->next)
        if ((const void *)w == p) return w;
    return NULL;
}

static shim_state *new_state(shim_instance *s) {
    shim_state *w = calloc(1, sizeof *w);
    if (w) {
        w->next = s->states;
        s->states = w;
    }
    return w;
}

static void drop_state(shim_instance *s, shim_state *w) {
    for (shim_state **p = &s->states; *p; p = &(*p)->next) {
        if (*p == w) {
            *p = w->next;
            break;
        }
    }
    /* The inner state is a Python object; releasing it needs no live Python instance. */
    if (w->inner && !shim_exiting()) s->api->FreeFMUstate(s->inner, &w->inner);
    free(w);
}

void shim_free_states(shim_instance *s) {
    while (s->states) drop_state(s, s->states);
}

static const char NOT_LIVE[] = "is not a live FMU state of this instance (already freed, made by "
                               "another instance, or not an FMU state)";

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    SELF;
    const char *fn = "fmi2GetFMUstate";
    if (!shim_allowed(s, CALL_GET_FMU_STATE, fn)) return fmi2Error;
    if (!state) return reject(s, "%s: FMUstate pointer is NULL", fn);
    if (live(s, state)) return reject(s, "%s: got an FMUstate where its address (&FMUstate) is "
                                      "expected", fn);
    shim_state *w = NULL;
    if (*state && !(w = live(s, *state))) return reject(s, "%s: *FMUstate %s", fn, NOT_LIVE);
    fmi2FMUstate fresh = NULL;
    fmi2Status status = shim_finish(s, fn, s->api->GetFMUstate(s->inner, &fresh));
    if (status >= fmi2Error) {
        if (fresh && !s->inner_dead) s->api->FreeFMUstate(s->inner, &fresh);
        return status;
    }
    if (!w && !(w = new_state(s))) {
        s->api->FreeFMUstate(s->inner, &fresh);
        return reject(s, "%s: out of memory", fn);
    }
    if (w->inner) s->api->FreeFMUstate(s->inner, &w->inner);
    w->inner = fresh;
    w->phase = s->phase;
    w->t_start = s->t_start;
    w->t_next = s->t_next;
    *state = w;
    return status;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    SELF;
    const char *fn = "fmi2SetFMUstate";
    if (shim_exiting()) return fmi2Error;
    if (!(shim_calls[CALL_SET_FMU_STATE].phases & s->phase))   /* every phase: recovery path */
        return reject(s, "%s: illegal call in state '%s'", fn, shim_phase_name(s->phase));
    shim_state *w = live(s, state);
    if (!w || !w->inner) return reject(s, "%s: FMUstate %s", fn, NOT_LIVE);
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
    const char *fn = "fmi2FreeFMUstate";
    if (!(shim_calls[CALL_FREE_FMU_STATE].phases & s->phase))
        return reject(s, "%s: illegal call in state '%s'", fn, shim_phase_name(s->phase));
    if (!state) return fmi2OK;
    if (live(s, state))
        return reject(s, "%s: got an FMUstate where its address (&FMUstate) is expected; the "
                      "state was not freed", fn);
    if (!*state) return fmi2OK;
    shim_state *w = live(s, *state);
    if (!w) return reject(s, "%s: *FMUstate %s", fn, NOT_LIVE);
    drop_state(s, w);
    *state = NULL;
    return fmi2OK;
}

/* ------------------------------------------------------------------ serialisation */

static size_t header_size(void) { return 44 + strlen(shim_model_table.guid); }

static uint32_t crc32_ieee(const unsigned char *p, size_t n) {
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; i++) {
        crc ^= p[i];
        for (int k = 0; k < 8; k++) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

static unsigned char *put_u32(unsigned char *p, uint32_t v) {
    for (int i = 0; i < 4; i++) p[i] = (unsigned char)(v >> (8 * i));
    return p + 4;
}

static unsigned char *put_u64(unsigned char *p, uint64_t v) {
    for (int i = 0; i < 8; i++) p[i] = (unsigned char)(v >> (8 * i));
    return p + 8;
}

static unsigned char *put_f64(unsigned char *p, double x) {
    uint64_t v;
    memcpy(&v, &x, 8);
    return put_u64(p, v);
}

static uint32_t get_u32(const unsigned char *p) {
    uint32_t v = 0;
    for (int i = 3; i >= 0; i--) v = (v << 8) | p[i];
    return v;
}

static uint64_t get_u64(const unsigned char *p) {
    uint64_t v = 0;
    for (int i = 7; i >= 0; i--) v = (v << 8) | p[i];
    return v;
}

static double get_f64(const unsigned char *p) {
    uint64_t v = get_u64(p);
    double x;
    memcpy(&x, &v, 8);
    return x;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    SELF;
    const char *fn = "fmi2SerializedFMUstateSize";
    if (!shim_allowed(s, CALL_SERIALIZED_SIZE, fn)) return fmi2Error;
    shim_state *w = live(s, state);
    if (!w || !w->inner) return reject(s, "%s: FMUstate %s", fn, NOT_LIVE);
    if (!size) return reject(s, "%s: size pointer is NULL", fn);
    size_t inner = 0;
    fmi2Status status = shim_finish(s, fn, s->api->SerializedFMUstateSize(s->inner, w->inner, &inner));
    if (status < fmi2Error) *size = header_size() + inner + 4;
    return status;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    SELF;
    const char *fn = "fmi2SerializeFMUstate";
    if (!shim_allowed(s, CALL_SERIALIZE, fn)) return fmi2Error;
    shim_state *w = live(s, state);
    if (!w || !w->inner) return reject(s, "%s: FMUstate %s", fn, NOT_LIVE);
    if (!bytes) return reject(s, "%s: bytes is NULL", fn);
    size_t inner = 0, head = header_size();
    fmi2Status status = shim_finish(s, fn, s->api->SerializedFMUstateSize(s->inner, w->inner, &inner));
    if (status >= fmi2Error) return status;
    if (size != head + inner + 4)
        return reject(s, "%s: size %zu differs from fmi2SerializedFMUstateSize %zu", fn, size,
                      head + inner + 4);
    size_t n_guid = strlen(shim_model_table.guid);
    unsigned char *p = (unsigned char *)bytes;
    memcpy(p, MAGIC, sizeof MAGIC);
    p = put_u32(p + 8, FORMAT_VERSION);
    p = put_u32(p, (uint32_t)n_guid);
    memcpy(p, shim_model_table.guid, n_guid);
    p = put_u32(p + n_guid, (uint32_t)w->phase);
    p = put_f64(p, w->t_start);
    p = put_f64(p, w->t_next);
    p = put_u64(p, (uint64_t)inner);
    status = shim_finish(s, fn, s->api->SerializeFMUstate(s->inner, w->inner, (fmi2Byte *)p, inner));
    if (status < fmi2Error)
        put_u32(p + inner, crc32_ieee((const unsigned char *)bytes, head + inner));
    return status;
}

static int valid_phase(uint32_t phase) {
    return phase == PH_INSTANTIATED || phase == PH_INIT || phase == PH_STEP_COMPLETE
        || phase == PH_STEP_FAILED || phase == PH_TERMINATED || phase == PH_ERROR;
}

/* NULL when ``b[0, size)`` is an intact serialised state of this FMU, else the reason. */
static const char *check_bytes(const unsigned char *b, size_t size, char *why, size_t n) {
    size_t n_guid = strlen(shim_model_table.guid), head = header_size();
    if (size < 16 || memcmp(b, MAGIC, sizeof MAGIC) != 0) {
        if (size >= 8 && memcmp(b, MAGIC_V1, sizeof MAGIC_V1) == 0)
            return "a serialised state of an older format (SCVSHIM1, no checksum); this FMU "
                   "reads version 2 only";
        return "not a serialised FMU state of this FMU (format)";
    }
    uint32_t version = get_u32(b + 8), guid_len = get_u32(b + 12);
    if (version != FORMAT_VERSION) {
        snprintf(why, n, "serialised state of format version %u; this FMU reads version %u",
                 version, FORMAT_VERSION);
        return why;
    }
    int other_fmu = guid_len != n_guid;
    if (!other_fmu && size < head + 4) {
        snprintf(why, n, "truncated serialised state (%zu bytes, the header alone needs %zu)",
                 size, head + 4);
        return why;
    }
    if (other_fmu || memcmp(b + 16, shim_model_table.guid, n_guid) != 0) {
        snprintf(why, n, "a serialised state of another FMU (its GUID is not this FMU's %s)",
                 shim_model_table.guid);
        return why;
    }
    uint64_t n_inner = get_u64(b + 36 + n_guid);
    if (n_inner != size - head - 4) {
        snprintf(why, n, "serialised state truncated or extended: %zu bytes, its header says %llu",
                 size, (unsigned long long)(head + 4 + n_inner));
        return why;
    }
    uint32_t stored = get_u32(b + size - 4), computed = crc32_ieee(b, size - 4);
    if (stored != computed) {
        snprintf(why, n, "corrupt serialised state: CRC-32 %08x, the bytes give %08x", stored,
                 computed);
        return why;
    }
    if (!valid_phase(get_u32(b + 16 + n_guid))) return "corrupt serialised state (phase)";
    return NULL;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state) {
    SELF;
    const char *fn = "fmi2DeSerializeFMUstate";
    char buf[512];
    if (!shim_allowed(s, CALL_DESERIALIZE, fn)) return fmi2Error;
    if (!bytes || !state) return reject(s, "%s: bytes or FMUstate pointer is NULL", fn);
    const unsigned char *b = (const unsigned char *)bytes;
    const char *why = check_bytes(b, size, buf, sizeof buf);
    if (why) return reject(s, "%s: %s; nothing was changed", fn, why);
    if (live(s, state)) return reject(s, "%s: got an FMUstate where its address (&FMUstate) is "
                                      "expected", fn);
    shim_state *w = NULL;
    if (*state && !(w = live(s, *state))) return reject(s, "%s: *FMUstate %s", fn, NOT_LIVE);
    size_t n_guid = strlen(shim_model_table.guid), head = header_size();
    fmi2FMUstate fresh = NULL;
    fmi2Status status = shim_finish(s, fn, s->api->DeSerializeFMUstate(
        s->inner, (const fmi2Byte *)(b + head), size - head - 4, &fresh));
    if (status >= fmi2Error) {
        if (fresh && !s->inner_dead) s->api->FreeFMUstate(s->inner, &fresh);
        return status;
    }
    if (!w && !(w = new_state(s))) {
        s->api->FreeFMUstate(s->inner, &fresh);
        return reject(s, "%s: out of memory", fn);
    }
    if (w->inner) s->api->FreeFMUstate(s->inner, &w->inner);
    w->inner = fresh;
    w->phase = (shim_phase)get_u32(b + 16 + n_guid);
    w->t_start = get_f64(b + 20 + n_guid);
    w->t_next = get_f64(b + 28 + n_guid);
    *state = w;
    return status;
}
