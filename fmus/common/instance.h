/*
 * The part of an FMU instance that does not depend on the FMI version: value
 * access by value reference, logging, lazy evaluation, the fixed-step RK4 used for
 * CoSimulation, and FMU state snapshots. fmi1.c (FMI 1.0 Model Exchange or Co-Simulation,
 * chosen at compile time), fmi2.c and fmi3.c are thin translations of their API onto these
 * functions.
 */
#ifndef COSIM_INSTANCE_H
#define COSIM_INSTANCE_H

#include "model.h"

/* Numerically identical to fmi1Status, fmi2Status and fmi3Status, so wrappers can cast. */
typedef enum { STATUS_OK = 0, STATUS_WARNING = 1, STATUS_DISCARD = 2, STATUS_ERROR = 3, STATUS_FATAL = 4 } Status;

/* The union of the FMI 1, 2 and 3 state machines, as far as these FMUs need them (FMI 1 has no
 * event mode: an initialized FMI 1 model is in MODE_CONTINUOUS_TIME, a slave in MODE_STEP). */
typedef enum {
    MODE_INSTANTIATED = 1 << 0,
    MODE_INITIALIZATION = 1 << 1,
    MODE_EVENT = 1 << 2,
    MODE_CONTINUOUS_TIME = 1 << 3,
    MODE_STEP = 1 << 4,
    MODE_TERMINATED = 1 << 5,
} Mode;

#define ANY_MODE (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP | MODE_TERMINATED)

/* Log categories declared in modelDescription.xml; bit positions follow LOG_CATEGORY_NAMES. */
typedef enum { LOG_EVENTS = 1 << 0, LOG_STATUS_WARNING = 1 << 1, LOG_STATUS_ERROR = 1 << 2, LOG_ALL = 1 << 3 } LogCategory;
#define N_LOG_CATEGORIES 4
extern const char *const LOG_CATEGORY_NAMES[N_LOG_CATEGORIES];

/* Delivers one formatted message to the importer's callback of the right FMI version. */
typedef void (*MessageSink)(Instance *instance, Status status, const char *category, const char *message);

typedef void *(*Allocate)(size_t count, size_t size);
typedef void (*Release)(void *memory);

struct Instance {
    char *name;
    void *environment;         /* fmi2ComponentEnvironment or fmi3InstanceEnvironment (FMI 1: unused) */
    void (*log_function)(void); /* the importer's logger, cast back by the version's sink */
    MessageSink sink;
    /* FMI 2 asks FMUs to allocate through the importer's callbacks; FMI 3 passes calloc/free. */
    Allocate allocate;
    Release release;
    bool logging_on;
    unsigned enabled_categories;
    bool cosimulation;
    Mode mode;
    bool dirty;          /* computed variables are stale with respect to data */
    bool time_has_reference; /* FMI 3 declares time as a variable with value reference 0 */
    /* CoSimulation: a stop time the importer declared at initialization; doStep refuses to go
     * past it (FMI 2.0 section 4.2.4 asks for an error there; FMI 1 and 3 allow the same). */
    bool stop_time_defined;
    double stop_time;
    ModelData data;
};

Instance *instance_new(const char *name, bool cosimulation, bool logging_on, void *environment,
                       void (*log_function)(void), MessageSink sink, Allocate allocate, Release release);
void instance_free(Instance *instance);
void instance_reset(Instance *instance);

void instance_log(Instance *instance, Status status, LogCategory category, const char *format, ...)
    __attribute__((format(printf, 4, 5)));
Status instance_set_debug_logging(Instance *instance, bool logging_on, size_t n, const char *const categories[]);

/* Logs and returns false when the current mode is not in `allowed`. */
bool instance_check_mode(Instance *instance, const char *function, unsigned allowed);

/* Copy `message` into `out` (of `size` bytes, truncated to fit) with every '%' doubled: the
 * FMI 1.0 and 2.0 loggers treat the message as a printf format. */
void instance_escape_percent(const char *message, char *out, size_t size);

Status instance_get_real(Instance *instance, const uint32_t vr[], size_t n, double values[]);
Status instance_set_real(Instance *instance, const uint32_t vr[], size_t n, const double values[]);
Status instance_get_integer(Instance *instance, const uint32_t vr[], size_t n, int32_t values[]);
Status instance_set_integer(Instance *instance, const uint32_t vr[], size_t n, const int32_t values[]);
/* For variable types the model has none of: any reference is unknown. */
Status instance_reject_references(Instance *instance, const char *function, const uint32_t vr[], size_t n);
Status instance_unsupported(Instance *instance, const char *function);

Status instance_exit_initialization(Instance *instance);
Status instance_event_update(Instance *instance, EventInfo *info);
Status instance_set_time(Instance *instance, double time);
void instance_set_stop_time(Instance *instance, bool defined, double stop_time);
Status instance_get_states(Instance *instance, double x[], size_t n);
Status instance_set_states(Instance *instance, const double x[], size_t n);
Status instance_get_derivatives(Instance *instance, double dx[], size_t n);
Status instance_get_nominals(Instance *instance, double nominals[], size_t n);
Status instance_get_event_indicators(Instance *instance, double z[], size_t n);
Status instance_do_step(Instance *instance, double current_time, double step_size);

/* FMU state snapshots: an opaque copy of ModelData, serialised as a tagged byte image. */
Status instance_get_state(Instance *instance, void **state);
Status instance_set_state(Instance *instance, const void *state);
Status instance_free_state(Instance *instance, void **state);
Status instance_serialized_size(Instance *instance, const void *state, size_t *size);
Status instance_serialize(Instance *instance, const void *state, unsigned char bytes[], size_t size);
Status instance_deserialize(Instance *instance, const unsigned char bytes[], size_t size, void **state);

#endif
