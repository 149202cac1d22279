/*
 * FMI 2.0 wrapper, shared by every model: translates the FMI 2 API onto instance.c.
 * All fmi2* functions are exported, because importers such as fmpy resolve every
 * symbol at load time; the ones this FMU does not support log why and return fmi2Error.
 */
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "instance.h"

#define ALL_BUT_INSTANTIATED (ANY_MODE & ~MODE_INSTANTIATED)
#define RUNNING (MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP)

#define INSTANCE(c, function, allowed)                                      \
    Instance *instance = (Instance *)(c);                                   \
    if (!instance_check_mode(instance, function, allowed)) return fmi2Error

/* fmi2CallbackLogger treats the message as a printf format: escape '%' so text survives. */
static void fmi2_sink(Instance *instance, Status status, const char *category, const char *message)
{
    const fmi2CallbackLogger logger = (fmi2CallbackLogger)instance->log_function;
    char escaped[2048];
    instance_escape_percent(message, escaped, sizeof escaped);
    logger(instance->environment, instance->name, (fmi2Status)status, category, escaped);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[])
{
    INSTANCE(c, "fmi2SetDebugLogging", ANY_MODE);
    return (fmi2Status)instance_set_debug_logging(instance, loggingOn, nCategories, categories);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation; /* the models need no resources */
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) {
        return NULL;
    }
    Instance *instance = instance_new(instanceName, fmuType == fmi2CoSimulation, loggingOn,
                                      functions->componentEnvironment, (void (*)(void))functions->logger,
                                      fmi2_sink, functions->allocateMemory, functions->freeMemory);
    if (!instance) {
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                     "fmi2Instantiate: GUID \"%s\" does not match this FMU's GUID \"%s\" (modelDescription.xml and binary differ)",
                     fmuGUID ? fmuGUID : "(null)", INSTANTIATION_TOKEN);
        instance_free(instance);
        return NULL;
    }
    if (fmuType == fmi2CoSimulation && !MODEL_HAS_COSIMULATION) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                     "fmi2Instantiate: %s provides ModelExchange only", MODEL_IDENTIFIER_STRING);
        instance_free(instance);
        return NULL;
    }
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR, "fmi2Instantiate: unknown fmuType %d", (int)fmuType);
        instance_free(instance);
        return NULL;
    }
    return instance;
}

void fmi2FreeInstance(fmi2Component c) { instance_free((Instance *)c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined; /* CoSimulation uses a fixed-step method: no tolerance applies */
    (void)tolerance;
    INSTANCE(c, "fmi2SetupExperiment", MODE_INSTANTIATED);
    instance_set_stop_time(instance, stopTimeDefined, stopTime);
    return (fmi2Status)instance_set_time(instance, startTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    INSTANCE(c, "fmi2EnterInitializationMode", MODE_INSTANTIATED);
    instance->mode = MODE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    INSTANCE(c, "fmi2ExitInitializationMode", MODE_INITIALIZATION);
    const Status status = instance_exit_initialization(instance);
    if (status <= STATUS_WARNING) {
        instance->mode = instance->cosimulation ? MODE_STEP : MODE_EVENT;
    }
    return (fmi2Status)status;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    INSTANCE(c, "fmi2Terminate", RUNNING | MODE_INITIALIZATION);
    instance->mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    INSTANCE(c, "fmi2Reset", ANY_MODE);
    instance_reset(instance);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    INSTANCE(c, "fmi2GetReal", ANY_MODE);
    return (fmi2Status)instance_get_real(instance, vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    INSTANCE(c, "fmi2GetInteger", ANY_MODE);
    return (fmi2Status)instance_get_integer(instance, vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    (void)value;
    INSTANCE(c, "fmi2GetBoolean", ANY_MODE);
    return (fmi2Status)instance_reject_references(instance, "fmi2GetBoolean", vr, nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)value;
    INSTANCE(c, "fmi2GetString", ANY_MODE);
    return (fmi2Status)instance_reject_references(instance, "fmi2GetString", vr, nvr);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    INSTANCE(c, "fmi2SetReal", ANY_MODE);
    return (fmi2Status)instance_set_real(instance, vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    INSTANCE(c, "fmi2SetInteger", ANY_MODE);
    return (fmi2Status)instance_set_integer(instance, vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    (void)value;
    INSTANCE(c, "fmi2SetBoolean", ANY_MODE);
    return (fmi2Status)instance_reject_references(instance, "fmi2SetBoolean", vr, nvr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)value;
    INSTANCE(c, "fmi2SetString", ANY_MODE);
    return (fmi2Status)instance_reject_references(instance, "fmi2SetString", vr, nvr);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    INSTANCE(c, "fmi2GetFMUstate", ANY_MODE);
    return (fmi2Status)instance_get_state(instance, FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    INSTANCE(c, "fmi2SetFMUstate", ANY_MODE);
    return (fmi2Status)instance_set_state(instance, FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    INSTANCE(c, "fmi2FreeFMUstate", ANY_MODE);
    return (fmi2Status)instance_free_state(instance, FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    INSTANCE(c, "fmi2SerializedFMUstateSize", ANY_MODE);
    return (fmi2Status)instance_serialized_size(instance, FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    INSTANCE(c, "fmi2SerializeFMUstate", ANY_MODE);
    return (fmi2Status)instance_serialize(instance, FMUstate, (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate *FMUstate)
{
    INSTANCE(c, "fmi2DeSerializeFMUstate", ANY_MODE);
    return (fmi2Status)instance_deserialize(instance, (const unsigned char *)serializedState, size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    INSTANCE(c, "fmi2GetDirectionalDerivative", ANY_MODE);
    return (fmi2Status)instance_unsupported(instance, "fmi2GetDirectionalDerivative");
}

/* ---- Model Exchange ---- */

#define ME_INSTANCE(c, function, allowed)                                   \
    INSTANCE(c, function, allowed);                                         \
    if (instance->cosimulation) return (fmi2Status)instance_unsupported(instance, function " (instantiated for CoSimulation)")

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    ME_INSTANCE(c, "fmi2EnterEventMode", MODE_EVENT | MODE_CONTINUOUS_TIME);
    instance->mode = MODE_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo)
{
    ME_INSTANCE(c, "fmi2NewDiscreteStates", MODE_EVENT);
    EventInfo info;
    const Status status = instance_event_update(instance, &info);
    eventInfo->newDiscreteStatesNeeded = info.discrete_states_need_update;
    eventInfo->terminateSimulation = info.terminate_simulation;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = info.values_of_continuous_states_changed;
    eventInfo->nextEventTimeDefined = info.next_event_time_defined;
    eventInfo->nextEventTime = info.next_event_time;
    return (fmi2Status)status;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    ME_INSTANCE(c, "fmi2EnterContinuousTimeMode", MODE_EVENT);
    instance->mode = MODE_CONTINUOUS_TIME;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    ME_INSTANCE(c, "fmi2CompletedIntegratorStep", MODE_CONTINUOUS_TIME);
    *enterEventMode = fmi2False; /* no step events */
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    ME_INSTANCE(c, "fmi2SetTime", MODE_EVENT | MODE_CONTINUOUS_TIME);
    return (fmi2Status)instance_set_time(instance, time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    ME_INSTANCE(c, "fmi2SetContinuousStates", MODE_EVENT | MODE_CONTINUOUS_TIME);
    return (fmi2Status)instance_set_states(instance, x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    ME_INSTANCE(c, "fmi2GetDerivatives", ALL_BUT_INSTANTIATED);
    return (fmi2Status)instance_get_derivatives(instance, derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    ME_INSTANCE(c, "fmi2GetEventIndicators", ALL_BUT_INSTANTIATED);
    return (fmi2Status)instance_get_event_indicators(instance, eventIndicators, ni);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    ME_INSTANCE(c, "fmi2GetContinuousStates", ALL_BUT_INSTANTIATED);
    return (fmi2Status)instance_get_states(instance, x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    ME_INSTANCE(c, "fmi2GetNominalsOfContinuousStates", ANY_MODE);
    return (fmi2Status)instance_get_nominals(instance, x_nominal, nx);
}

/* ---- Co-Simulation ---- */

#define CS_INSTANCE(c, function, allowed)                                   \
    INSTANCE(c, function, allowed);                                         \
    if (!instance->cosimulation) return (fmi2Status)instance_unsupported(instance, function " (instantiated for ModelExchange)")

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    CS_INSTANCE(c, "fmi2SetRealInputDerivatives", ANY_MODE);
    return (fmi2Status)instance_unsupported(instance, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    CS_INSTANCE(c, "fmi2GetRealOutputDerivatives", ANY_MODE);
    return (fmi2Status)instance_unsupported(instance, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    CS_INSTANCE(c, "fmi2DoStep", MODE_STEP);
    return (fmi2Status)instance_do_step(instance, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    CS_INSTANCE(c, "fmi2CancelStep", ANY_MODE);
    return (fmi2Status)instance_unsupported(instance, "fmi2CancelStep (doStep never runs asynchronously)");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s, (void)value;
    CS_INSTANCE(c, "fmi2GetStatus", ANY_MODE);
    return (fmi2Status)instance_unsupported(instance, "fmi2GetStatus (doStep never runs asynchronously)");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    CS_INSTANCE(c, "fmi2GetRealStatus", ANY_MODE);
    if (s != fmi2LastSuccessfulTime) {
        return (fmi2Status)instance_unsupported(instance, "fmi2GetRealStatus for a kind other than fmi2LastSuccessfulTime");
    }
    *value = instance->data.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s, (void)value;
    CS_INSTANCE(c, "fmi2GetIntegerStatus", ANY_MODE);
    return (fmi2Status)instance_unsupported(instance, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)s, (void)value;
    CS_INSTANCE(c, "fmi2GetBooleanStatus", ANY_MODE);
    return (fmi2Status)instance_unsupported(instance, "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s, (void)value;
    CS_INSTANCE(c, "fmi2GetStringStatus", ANY_MODE);
    return (fmi2Status)instance_unsupported(instance, "fmi2GetStringStatus");
}
