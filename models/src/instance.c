/* The plants' FMU instance, see instance.h: the life cycle, variables, step and states over model.h. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance.h"
#include "model_variables.h" /* generated from the model description at build time */
#include "plant_instance.h"

#define SERIAL_MAGIC "COSIMFMU"
#define SERIAL_FORMAT 1u

typedef struct {
    char magic[8];
    uint32_t format;
    uint32_t snapshot_size;
    uint64_t token_hash;
} SerialHeader;

#define LOG(inst, ...) instance_base_log(&(inst)->base, __VA_ARGS__)

static uint64_t token_hash(void) {
    uint64_t h = 1469598103934665603ull; /* FNV-1a */
    for (const char *c = MODEL_TOKEN; *c; c++) h = (h ^ (unsigned char)*c) * 1099511628211ull;
    return h;
}

static const ModelVariable *find_variable(unsigned int vr) {
    for (size_t i = 0; i < MODEL_VARIABLE_COUNT; i++)
        if (MODEL_VARIABLES[i].vr == vr) return &MODEL_VARIABLES[i];
    return NULL;
}

static void write_field(ModelData *data, const ModelVariable *v, double value) {
    char *field = (char *)data + v->offset;
    if (v->type == TYPE_REAL) *(double *)field = value;
    else *(int *)field = (int)value;
}

static double read_field(const ModelData *data, const ModelVariable *v) {
    const char *field = (const char *)data + v->offset;
    return v->type == TYPE_REAL ? *(const double *)field : (double)*(const int *)field;
}

static void set_defaults(Instance *inst) {
    memset(&inst->now, 0, sizeof inst->now);
    for (size_t i = 0; i < MODEL_VARIABLE_COUNT; i++) {
        const ModelVariable *v = &MODEL_VARIABLES[i];
        if (v->causality != CAUSALITY_INDEPENDENT) write_field(&inst->now.data, v, v->start);
    }
    inst->now.mode = MODE_INSTANTIATED;
    inst->now.time = 0.0;
    model_initialize(&inst->now.data);
}

Instance *instance_new(const char *function, const char *name, const char *token, LogSink sink, void *environment,
                       int logging_on) {
    Instance *inst = instance_base_new(sizeof *inst, function, name, token, MODEL_TOKEN, sink, environment, logging_on);
    if (inst) set_defaults(inst);
    return inst;
}

void instance_free(Instance *inst) { instance_base_free(inst); }

Status instance_reset(Instance *inst) {
    set_defaults(inst);
    return STATUS_OK;
}

static Status wrong_mode(Instance *inst, const char *function, const char *expected) {
    return instance_base_wrong_mode(&inst->base, function, inst->now.mode, expected);
}

Status instance_setup_experiment(Instance *inst, const char *function, double start_time) {
    if (inst->now.mode != MODE_INSTANTIATED) {
        LOG(inst, STATUS_ERROR, "%s: not allowed after fmi2EnterInitializationMode", function);
        return STATUS_ERROR;
    }
    if (!isfinite(start_time)) {
        LOG(inst, STATUS_ERROR, "%s: startTime = %g is not a finite number", function, start_time);
        return STATUS_ERROR;
    }
    inst->now.time = start_time;
    return STATUS_OK;
}

double instance_time(const Instance *inst) { return inst->now.time; }

Status instance_enter_initialization(Instance *inst, const char *function, double start_time) {
    if (inst->now.mode != MODE_INSTANTIATED) return wrong_mode(inst, function, "instantiated");
    if (!isfinite(start_time)) {
        LOG(inst, STATUS_ERROR, "%s: startTime = %.10g is not a finite number", function, start_time);
        return STATUS_ERROR;
    }
    inst->now.time = start_time;
    inst->now.mode = MODE_INITIALIZATION;
    return STATUS_OK;
}

Status instance_exit_initialization(Instance *inst, const char *function) {
    if (inst->now.mode != MODE_INITIALIZATION) return wrong_mode(inst, function, "initialization");
    char message[MODEL_MESSAGE_SIZE] = "";
    if (model_check(&inst->now.data, message)) {
        LOG(inst, STATUS_ERROR, "%s: %s", function, message);
        return STATUS_ERROR;
    }
    model_initialize(&inst->now.data);
    inst->now.mode = MODE_STEP;
    LOG(inst, STATUS_OK, "%s: initialised at t = %.17g", function, inst->now.time);
    return STATUS_OK;
}

Status instance_terminate(Instance *inst, const char *function) {
    return instance_base_terminate(&inst->base, function, &inst->now.mode);
}

static const ModelVariable *lookup(Instance *inst, const char *function, unsigned int vr, VariableType type) {
    const ModelVariable *v = find_variable(vr);
    const Status found = instance_base_check_variable(&inst->base, function, vr, v ? v->name : NULL,
                                                      v ? v->type : type, type);
    return found == STATUS_OK ? v : NULL;
}

static Status null_arrays(Instance *inst, const char *function) {
    LOG(inst, STATUS_ERROR, "%s with NULL arrays: not supported by this co-simulation FMU", function);
    return STATUS_ERROR;
}

static Status set_one(Instance *inst, const char *function, unsigned int vr, VariableType type, double value) {
    const ModelVariable *v = lookup(inst, function, vr, type);
    if (!v) return STATUS_ERROR;
    const Mode mode = inst->now.mode;
    if (v->causality != CAUSALITY_PARAMETER && v->causality != CAUSALITY_INPUT) {
        LOG(inst, STATUS_ERROR, "%s: cannot set '%s' to %.10g: it is not a parameter or an input", function,
            v->name, value);
        return STATUS_ERROR;
    }
    if (mode == MODE_TERMINATED) {
        LOG(inst, STATUS_ERROR, "%s: cannot set '%s' to %.10g after terminate", function, v->name, value);
        return STATUS_ERROR;
    }
    if (v->variability == VARIABILITY_FIXED && mode != MODE_INSTANTIATED && mode != MODE_INITIALIZATION) {
        LOG(inst, STATUS_ERROR,
            "%s: cannot set fixed parameter '%s' to %.10g after initialisation (it stays %.10g)", function,
            v->name, value, read_field(&inst->now.data, v));
        return STATUS_ERROR;
    }
    if (!isfinite(value)) {
        LOG(inst, STATUS_ERROR, "%s: %s = %g is not a finite number", function, v->name, value);
        return STATUS_ERROR;
    }
    if (value < v->min || value > v->max) {
        LOG(inst, STATUS_ERROR, "%s: %s = %.10g is out of range [%.10g, %.10g]", function, v->name, value,
            v->min, v->max);
        return STATUS_ERROR;
    }
    write_field(&inst->now.data, v, value);
    return STATUS_OK;
}

static void prepare_get(Instance *inst) {
    if (inst->now.mode == MODE_INSTANTIATED || inst->now.mode == MODE_INITIALIZATION)
        model_initialize(&inst->now.data); /* the state follows the parameters until initialisation ends */
    model_update_outputs(&inst->now.data);
}

static Status get_one(Instance *inst, const char *function, unsigned int vr, VariableType type, double *value) {
    const ModelVariable *v = lookup(inst, function, vr, type);
    if (!v) return STATUS_ERROR;
    *value = v->causality == CAUSALITY_INDEPENDENT ? inst->now.time : read_field(&inst->now.data, v);
    return STATUS_OK;
}

static Status check_count(Instance *inst, const char *function, size_t n_refs, size_t n_values) {
    if (n_refs == n_values) return STATUS_OK;
    LOG(inst, STATUS_ERROR, "%s: nValues = %zu but nValueReferences = %zu (all variables are scalars)",
        function, n_values, n_refs);
    return STATUS_ERROR;
}

/* The checks that open a get or a set of a type the plant has variables of: the count, the arrays. */
static Status check_call(Instance *inst, const char *function, const unsigned int vr[], size_t nvr,
                         const void *values, size_t n_values) {
    const Status counted = check_count(inst, function, nvr, n_values);
    if (counted != STATUS_OK) return counted;
    return nvr && (!vr || !values) ? null_arrays(inst, function) : STATUS_OK;
}

Status instance_set_values(Instance *inst, const char *function, VariableType type, const unsigned int vr[],
                           size_t nvr, const void *values, size_t n_values, LoadValue load) {
    if (type == TYPE_INT32) return instance_base_no_such_type(&inst->base, function, nvr); /* none in a plant */
    Status status = check_call(inst, function, vr, nvr, values, n_values);
    for (size_t i = 0; i < nvr && status == STATUS_OK; i++)
        status = set_one(inst, function, vr[i], type, load(values, i));
    return status;
}

Status instance_get_values(Instance *inst, const char *function, VariableType type, const unsigned int vr[],
                           size_t nvr, void *values, size_t n_values, StoreValue store) {
    if (type == TYPE_INT32) return instance_base_no_such_type(&inst->base, function, nvr);
    Status status = check_call(inst, function, vr, nvr, values, n_values);
    if (status == STATUS_OK) prepare_get(inst);
    for (size_t i = 0; i < nvr && status == STATUS_OK; i++) {
        double v = 0.0;
        status = get_one(inst, function, vr[i], type, &v);
        if (status == STATUS_OK) store(values, i, v);
    }
    return status;
}

/* Advance the plant by h with the inputs held: n equal internal steps of at most internal_step that end
 * exactly at h. Return 0 on success, else non-zero with a message (the state is then unusable). */
static int advance(ModelData *m, double h, char message[MODEL_MESSAGE_SIZE]) {
    double n = ceil(h / m->internal_step * (1.0 - 1e-12));
    if (n < 1.0) n = 1.0;
    if (n > 1e9) {
        snprintf(message, MODEL_MESSAGE_SIZE,
                 "communicationStepSize = %.17g needs %.3g internal steps of internal_step = %.17g (limit 1e9)",
                 h, n, m->internal_step);
        return 1;
    }
    ModelStep sub;
    model_prepare_step(m, h / n, &sub);
    for (long i = 0; i < (long)n; i++) model_advance(m, &sub);
    return model_check_state(m, message);
}

Status instance_do_step(Instance *inst, const char *function, double current_time, double step) {
    if (inst->now.mode != MODE_STEP) return wrong_mode(inst, function, "step");
    if (!isfinite(step) || step <= 0.0) {
        LOG(inst, STATUS_ERROR, "%s: communicationStepSize = %.17g must be a finite number > 0", function,
            step);
        return STATUS_ERROR;
    }
    /* the master's time may carry rounding of its own: accept 1e-9 relative */
    const double now = inst->now.time;
    if (!(fabs(current_time - now) <= 1e-9 * fmax(1.0, fabs(now)))) {
        LOG(inst, STATUS_ERROR, "%s: currentCommunicationPoint = %.17g is not the current time %.17g",
            function, current_time, now);
        return STATUS_ERROR;
    }
    const ModelData before = inst->now.data;
    char message[MODEL_MESSAGE_SIZE] = "";
    if (advance(&inst->now.data, step, message)) {
        inst->now.data = before;
        LOG(inst, STATUS_DISCARD, "%s: step from t = %.17g discarded: %s", function, now, message);
        return STATUS_DISCARD;
    }
    inst->now.time = current_time + step;
    return STATUS_OK;
}

Status instance_get_state(Instance *inst, const char *function, void **state) {
    if (!state) {
        LOG(inst, STATUS_ERROR, "%s: FMUState pointer is NULL", function);
        return STATUS_ERROR;
    }
    if (!*state) *state = calloc(1, sizeof(Snapshot));
    if (!*state) {
        LOG(inst, STATUS_ERROR, "%s: out of memory", function);
        return STATUS_ERROR;
    }
    memcpy(*state, &inst->now, sizeof(Snapshot));
    return STATUS_OK;
}

Status instance_set_state(Instance *inst, const char *function, const void *state) {
    if (!state) {
        LOG(inst, STATUS_ERROR, "%s: FMUState is NULL", function);
        return STATUS_ERROR;
    }
    memcpy(&inst->now, state, sizeof(Snapshot));
    return STATUS_OK;
}

Status instance_free_state(Instance *inst, const char *function, void **state) {
    (void)inst;
    (void)function;
    if (state) {
        free(*state);
        *state = NULL;
    }
    return STATUS_OK;
}

static size_t serial_size(void) { return sizeof(SerialHeader) + sizeof(Snapshot); }

Status instance_serialized_size(Instance *inst, const char *function, size_t *size) {
    (void)inst;
    (void)function;
    if (!size) return STATUS_ERROR;
    *size = serial_size();
    return STATUS_OK;
}

Status instance_serialize(Instance *inst, const char *function, const void *state, unsigned char *bytes, size_t size) {
    if (!state || !bytes || size < serial_size()) {
        LOG(inst, STATUS_ERROR, "%s: need a state and a buffer of %zu bytes (got %zu)", function,
            serial_size(), size);
        return STATUS_ERROR;
    }
    SerialHeader header;
    memset(&header, 0, sizeof header);
    memcpy(header.magic, SERIAL_MAGIC, sizeof header.magic);
    header.format = SERIAL_FORMAT;
    header.snapshot_size = (uint32_t)sizeof(Snapshot);
    header.token_hash = token_hash();
    memcpy(bytes, &header, sizeof header);
    memcpy(bytes + sizeof header, state, sizeof(Snapshot));
    return STATUS_OK;
}

Status instance_deserialize(Instance *inst, const char *function, const unsigned char *bytes, size_t size,
                            void **state) {
    SerialHeader header;
    if (!bytes || !state || size != serial_size()) {
        LOG(inst, STATUS_ERROR, "%s: serialised state has %zu bytes, expected %zu", function, size,
            serial_size());
        return STATUS_ERROR;
    }
    memcpy(&header, bytes, sizeof header);
    if (memcmp(header.magic, SERIAL_MAGIC, sizeof header.magic) != 0 || header.format != SERIAL_FORMAT ||
        header.snapshot_size != sizeof(Snapshot) || header.token_hash != token_hash()) {
        LOG(inst, STATUS_ERROR, "%s: serialised state is not a format-%u state of FMU '%s'", function,
            SERIAL_FORMAT, MODEL_TOKEN);
        return STATUS_ERROR;
    }
    Snapshot snapshot;
    memcpy(&snapshot, bytes + sizeof header, sizeof snapshot);
    if ((unsigned)snapshot.mode > MODE_TERMINATED || !isfinite(snapshot.time)) {
        LOG(inst, STATUS_ERROR, "%s: serialised state is corrupt (mode %d, time %g)", function,
            (int)snapshot.mode, snapshot.time);
        return STATUS_ERROR;
    }
    if (!*state) *state = calloc(1, sizeof(Snapshot));
    if (!*state) {
        LOG(inst, STATUS_ERROR, "%s: out of memory", function);
        return STATUS_ERROR;
    }
    memcpy(*state, &snapshot, sizeof snapshot);
    return STATUS_OK;
}
