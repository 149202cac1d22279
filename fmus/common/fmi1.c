/*
 * FMI 1.0 wrapper, shared by every model: translates the FMI 1.0 API onto instance.c.
 *
 * FMI 1.0 has two standards with two APIs: "FMI for Model Exchange 1.0" and "FMI for
 * Co-Simulation 1.0". One FMU is one of them, so this file is compiled once per FMU with
 * FMI1_COSIMULATION defined as 0 (Model Exchange) or 1 (Co-Simulation). In both, every
 * exported function is named <modelIdentifier>_fmi<Name>; the importer (fmpy among them)
 * resolves every function of its standard when it loads the library, so all are exported,
 * and those this FMU does not support log why and return fmiError.
 *
 * The types come from fmpy's fmi1Functions.h (both standards' types, with an fmi1 prefix).
 * Its callback struct is Co-Simulation's, whose last member stepFinished Model Exchange does
 * not have: the Model Exchange functions take the three-member struct of their own standard
 * (declared below), which is also what a Co-Simulation-shaped struct begins with.
 */
#include <string.h>

#include "fmi1Functions.h"
#include "instance.h"

#ifndef FMI1_COSIMULATION
#error "FMI1_COSIMULATION must be defined by the build (0: Model Exchange, 1: Co-Simulation)"
#endif

#define FMI1_EXPORT __attribute__((visibility("default")))
#define FMI1_PASTE_(a, b) a##_##b
#define FMI1_PASTE(a, b) FMI1_PASTE_(a, b)
/* FMI1_FUNCTION(fmiGetReal) -> <modelIdentifier>_fmiGetReal */
#define FMI1_FUNCTION(name) FMI1_PASTE(MODEL_IDENTIFIER, name)

#define FMI1_VERSION "1.0"
#define FMI1_TYPES_PLATFORM "standard32"

#define RUNNING (MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP)
#define ALL_BUT_INSTANTIATED (ANY_MODE & ~MODE_INSTANTIATED)
#define MAX_EVENT_ITERATIONS 1000

#define INSTANCE(c, function, allowed)                                      \
    Instance *instance = (Instance *)(c);                                   \
    if (!instance_check_mode(instance, function, allowed)) return fmi1Error

/* The logger treats the message as a printf format: escape '%' so text survives. FMI 1.0 has
 * no component environment; the logger gets the instance itself. */
static void fmi1_sink(Instance *instance, Status status, const char *category, const char *message)
{
    const fmi1CallbackLogger logger = (fmi1CallbackLogger)instance->log_function;
    char escaped[2048];
    instance_escape_percent(message, escaped, sizeof escaped);
    logger(instance, instance->name, (fmi1Status)status, category, escaped);
}

static Instance *instantiate(fmi1String instanceName, fmi1String guid, bool cosimulation, fmi1CallbackLogger logger,
                             fmi1CallbackAllocateMemory allocate_memory, fmi1CallbackFreeMemory free_memory,
                             fmi1Boolean loggingOn, const char *function)
{
    if (!logger || !allocate_memory || !free_memory) {
        return NULL;
    }
    Instance *instance = instance_new(instanceName, cosimulation, loggingOn != fmi1False, NULL,
                                      (void (*)(void))logger, fmi1_sink, allocate_memory, free_memory);
    if (!instance) {
        return NULL;
    }
    if (!guid || strcmp(guid, INSTANTIATION_TOKEN) != 0) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                     "%s: GUID \"%s\" does not match this FMU's GUID \"%s\" (modelDescription.xml and binary differ)",
                     function, guid ? guid : "(null)", INSTANTIATION_TOKEN);
        instance_free(instance);
        return NULL;
    }
    return instance;
}

/* ---- Functions of both standards ---- */

FMI1_EXPORT const char *FMI1_FUNCTION(fmiGetVersion)(void) { return FMI1_VERSION; }

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiSetDebugLogging)(fmi1Component c, fmi1Boolean loggingOn)
{
    INSTANCE(c, "fmiSetDebugLogging", ANY_MODE);
    return (fmi1Status)instance_set_debug_logging(instance, loggingOn != fmi1False, 0, NULL);
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiGetReal)(fmi1Component c, const fmi1ValueReference vr[], size_t nvr,
                                                 fmi1Real value[])
{
    INSTANCE(c, "fmiGetReal", ANY_MODE);
    return (fmi1Status)instance_get_real(instance, vr, nvr, value);
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiGetInteger)(fmi1Component c, const fmi1ValueReference vr[], size_t nvr,
                                                    fmi1Integer value[])
{
    INSTANCE(c, "fmiGetInteger", ANY_MODE);
    return (fmi1Status)instance_get_integer(instance, vr, nvr, value);
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiGetBoolean)(fmi1Component c, const fmi1ValueReference vr[], size_t nvr,
                                                    fmi1Boolean value[])
{
    (void)value;
    INSTANCE(c, "fmiGetBoolean", ANY_MODE);
    return (fmi1Status)instance_reject_references(instance, "fmiGetBoolean", vr, nvr);
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiGetString)(fmi1Component c, const fmi1ValueReference vr[], size_t nvr,
                                                   fmi1String value[])
{
    (void)value;
    INSTANCE(c, "fmiGetString", ANY_MODE);
    return (fmi1Status)instance_reject_references(instance, "fmiGetString", vr, nvr);
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiSetReal)(fmi1Component c, const fmi1ValueReference vr[], size_t nvr,
                                                 const fmi1Real value[])
{
    INSTANCE(c, "fmiSetReal", ANY_MODE);
    return (fmi1Status)instance_set_real(instance, vr, nvr, value);
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiSetInteger)(fmi1Component c, const fmi1ValueReference vr[], size_t nvr,
                                                    const fmi1Integer value[])
{
    INSTANCE(c, "fmiSetInteger", ANY_MODE);
    return (fmi1Status)instance_set_integer(instance, vr, nvr, value);
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiSetBoolean)(fmi1Component c, const fmi1ValueReference vr[], size_t nvr,
                                                    const fmi1Boolean value[])
{
    (void)value;
    INSTANCE(c, "fmiSetBoolean", ANY_MODE);
    return (fmi1Status)instance_reject_references(instance, "fmiSetBoolean", vr, nvr);
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiSetString)(fmi1Component c, const fmi1ValueReference vr[], size_t nvr,
                                                   const fmi1String value[])
{
    (void)value;
    INSTANCE(c, "fmiSetString", ANY_MODE);
    return (fmi1Status)instance_reject_references(instance, "fmiSetString", vr, nvr);
}

#if !FMI1_COSIMULATION

/* ---- FMI for Model Exchange 1.0 ---- */

/* fmiCallbackFunctions of the Model Exchange standard: no stepFinished. */
typedef struct {
    fmi1CallbackLogger logger;
    fmi1CallbackAllocateMemory allocateMemory;
    fmi1CallbackFreeMemory freeMemory;
} fmi1MECallbackFunctions;

/* Event iteration at the instance's time: to convergence, or one pass if intermediateResults. */
static fmi1Status event_iteration(Instance *instance, const char *function, bool intermediate, fmi1EventInfo *eventInfo)
{
    EventInfo info = {0};
    bool states_changed = false;
    int iterations = 0;
    for (;;) {
        const Status status = instance_event_update(instance, &info);
        if (status > STATUS_WARNING) {
            return (fmi1Status)status;
        }
        states_changed = states_changed || info.values_of_continuous_states_changed;
        if (intermediate || info.terminate_simulation || !info.discrete_states_need_update) {
            break;
        }
        if (++iterations >= MAX_EVENT_ITERATIONS) {
            instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                         "%s: event iteration did not converge in %d iterations at t = %.15g s",
                         function, MAX_EVENT_ITERATIONS, instance->data.time);
            return fmi1Error;
        }
    }
    eventInfo->iterationConverged = info.discrete_states_need_update ? fmi1False : fmi1True;
    eventInfo->stateValueReferencesChanged = fmi1False;
    eventInfo->stateValuesChanged = states_changed ? fmi1True : fmi1False;
    eventInfo->terminateSimulation = info.terminate_simulation ? fmi1True : fmi1False;
    eventInfo->upcomingTimeEvent = info.next_event_time_defined ? fmi1True : fmi1False;
    eventInfo->nextEventTime = info.next_event_time_defined ? info.next_event_time : 0.0;
    return fmi1OK;
}

FMI1_EXPORT const char *FMI1_FUNCTION(fmiGetModelTypesPlatform)(void) { return FMI1_TYPES_PLATFORM; }

FMI1_EXPORT fmi1Component FMI1_FUNCTION(fmiInstantiateModel)(fmi1String instanceName, fmi1String GUID,
                                                            fmi1MECallbackFunctions functions, fmi1Boolean loggingOn)
{
    return instantiate(instanceName, GUID, false, functions.logger, functions.allocateMemory, functions.freeMemory,
                       loggingOn, "fmiInstantiateModel");
}

FMI1_EXPORT void FMI1_FUNCTION(fmiFreeModelInstance)(fmi1Component c) { instance_free((Instance *)c); }

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiSetTime)(fmi1Component c, fmi1Real time)
{
    INSTANCE(c, "fmiSetTime", MODE_INSTANTIATED | MODE_CONTINUOUS_TIME);
    return (fmi1Status)instance_set_time(instance, time);
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiSetContinuousStates)(fmi1Component c, const fmi1Real x[], size_t nx)
{
    INSTANCE(c, "fmiSetContinuousStates", MODE_CONTINUOUS_TIME);
    return (fmi1Status)instance_set_states(instance, x, nx);
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiCompletedIntegratorStep)(fmi1Component c, fmi1Boolean *callEventUpdate)
{
    INSTANCE(c, "fmiCompletedIntegratorStep", MODE_CONTINUOUS_TIME);
    *callEventUpdate = fmi1False; /* no step events */
    return fmi1OK;
}

/* Initialization ends with the event iteration at the start time, as FMI 2 does in event mode. */
FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiInitialize)(fmi1Component c, fmi1Boolean toleranceControlled,
                                                    fmi1Real relativeTolerance, fmi1EventInfo *eventInfo)
{
    (void)toleranceControlled; /* the importer integrates: no tolerance applies here */
    (void)relativeTolerance;
    INSTANCE(c, "fmiInitialize", MODE_INSTANTIATED);
    instance->mode = MODE_INITIALIZATION;
    const Status status = instance_exit_initialization(instance);
    if (status > STATUS_WARNING) {
        return (fmi1Status)status;
    }
    instance->mode = MODE_CONTINUOUS_TIME;
    const fmi1Status iterated = event_iteration(instance, "fmiInitialize", false, eventInfo);
    return iterated != fmi1OK ? iterated : (fmi1Status)status;
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiGetDerivatives)(fmi1Component c, fmi1Real derivatives[], size_t nx)
{
    INSTANCE(c, "fmiGetDerivatives", MODE_CONTINUOUS_TIME);
    return (fmi1Status)instance_get_derivatives(instance, derivatives, nx);
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiGetEventIndicators)(fmi1Component c, fmi1Real eventIndicators[], size_t ni)
{
    INSTANCE(c, "fmiGetEventIndicators", MODE_CONTINUOUS_TIME);
    return (fmi1Status)instance_get_event_indicators(instance, eventIndicators, ni);
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiEventUpdate)(fmi1Component c, fmi1Boolean intermediateResults,
                                                     fmi1EventInfo *eventInfo)
{
    INSTANCE(c, "fmiEventUpdate", MODE_CONTINUOUS_TIME);
    return event_iteration(instance, "fmiEventUpdate", intermediateResults != fmi1False, eventInfo);
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiGetContinuousStates)(fmi1Component c, fmi1Real states[], size_t nx)
{
    INSTANCE(c, "fmiGetContinuousStates", MODE_CONTINUOUS_TIME);
    return (fmi1Status)instance_get_states(instance, states, nx);
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiGetNominalContinuousStates)(fmi1Component c, fmi1Real x_nominal[], size_t nx)
{
    INSTANCE(c, "fmiGetNominalContinuousStates", ANY_MODE);
    return (fmi1Status)instance_get_nominals(instance, x_nominal, nx);
}

/* FMI 1.0 names the states by value reference (FMI 2 and 3 say it in modelDescription.xml). */
FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiGetStateValueReferences)(fmi1Component c, fmi1ValueReference vrx[], size_t nx)
{
    INSTANCE(c, "fmiGetStateValueReferences", ALL_BUT_INSTANTIATED);
    if (nx != N_STATES) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR, "fmiGetStateValueReferences: expected %d values, got %zu",
                     N_STATES, nx);
        return fmi1Error;
    }
    for (size_t i = 0; i < nx; i++) {
        vrx[i] = fmi1UndefinedValueReference;
        for (size_t v = 0; v < N_VARIABLES; v++) {
            if (MODEL_VARIABLES[v].type == TYPE_REAL && MODEL_VARIABLES[v].slot == MODEL_STATE_SLOTS[i]) {
                vrx[i] = MODEL_VARIABLES[v].vr;
            }
        }
    }
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiTerminate)(fmi1Component c)
{
    INSTANCE(c, "fmiTerminate", RUNNING);
    instance->mode = MODE_TERMINATED;
    return fmi1OK;
}

#else

/* ---- FMI for Co-Simulation 1.0 ---- */

FMI1_EXPORT const char *FMI1_FUNCTION(fmiGetTypesPlatform)(void) { return FMI1_TYPES_PLATFORM; }

FMI1_EXPORT fmi1Component FMI1_FUNCTION(fmiInstantiateSlave)(fmi1String instanceName, fmi1String fmuGUID,
                                                            fmi1String fmuLocation, fmi1String mimeType,
                                                            fmi1Real timeout, fmi1Boolean visible,
                                                            fmi1Boolean interactive, fmi1CallbackFunctions functions,
                                                            fmi1Boolean loggingOn)
{
    (void)fmuLocation; /* the models need no resources */
    (void)mimeType;    /* a stand-alone slave: no tool to start */
    (void)timeout;
    (void)visible;
    (void)interactive;
    Instance *instance = instantiate(instanceName, fmuGUID, true, functions.logger, functions.allocateMemory,
                                     functions.freeMemory, loggingOn, "fmiInstantiateSlave");
    if (instance && !MODEL_HAS_COSIMULATION) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR, "fmiInstantiateSlave: %s provides ModelExchange only",
                     MODEL_IDENTIFIER_STRING);
        instance_free(instance);
        return NULL;
    }
    return instance;
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiInitializeSlave)(fmi1Component c, fmi1Real tStart, fmi1Boolean StopTimeDefined,
                                                         fmi1Real tStop)
{
    INSTANCE(c, "fmiInitializeSlave", MODE_INSTANTIATED);
    instance_set_time(instance, tStart);
    instance_set_stop_time(instance, StopTimeDefined != fmi1False, tStop);
    instance->mode = MODE_INITIALIZATION;
    const Status status = instance_exit_initialization(instance);
    instance->mode = status <= STATUS_WARNING ? MODE_STEP : MODE_INSTANTIATED;
    return (fmi1Status)status;
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiTerminateSlave)(fmi1Component c)
{
    INSTANCE(c, "fmiTerminateSlave", MODE_STEP);
    instance->mode = MODE_TERMINATED;
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiResetSlave)(fmi1Component c)
{
    INSTANCE(c, "fmiResetSlave", ANY_MODE);
    instance_reset(instance);
    return fmi1OK;
}

FMI1_EXPORT void FMI1_FUNCTION(fmiFreeSlaveInstance)(fmi1Component c) { instance_free((Instance *)c); }

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiSetRealInputDerivatives)(fmi1Component c, const fmi1ValueReference vr[],
                                                                 size_t nvr, const fmi1Integer order[],
                                                                 const fmi1Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    INSTANCE(c, "fmiSetRealInputDerivatives", ANY_MODE);
    return (fmi1Status)instance_unsupported(instance, "fmiSetRealInputDerivatives");
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiGetRealOutputDerivatives)(fmi1Component c, const fmi1ValueReference vr[],
                                                                  size_t nvr, const fmi1Integer order[],
                                                                  fmi1Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    INSTANCE(c, "fmiGetRealOutputDerivatives", ANY_MODE);
    return (fmi1Status)instance_unsupported(instance, "fmiGetRealOutputDerivatives");
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiCancelStep)(fmi1Component c)
{
    INSTANCE(c, "fmiCancelStep", ANY_MODE);
    return (fmi1Status)instance_unsupported(instance, "fmiCancelStep (doStep never runs asynchronously)");
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiDoStep)(fmi1Component c, fmi1Real currentCommunicationPoint,
                                                fmi1Real communicationStepSize, fmi1Boolean newStep)
{
    (void)newStep; /* steps are never rejected, so every step is a new one */
    INSTANCE(c, "fmiDoStep", MODE_STEP);
    return (fmi1Status)instance_do_step(instance, currentCommunicationPoint, communicationStepSize);
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiGetStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Status *value)
{
    (void)s, (void)value;
    INSTANCE(c, "fmiGetStatus", ANY_MODE);
    return (fmi1Status)instance_unsupported(instance, "fmiGetStatus (doStep never runs asynchronously)");
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiGetRealStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Real *value)
{
    INSTANCE(c, "fmiGetRealStatus", ANY_MODE);
    if (s != fmi1LastSuccessfulTime) {
        return (fmi1Status)instance_unsupported(instance, "fmiGetRealStatus for a kind other than fmiLastSuccessfulTime");
    }
    *value = instance->data.time;
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiGetIntegerStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Integer *value)
{
    (void)s, (void)value;
    INSTANCE(c, "fmiGetIntegerStatus", ANY_MODE);
    return (fmi1Status)instance_unsupported(instance, "fmiGetIntegerStatus");
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiGetBooleanStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Boolean *value)
{
    (void)s, (void)value;
    INSTANCE(c, "fmiGetBooleanStatus", ANY_MODE);
    return (fmi1Status)instance_unsupported(instance, "fmiGetBooleanStatus");
}

FMI1_EXPORT fmi1Status FMI1_FUNCTION(fmiGetStringStatus)(fmi1Component c, const fmi1StatusKind s, fmi1String *value)
{
    (void)s, (void)value;
    INSTANCE(c, "fmiGetStringStatus", ANY_MODE);
    return (fmi1Status)instance_unsupported(instance, "fmiGetStringStatus");
}

#endif
