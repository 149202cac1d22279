/*
 * The contract between one model (its equations) and the FMI wrappers.
 *
 * A model is a model.json (variable table, the single source of truth for names,
 * value references and start values) plus a model.c implementing the functions
 * declared at the end of this file. cosim/fmu/build.py turns model.json into
 * model_variables.h / model_variables.c, so the C code and modelDescription.xml
 * can never disagree about a value reference.
 *
 * The wrappers (fmi2.c, fmi3.c) know nothing about any particular model: they
 * only move values in and out of ModelData and call these functions.
 */
#ifndef COSIM_MODEL_H
#define COSIM_MODEL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "model_variables.h" /* generated: N_REALS, R_<name>, VR_<name>, ... */

typedef enum { TYPE_REAL, TYPE_INTEGER } VariableType;

/* Everything a wrapper needs to know to get or set one variable. */
typedef struct {
    const char *name;
    uint32_t vr;
    VariableType type;
    size_t slot;               /* index into ModelData.real or ModelData.integer */
    bool settable_before_init; /* parameters, inputs and variables with initial exact/approx */
    bool settable_after_init;  /* inputs only: no tunable parameters exist */
    bool computed;             /* continuous and calculated: produced by model_evaluate */
    double start;
} VariableInfo;

extern const VariableInfo MODEL_VARIABLES[N_VARIABLES];
/* Slots (in ModelData.real) of the continuous states and of their derivatives, in state order. */
extern const size_t MODEL_STATE_SLOTS[N_STATES_OR_1];
extern const size_t MODEL_DERIVATIVE_SLOTS[N_STATES_OR_1];

/*
 * The whole mutable state of a model. It is plain data on purpose: copying it is a
 * complete FMU state snapshot, and its bytes are its serialised form.
 */
typedef struct {
    double time;
    double real[N_REALS];
    int32_t integer[N_INTEGERS_OR_1];
} ModelData;

/* What one pass of event iteration found; mirrors fmi2EventInfo / fmi3UpdateDiscreteStates. */
typedef struct {
    bool discrete_states_need_update;
    bool terminate_simulation;
    bool values_of_continuous_states_changed;
    bool next_event_time_defined;
    double next_event_time;
} EventInfo;

/* Implemented by the wrappers so models can report without knowing the FMI version. */
typedef struct Instance Instance;
void fmu_log_error(Instance *instance, const char *format, ...) __attribute__((format(printf, 2, 3)));
void fmu_log_event(Instance *instance, const char *format, ...) __attribute__((format(printf, 2, 3)));

/*
 * Computes every `computed` variable (state derivatives, continuous outputs) from
 * time, states, inputs and parameters. Returns false, after logging why through
 * fmu_log_error, when the state is outside the model's validity region.
 */
bool model_evaluate(ModelData *data, Instance *log);

/* Event indicator values (N_EVENT_INDICATORS of them); a state event is a sign change. */
void model_event_indicators(const ModelData *data, double indicators[]);

/* Called when initialization ends: computes initial values of calculated discrete variables. */
bool model_exit_initialization(ModelData *data, Instance *log);

/* One pass of event iteration at data->time; must fill every field of *info. */
bool model_event_update(ModelData *data, EventInfo *info, Instance *log);

#endif
