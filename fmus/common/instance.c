/* Version-independent half of every FMU instance; see instance.h. */
#include "instance.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#ifndef INSTANTIATION_TOKEN
#error "INSTANTIATION_TOKEN must be defined by the build (a hash of the sources)"
#endif

const char *const LOG_CATEGORY_NAMES[N_LOG_CATEGORIES] = {"logEvents", "logStatusWarning", "logStatusError", "logAll"};

static const char *mode_name(Mode mode)
{
    switch (mode) {
    case MODE_INSTANTIATED: return "Instantiated";
    case MODE_INITIALIZATION: return "Initialization Mode";
    case MODE_EVENT: return "Event Mode";
    case MODE_CONTINUOUS_TIME: return "Continuous-Time Mode";
    case MODE_STEP: return "Step Mode";
    case MODE_TERMINATED: return "Terminated";
    }
    return "unknown mode";
}

static const char *category_name(LogCategory category)
{
    for (int i = 0; i < N_LOG_CATEGORIES; i++) {
        if (category == (LogCategory)(1u << i)) {
            return LOG_CATEGORY_NAMES[i];
        }
    }
    return "logAll";
}

static void load_start_values(ModelData *data)
{
    memset(data, 0, sizeof *data);
    for (size_t i = 0; i < N_VARIABLES; i++) {
        const VariableInfo *v = &MODEL_VARIABLES[i];
        if (v->type == TYPE_REAL) {
            data->real[v->slot] = v->start;
        } else {
            data->integer[v->slot] = (int32_t)v->start;
        }
    }
}

Instance *instance_new(const char *name, bool cosimulation, bool logging_on, void *environment,
                       void (*log_function)(void), MessageSink sink, Allocate allocate, Release release)
{
    Instance *instance = allocate(1, sizeof *instance);
    if (!instance) {
        return NULL;
    }
    const char *safe_name = name ? name : "";
    instance->name = allocate(strlen(safe_name) + 1, 1);
    if (!instance->name) {
        release(instance);
        return NULL;
    }
    strcpy(instance->name, safe_name);
    instance->environment = environment;
    instance->log_function = log_function;
    instance->sink = sink;
    instance->allocate = allocate;
    instance->release = release;
    instance->logging_on = logging_on;
    instance->enabled_categories = (1u << N_LOG_CATEGORIES) - 1;
    instance->cosimulation = cosimulation;
    instance_reset(instance);
    return instance;
}

void instance_free(Instance *instance)
{
    if (instance) {
        instance->release(instance->name);
        instance->release(instance);
    }
}

void instance_reset(Instance *instance)
{
    load_start_values(&instance->data);
    instance->mode = MODE_INSTANTIATED;
    instance->dirty = true;
    instance->stop_time_defined = false;
    instance->stop_time = 0.0;
}

void instance_log(Instance *instance, Status status, LogCategory category, const char *format, ...)
{
    if (!instance || !instance->log_function) {
        return;
    }
    /* Errors are always delivered: an error status alone would leave the user guessing.
     * Everything else is debug logging, governed by loggingOn and the enabled categories. */
    const bool is_error = status >= STATUS_ERROR;
    const bool enabled = instance->logging_on &&
                         (instance->enabled_categories & (category | LOG_ALL)) != 0;
    if (!is_error && !enabled) {
        return;
    }
    char message[1024];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    instance->sink(instance, status, category_name(category), message);
}

void fmu_log_error(Instance *instance, const char *format, ...)
{
    char message[1024];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR, "%s", message);
}

void fmu_log_event(Instance *instance, const char *format, ...)
{
    char message[1024];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    instance_log(instance, STATUS_OK, LOG_EVENTS, "%s", message);
}

Status instance_set_debug_logging(Instance *instance, bool logging_on, size_t n, const char *const categories[])
{
    instance->logging_on = logging_on;
    if (n == 0) {
        instance->enabled_categories = (1u << N_LOG_CATEGORIES) - 1;
        return STATUS_OK;
    }
    unsigned enabled = 0;
    for (size_t i = 0; i < n; i++) {
        int found = -1;
        for (int c = 0; c < N_LOG_CATEGORIES; c++) {
            if (categories[i] && strcmp(categories[i], LOG_CATEGORY_NAMES[c]) == 0) {
                found = c;
            }
        }
        if (found < 0) {
            instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                         "SetDebugLogging: unknown log category \"%s\"", categories[i] ? categories[i] : "(null)");
            return STATUS_ERROR;
        }
        enabled |= 1u << found;
    }
    instance->enabled_categories = enabled;
    return STATUS_OK;
}

void instance_escape_percent(const char *message, char *out, size_t size)
{
    size_t j = 0;
    for (size_t i = 0; message[i] && j + 2 < size; i++) {
        if (message[i] == '%') {
            out[j++] = '%';
        }
        out[j++] = message[i];
    }
    out[j] = '\0';
}

bool instance_check_mode(Instance *instance, const char *function, unsigned allowed)
{
    if (!instance) {
        return false;
    }
    if ((instance->mode & allowed) == 0) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR, "%s must not be called in %s",
                     function, mode_name(instance->mode));
        return false;
    }
    return true;
}

static const VariableInfo *find_variable(Instance *instance, const char *function, uint32_t vr, VariableType type)
{
    if (vr >= 1 && vr <= N_VARIABLES && MODEL_VARIABLES[vr - 1].type == type) {
        return &MODEL_VARIABLES[vr - 1];
    }
    instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR, "%s: no %s variable has value reference %u",
                 function, type == TYPE_REAL ? "Float64/Real" : "Int32/Integer", vr);
    return NULL;
}

static bool evaluate_if_dirty(Instance *instance)
{
    if (instance->dirty) {
        if (!model_evaluate(&instance->data, instance)) {
            return false;
        }
        instance->dirty = false;
    }
    return true;
}

static bool may_set(Instance *instance, const char *function, const VariableInfo *v)
{
    const bool before_init = (instance->mode & (MODE_INSTANTIATED | MODE_INITIALIZATION)) != 0;
    const bool running = (instance->mode & (MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP)) != 0;
    if ((before_init && v->settable_before_init) || (running && v->settable_after_init)) {
        return true;
    }
    instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR, "%s: variable %s (value reference %u) cannot be set in %s",
                 function, v->name, v->vr, mode_name(instance->mode));
    return false;
}

Status instance_get_real(Instance *instance, const uint32_t vr[], size_t n, double values[])
{
    for (size_t i = 0; i < n; i++) {
        if (instance->time_has_reference && vr[i] == 0) {
            values[i] = instance->data.time;
            continue;
        }
        const VariableInfo *v = find_variable(instance, "GetReal", vr[i], TYPE_REAL);
        if (!v) {
            return STATUS_ERROR;
        }
        if (v->computed && !evaluate_if_dirty(instance)) {
            return STATUS_ERROR;
        }
        values[i] = instance->data.real[v->slot];
    }
    return STATUS_OK;
}

Status instance_set_real(Instance *instance, const uint32_t vr[], size_t n, const double values[])
{
    for (size_t i = 0; i < n; i++) {
        const VariableInfo *v = find_variable(instance, "SetReal", vr[i], TYPE_REAL);
        if (!v || !may_set(instance, "SetReal", v)) {
            return STATUS_ERROR;
        }
        instance->data.real[v->slot] = values[i];
        instance->dirty = true;
    }
    return STATUS_OK;
}

Status instance_get_integer(Instance *instance, const uint32_t vr[], size_t n, int32_t values[])
{
    for (size_t i = 0; i < n; i++) {
        const VariableInfo *v = find_variable(instance, "GetInteger", vr[i], TYPE_INTEGER);
        if (!v) {
            return STATUS_ERROR;
        }
        values[i] = instance->data.integer[v->slot];
    }
    return STATUS_OK;
}

Status instance_set_integer(Instance *instance, const uint32_t vr[], size_t n, const int32_t values[])
{
    for (size_t i = 0; i < n; i++) {
        const VariableInfo *v = find_variable(instance, "SetInteger", vr[i], TYPE_INTEGER);
        if (!v || !may_set(instance, "SetInteger", v)) {
            return STATUS_ERROR;
        }
        instance->data.integer[v->slot] = values[i];
        instance->dirty = true;
    }
    return STATUS_OK;
}

Status instance_reject_references(Instance *instance, const char *function, const uint32_t vr[], size_t n)
{
    if (n == 0) {
        return STATUS_OK;
    }
    instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                 "%s: this FMU has no variables of that type (value reference %u)", function, vr[0]);
    return STATUS_ERROR;
}

Status instance_unsupported(Instance *instance, const char *function)
{
    instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                 "%s is not supported by this FMU (see the capability flags in modelDescription.xml)", function);
    return STATUS_ERROR;
}

Status instance_exit_initialization(Instance *instance)
{
    instance->dirty = true;
    if (!model_exit_initialization(&instance->data, instance)) {
        return STATUS_ERROR;
    }
    return evaluate_if_dirty(instance) ? STATUS_OK : STATUS_ERROR;
}

Status instance_event_update(Instance *instance, EventInfo *info)
{
    instance->dirty = true;
    return model_event_update(&instance->data, info, instance) ? STATUS_OK : STATUS_ERROR;
}

Status instance_set_time(Instance *instance, double time)
{
    instance->data.time = time;
    instance->dirty = true;
    return STATUS_OK;
}

void instance_set_stop_time(Instance *instance, bool defined, double stop_time)
{
    instance->stop_time_defined = defined;
    instance->stop_time = defined ? stop_time : 0.0;
}

static bool check_count(Instance *instance, const char *function, size_t n, size_t expected)
{
    if (n == expected) {
        return true;
    }
    instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR, "%s: expected %zu values, got %zu", function, expected, n);
    return false;
}

Status instance_get_states(Instance *instance, double x[], size_t n)
{
    if (!check_count(instance, "GetContinuousStates", n, N_STATES)) {
        return STATUS_ERROR;
    }
    for (size_t i = 0; i < N_STATES; i++) {
        x[i] = instance->data.real[MODEL_STATE_SLOTS[i]];
    }
    return STATUS_OK;
}

Status instance_set_states(Instance *instance, const double x[], size_t n)
{
    if (!check_count(instance, "SetContinuousStates", n, N_STATES)) {
        return STATUS_ERROR;
    }
    for (size_t i = 0; i < N_STATES; i++) {
        instance->data.real[MODEL_STATE_SLOTS[i]] = x[i];
    }
    instance->dirty = true;
    return STATUS_OK;
}

Status instance_get_derivatives(Instance *instance, double dx[], size_t n)
{
    if (!check_count(instance, "GetDerivatives", n, N_STATES) || !evaluate_if_dirty(instance)) {
        return STATUS_ERROR;
    }
    for (size_t i = 0; i < N_STATES; i++) {
        dx[i] = instance->data.real[MODEL_DERIVATIVE_SLOTS[i]];
    }
    return STATUS_OK;
}

Status instance_get_nominals(Instance *instance, double nominals[], size_t n)
{
    if (!check_count(instance, "GetNominalsOfContinuousStates", n, N_STATES)) {
        return STATUS_ERROR;
    }
    for (size_t i = 0; i < n; i++) {
        nominals[i] = 1.0;
    }
    return STATUS_OK;
}

Status instance_get_event_indicators(Instance *instance, double z[], size_t n)
{
    if (!check_count(instance, "GetEventIndicators", n, N_EVENT_INDICATORS) || !evaluate_if_dirty(instance)) {
        return STATUS_ERROR;
    }
    model_event_indicators(&instance->data, z);
    return STATUS_OK;
}

#ifdef CS_MAX_STEP_SLOT
/* Derivatives at (t, x) written to dx; the states in data are overwritten with x. */
static bool rhs(Instance *instance, double t, const double x[], double dx[])
{
    instance->data.time = t;
    for (size_t i = 0; i < N_STATES; i++) {
        instance->data.real[MODEL_STATE_SLOTS[i]] = x[i];
    }
    instance->dirty = true;
    if (!evaluate_if_dirty(instance)) {
        return false;
    }
    for (size_t i = 0; i < N_STATES; i++) {
        dx[i] = instance->data.real[MODEL_DERIVATIVE_SLOTS[i]];
    }
    return true;
}

/* Classical RK4 with equal sub-steps; inputs are held over the communication step. */
static bool integrate(Instance *instance, double t0, double step_size, long n_steps)
{
    const double h = step_size / (double)n_steps;
    double x[N_STATES], stage[N_STATES], k1[N_STATES], k2[N_STATES], k3[N_STATES], k4[N_STATES];
    for (size_t i = 0; i < N_STATES; i++) {
        x[i] = instance->data.real[MODEL_STATE_SLOTS[i]];
    }
    for (long k = 0; k < n_steps; k++) {
        const double t = t0 + (double)k * h;
        if (!rhs(instance, t, x, k1)) return false;
        for (size_t i = 0; i < N_STATES; i++) stage[i] = x[i] + (h / 2) * k1[i];
        if (!rhs(instance, t + h / 2, stage, k2)) return false;
        for (size_t i = 0; i < N_STATES; i++) stage[i] = x[i] + (h / 2) * k2[i];
        if (!rhs(instance, t + h / 2, stage, k3)) return false;
        for (size_t i = 0; i < N_STATES; i++) stage[i] = x[i] + h * k3[i];
        if (!rhs(instance, t + h, stage, k4)) return false;
        for (size_t i = 0; i < N_STATES; i++) x[i] = x[i] + (h / 6) * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    }
    /* The end time is set exactly, not accumulated, so the FMU clock matches the master's. */
    instance->data.time = t0 + step_size;
    for (size_t i = 0; i < N_STATES; i++) {
        instance->data.real[MODEL_STATE_SLOTS[i]] = x[i];
    }
    instance->dirty = true;
    /* Outputs at the communication point must describe the new state, which must also be valid. */
    return evaluate_if_dirty(instance);
}

Status instance_do_step(Instance *instance, double current_time, double step_size)
{
    const double now = instance->data.time;
    if (fabs(current_time - now) > 1e-9 * fmax(1.0, fabs(now))) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                     "DoStep: currentCommunicationPoint = %.15g s differs from the FMU time %.15g s", current_time, now);
        return STATUS_ERROR;
    }
    if (!(step_size >= 0) || !isfinite(step_size)) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                     "DoStep: communicationStepSize = %g s must be finite and not negative", step_size);
        return STATUS_ERROR;
    }
    const double max_step = instance->data.real[CS_MAX_STEP_SLOT];
    if (!(max_step > 0) || !isfinite(max_step)) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                     "DoStep: parameter %s = %g s must be positive and finite",
                     MODEL_VARIABLES[CS_MAX_STEP_VR - 1].name, max_step);
        return STATUS_ERROR;
    }
    /* Exactly: a step that rounds past the declared stop time is past it. */
    if (instance->stop_time_defined && current_time + step_size > instance->stop_time) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                     "DoStep: the step from %.17g s by %.17g s ends at %.17g s, past the stop time %.17g s "
                     "declared at initialization", current_time, step_size, current_time + step_size,
                     instance->stop_time);
        return STATUS_ERROR;
    }
    if (step_size == 0) {
        return STATUS_OK;
    }
    /* A step meant as a multiple of max_step (1.0 / 0.01) may divide to 100.00000000000001;
     * the tolerance keeps such rounding from adding a needless sub-step. */
    const long n_steps = (long)fmax(1.0, ceil(step_size / max_step * (1 - 1e-12)));
    const ModelData before = instance->data;
    if (!integrate(instance, current_time, step_size, n_steps)) {
        /* Leave the FMU where the step began, so the importer can inspect or retry it. */
        instance->data = before;
        instance->dirty = true;
        return STATUS_ERROR;
    }
    return STATUS_OK;
}
#else
Status instance_do_step(Instance *instance, double current_time, double step_size)
{
    (void)current_time;
    (void)step_size;
    return instance_unsupported(instance, "DoStep");
}
#endif

/* ---- FMU state snapshots ---- */

typedef struct {
    ModelData data;
} Snapshot;

/* Serialised image: magic, the instantiation token (so another model's or another
 * build's bytes are refused), the payload size, then the raw ModelData bytes. */
#define SERIAL_MAGIC "COSIMFMU"
#define SERIAL_TOKEN_BYTES 64
#define SERIAL_HEADER_BYTES (8 + SERIAL_TOKEN_BYTES + 8)

Status instance_get_state(Instance *instance, void **state)
{
    Snapshot *snapshot = *state ? *state : instance->allocate(1, sizeof(Snapshot));
    if (!snapshot) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR, "GetFMUState: out of memory");
        return STATUS_ERROR;
    }
    snapshot->data = instance->data;
    *state = snapshot;
    return STATUS_OK;
}

Status instance_set_state(Instance *instance, const void *state)
{
    if (!state) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR, "SetFMUState: the state is NULL");
        return STATUS_ERROR;
    }
    instance->data = ((const Snapshot *)state)->data;
    instance->dirty = true;
    return STATUS_OK;
}

Status instance_free_state(Instance *instance, void **state)
{
    if (state && *state) {
        instance->release(*state);
        *state = NULL;
    }
    return STATUS_OK;
}

Status instance_serialized_size(Instance *instance, const void *state, size_t *size)
{
    (void)instance;
    (void)state;
    *size = SERIAL_HEADER_BYTES + sizeof(ModelData);
    return STATUS_OK;
}

Status instance_serialize(Instance *instance, const void *state, unsigned char bytes[], size_t size)
{
    if (!state || size != SERIAL_HEADER_BYTES + sizeof(ModelData)) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                     "SerializeFMUState: need a state and a buffer of %zu bytes, got %zu",
                     SERIAL_HEADER_BYTES + sizeof(ModelData), size);
        return STATUS_ERROR;
    }
    const uint64_t payload = sizeof(ModelData);
    memset(bytes, 0, SERIAL_HEADER_BYTES);
    memcpy(bytes, SERIAL_MAGIC, 8);
    strncpy((char *)bytes + 8, INSTANTIATION_TOKEN, SERIAL_TOKEN_BYTES);
    memcpy(bytes + 8 + SERIAL_TOKEN_BYTES, &payload, 8);
    memcpy(bytes + SERIAL_HEADER_BYTES, &((const Snapshot *)state)->data, sizeof(ModelData));
    return STATUS_OK;
}

Status instance_deserialize(Instance *instance, const unsigned char bytes[], size_t size, void **state)
{
    char token[SERIAL_TOKEN_BYTES] = {0};
    strncpy(token, INSTANTIATION_TOKEN, SERIAL_TOKEN_BYTES);
    uint64_t payload = 0;
    if (size == SERIAL_HEADER_BYTES + sizeof(ModelData)) {
        memcpy(&payload, bytes + 8 + SERIAL_TOKEN_BYTES, 8);
    }
    if (size != SERIAL_HEADER_BYTES + sizeof(ModelData) || memcmp(bytes, SERIAL_MAGIC, 8) != 0 ||
        memcmp(bytes + 8, token, SERIAL_TOKEN_BYTES) != 0 || payload != sizeof(ModelData)) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                     "DeserializeFMUState: the %zu bytes are not a state serialised by this FMU (%s)",
                     size, INSTANTIATION_TOKEN);
        return STATUS_ERROR;
    }
    Snapshot *snapshot = *state ? *state : instance->allocate(1, sizeof(Snapshot));
    if (!snapshot) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR, "DeserializeFMUState: out of memory");
        return STATUS_ERROR;
    }
    memcpy(&snapshot->data, bytes + SERIAL_HEADER_BYTES, sizeof(ModelData));
    *state = snapshot;
    return STATUS_OK;
}
