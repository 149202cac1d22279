/*
 * FMI 3.0 wrapper, shared by every model: translates the FMI 3 API onto instance.c.
 * Every fmi3* function is exported so any importer can resolve the full API; the ones
 * outside this FMU's capabilities (clocks, scheduled execution, partial derivatives,
 * event mode in CoSimulation) log why and return fmi3Error.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "instance.h"

#define ALL_BUT_INSTANTIATED (ANY_MODE & ~MODE_INSTANTIATED)
#define RUNNING (MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP)

#define INSTANCE(c, function, allowed)                                      \
    Instance *instance = (Instance *)(c);                                   \
    if (!instance_check_mode(instance, function, allowed)) return fmi3Error

#define ME_INSTANCE(c, function, allowed)                                   \
    INSTANCE(c, function, allowed);                                         \
    if (instance->cosimulation) return (fmi3Status)instance_unsupported(instance, function " (instantiated for CoSimulation)")

#define CS_INSTANCE(c, function, allowed)                                   \
    INSTANCE(c, function, allowed);                                         \
    if (!instance->cosimulation) return (fmi3Status)instance_unsupported(instance, function " (instantiated for ModelExchange)")

static void fmi3_sink(Instance *instance, Status status, const char *category, const char *message)
{
    const fmi3LogMessageCallback log_message = (fmi3LogMessageCallback)instance->log_function;
    log_message(instance->environment, (fmi3Status)status, category, message);
}

static void *allocate(size_t count, size_t size) { return calloc(count, size); }

static void release(void *memory) { free(memory); }

/* Every variable here is a scalar, so FMI 3's nValues must equal nValueReferences. */
static bool scalar_counts(Instance *instance, const char *function, size_t n_references, size_t n_values)
{
    if (n_references == n_values) {
        return true;
    }
    instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                 "%s: %zu value references but %zu values (all variables are scalars)", function, n_references, n_values);
    return false;
}

static Instance *instantiate(fmi3String instanceName, fmi3String instantiationToken, bool cosimulation,
                             fmi3Boolean loggingOn, fmi3InstanceEnvironment environment,
                             fmi3LogMessageCallback logMessage)
{
    Instance *instance = instance_new(instanceName, cosimulation, loggingOn, environment,
                                      (void (*)(void))logMessage, fmi3_sink, allocate, release);
    if (!instance) {
        return NULL;
    }
    instance->time_has_reference = true;
    if (!instantiationToken || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                     "fmi3Instantiate: instantiationToken \"%s\" does not match this FMU's token \"%s\" "
                     "(modelDescription.xml and binary differ)",
                     instantiationToken ? instantiationToken : "(null)", INSTANTIATION_TOKEN);
        instance_free(instance);
        return NULL;
    }
    return instance;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[])
{
    INSTANCE(c, "fmi3SetDebugLogging", ANY_MODE);
    return (fmi3Status)instance_set_debug_logging(instance, loggingOn, nCategories, categories);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)resourcePath; /* the models need no resources */
    (void)visible;
    return instantiate(instanceName, instantiationToken, false, loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed; /* doStep always completes: there is nothing to return early for */
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    Instance *instance = instantiate(instanceName, instantiationToken, true, loggingOn, instanceEnvironment, logMessage);
    if (!instance) {
        return NULL;
    }
    if (!MODEL_HAS_COSIMULATION) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                     "fmi3InstantiateCoSimulation: %s provides ModelExchange only", MODEL_IDENTIFIER_STRING);
        instance_free(instance);
        return NULL;
    }
    if (eventModeUsed) {
        instance_log(instance, STATUS_ERROR, LOG_STATUS_ERROR,
                     "fmi3InstantiateCoSimulation: eventModeUsed requested, but the FMU has no event mode (hasEventMode=false)");
        instance_free(instance);
        return NULL;
    }
    return instance;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)resourcePath, (void)visible, (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    Instance *instance = instantiate(instanceName, instantiationToken, false, loggingOn, instanceEnvironment, logMessage);
    if (instance) {
        instance_unsupported(instance, "fmi3InstantiateScheduledExecution");
        instance_free(instance);
    }
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) { instance_free((Instance *)c); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined; /* CoSimulation uses a fixed-step method: no tolerance applies */
    (void)tolerance;
    INSTANCE(c, "fmi3EnterInitializationMode", MODE_INSTANTIATED);
    instance_set_time(instance, startTime);
    instance_set_stop_time(instance, stopTimeDefined, stopTime);
    instance->mode = MODE_INITIALIZATION;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    INSTANCE(c, "fmi3ExitInitializationMode", MODE_INITIALIZATION);
    const Status status = instance_exit_initialization(instance);
    if (status <= STATUS_WARNING) {
        instance->mode = instance->cosimulation ? MODE_STEP : MODE_EVENT;
    }
    return (fmi3Status)status;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    ME_INSTANCE(c, "fmi3EnterEventMode", MODE_EVENT | MODE_CONTINUOUS_TIME);
    instance->mode = MODE_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance c)
{
    INSTANCE(c, "fmi3Terminate", RUNNING | MODE_INITIALIZATION);
    instance->mode = MODE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c)
{
    INSTANCE(c, "fmi3Reset", ANY_MODE);
    instance_reset(instance);
    return fmi3OK;
}

/* ---- Getting and setting variable values ---- */

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues)
{
    INSTANCE(c, "fmi3GetFloat64", ANY_MODE);
    if (!scalar_counts(instance, "fmi3GetFloat64", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)instance_get_real(instance, valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues)
{
    INSTANCE(c, "fmi3SetFloat64", ANY_MODE);
    if (!scalar_counts(instance, "fmi3SetFloat64", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)instance_set_real(instance, valueReferences, nValueReferences, values);
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues)
{
    INSTANCE(c, "fmi3GetInt32", ANY_MODE);
    if (!scalar_counts(instance, "fmi3GetInt32", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)instance_get_integer(instance, valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int32 values[], size_t nValues)
{
    INSTANCE(c, "fmi3SetInt32", ANY_MODE);
    if (!scalar_counts(instance, "fmi3SetInt32", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)instance_set_integer(instance, valueReferences, nValueReferences, values);
}

/* The models declare Float64 and Int32 variables only: every other type has no references. */
#define NO_VARIABLES_OF_TYPE(Name, Type)                                                                         \
    fmi3Status fmi3Get##Name(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                             Type values[], size_t nValues)                                                     \
    {                                                                                                           \
        (void)values, (void)nValues;                                                                            \
        INSTANCE(c, "fmi3Get" #Name, ANY_MODE);                                                                 \
        return (fmi3Status)instance_reject_references(instance, "fmi3Get" #Name, valueReferences, nValueReferences); \
    }                                                                                                           \
    fmi3Status fmi3Set##Name(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                             const Type values[], size_t nValues)                                               \
    {                                                                                                           \
        (void)values, (void)nValues;                                                                            \
        INSTANCE(c, "fmi3Set" #Name, ANY_MODE);                                                                 \
        return (fmi3Status)instance_reject_references(instance, "fmi3Set" #Name, valueReferences, nValueReferences); \
    }

NO_VARIABLES_OF_TYPE(Float32, fmi3Float32)
NO_VARIABLES_OF_TYPE(Int8, fmi3Int8)
NO_VARIABLES_OF_TYPE(UInt8, fmi3UInt8)
NO_VARIABLES_OF_TYPE(Int16, fmi3Int16)
NO_VARIABLES_OF_TYPE(UInt16, fmi3UInt16)
NO_VARIABLES_OF_TYPE(UInt32, fmi3UInt32)
NO_VARIABLES_OF_TYPE(Int64, fmi3Int64)
NO_VARIABLES_OF_TYPE(UInt64, fmi3UInt64)
NO_VARIABLES_OF_TYPE(Boolean, fmi3Boolean)
NO_VARIABLES_OF_TYPE(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes, (void)values, (void)nValues;
    INSTANCE(c, "fmi3GetBinary", ANY_MODE);
    return (fmi3Status)instance_reject_references(instance, "fmi3GetBinary", valueReferences, nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes, (void)values, (void)nValues;
    INSTANCE(c, "fmi3SetBinary", ANY_MODE);
    return (fmi3Status)instance_reject_references(instance, "fmi3SetBinary", valueReferences, nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[])
{
    (void)values;
    INSTANCE(c, "fmi3GetClock", ANY_MODE);
    return (fmi3Status)instance_reject_references(instance, "fmi3GetClock", valueReferences, nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[])
{
    (void)values;
    INSTANCE(c, "fmi3SetClock", ANY_MODE);
    return (fmi3Status)instance_reject_references(instance, "fmi3SetClock", valueReferences, nValueReferences);
}

/* ---- Dependencies, FMU state, partial derivatives ---- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference, size_t *nDependencies)
{
    (void)valueReference, (void)nDependencies;
    INSTANCE(c, "fmi3GetNumberOfVariableDependencies", ANY_MODE);
    return (fmi3Status)instance_unsupported(instance, "fmi3GetNumberOfVariableDependencies (see ModelStructure)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    INSTANCE(c, "fmi3GetVariableDependencies", ANY_MODE);
    return (fmi3Status)instance_unsupported(instance, "fmi3GetVariableDependencies (see ModelStructure)");
}

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    INSTANCE(c, "fmi3GetFMUState", ANY_MODE);
    return (fmi3Status)instance_get_state(instance, FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState)
{
    INSTANCE(c, "fmi3SetFMUState", ANY_MODE);
    return (fmi3Status)instance_set_state(instance, FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    INSTANCE(c, "fmi3FreeFMUState", ANY_MODE);
    return (fmi3Status)instance_free_state(instance, FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size)
{
    INSTANCE(c, "fmi3SerializedFMUStateSize", ANY_MODE);
    return (fmi3Status)instance_serialized_size(instance, FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    INSTANCE(c, "fmi3SerializeFMUState", ANY_MODE);
    return (fmi3Status)instance_serialize(instance, FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size, fmi3FMUState *FMUState)
{
    INSTANCE(c, "fmi3DeserializeFMUState", ANY_MODE);
    return (fmi3Status)instance_deserialize(instance, serializedState, size, FMUState);
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity, (void)nSensitivity;
    INSTANCE(c, "fmi3GetDirectionalDerivative", ANY_MODE);
    return (fmi3Status)instance_unsupported(instance, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity, (void)nSensitivity;
    INSTANCE(c, "fmi3GetAdjointDerivative", ANY_MODE);
    return (fmi3Status)instance_unsupported(instance, "fmi3GetAdjointDerivative");
}

/* ---- Configuration mode and clocks: no structural parameters, no clocks ---- */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c)
{
    INSTANCE(c, "fmi3EnterConfigurationMode", ANY_MODE);
    return (fmi3Status)instance_unsupported(instance, "fmi3EnterConfigurationMode (no structural parameters)");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c)
{
    INSTANCE(c, "fmi3ExitConfigurationMode", ANY_MODE);
    return (fmi3Status)instance_unsupported(instance, "fmi3ExitConfigurationMode (no structural parameters)");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)intervals, (void)qualifiers;
    INSTANCE(c, "fmi3GetIntervalDecimal", ANY_MODE);
    return (fmi3Status)instance_reject_references(instance, "fmi3GetIntervalDecimal", valueReferences, nValueReferences);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
{
    (void)counters, (void)resolutions, (void)qualifiers;
    INSTANCE(c, "fmi3GetIntervalFraction", ANY_MODE);
    return (fmi3Status)instance_reject_references(instance, "fmi3GetIntervalFraction", valueReferences, nValueReferences);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                               fmi3Float64 shifts[])
{
    (void)shifts;
    INSTANCE(c, "fmi3GetShiftDecimal", ANY_MODE);
    return (fmi3Status)instance_reject_references(instance, "fmi3GetShiftDecimal", valueReferences, nValueReferences);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)counters, (void)resolutions;
    INSTANCE(c, "fmi3GetShiftFraction", ANY_MODE);
    return (fmi3Status)instance_reject_references(instance, "fmi3GetShiftFraction", valueReferences, nValueReferences);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                  const fmi3Float64 intervals[])
{
    (void)intervals;
    INSTANCE(c, "fmi3SetIntervalDecimal", ANY_MODE);
    return (fmi3Status)instance_reject_references(instance, "fmi3SetIntervalDecimal", valueReferences, nValueReferences);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)counters, (void)resolutions;
    INSTANCE(c, "fmi3SetIntervalFraction", ANY_MODE);
    return (fmi3Status)instance_reject_references(instance, "fmi3SetIntervalFraction", valueReferences, nValueReferences);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                               const fmi3Float64 shifts[])
{
    (void)shifts;
    INSTANCE(c, "fmi3SetShiftDecimal", ANY_MODE);
    return (fmi3Status)instance_reject_references(instance, "fmi3SetShiftDecimal", valueReferences, nValueReferences);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)counters, (void)resolutions;
    INSTANCE(c, "fmi3SetShiftFraction", ANY_MODE);
    return (fmi3Status)instance_reject_references(instance, "fmi3SetShiftFraction", valueReferences, nValueReferences);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c)
{
    INSTANCE(c, "fmi3EvaluateDiscreteStates", ANY_MODE);
    return (fmi3Status)instance_unsupported(instance, "fmi3EvaluateDiscreteStates (no clocked variables)");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    ME_INSTANCE(c, "fmi3UpdateDiscreteStates", MODE_EVENT);
    EventInfo info;
    const Status status = instance_event_update(instance, &info);
    *discreteStatesNeedUpdate = info.discrete_states_need_update;
    *terminateSimulation = info.terminate_simulation;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = info.values_of_continuous_states_changed;
    *nextEventTimeDefined = info.next_event_time_defined;
    *nextEventTime = info.next_event_time;
    return (fmi3Status)status;
}

/* ---- Model Exchange ---- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c)
{
    ME_INSTANCE(c, "fmi3EnterContinuousTimeMode", MODE_EVENT);
    instance->mode = MODE_CONTINUOUS_TIME;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    ME_INSTANCE(c, "fmi3CompletedIntegratorStep", MODE_CONTINUOUS_TIME);
    *enterEventMode = fmi3False; /* no step events */
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    ME_INSTANCE(c, "fmi3SetTime", MODE_EVENT | MODE_CONTINUOUS_TIME);
    return (fmi3Status)instance_set_time(instance, time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    ME_INSTANCE(c, "fmi3SetContinuousStates", MODE_EVENT | MODE_CONTINUOUS_TIME);
    return (fmi3Status)instance_set_states(instance, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[], size_t nContinuousStates)
{
    ME_INSTANCE(c, "fmi3GetContinuousStateDerivatives", ALL_BUT_INSTANTIATED);
    return (fmi3Status)instance_get_derivatives(instance, derivatives, nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    ME_INSTANCE(c, "fmi3GetEventIndicators", ALL_BUT_INSTANTIATED);
    return (fmi3Status)instance_get_event_indicators(instance, eventIndicators, nEventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    ME_INSTANCE(c, "fmi3GetContinuousStates", ALL_BUT_INSTANTIATED);
    return (fmi3Status)instance_get_states(instance, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nContinuousStates)
{
    ME_INSTANCE(c, "fmi3GetNominalsOfContinuousStates", ANY_MODE);
    return (fmi3Status)instance_get_nominals(instance, nominals, nContinuousStates);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators)
{
    INSTANCE(c, "fmi3GetNumberOfEventIndicators", ANY_MODE);
    *nEventIndicators = N_EVENT_INDICATORS;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates)
{
    INSTANCE(c, "fmi3GetNumberOfContinuousStates", ANY_MODE);
    *nContinuousStates = N_STATES;
    return fmi3OK;
}

/* ---- Co-Simulation ---- */

fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    CS_INSTANCE(c, "fmi3EnterStepMode", ANY_MODE);
    return (fmi3Status)instance_unsupported(instance, "fmi3EnterStepMode (no event mode in CoSimulation)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)valueReferences, (void)nValueReferences, (void)orders, (void)values, (void)nValues;
    CS_INSTANCE(c, "fmi3GetOutputDerivatives", ANY_MODE);
    return (fmi3Status)instance_unsupported(instance, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    CS_INSTANCE(c, "fmi3DoStep", MODE_STEP);
    const Status status = instance_do_step(instance, currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = instance->data.time;
    return (fmi3Status)status;
}

/* ---- Scheduled Execution ---- */

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference, fmi3Float64 activationTime)
{
    (void)clockReference, (void)activationTime;
    INSTANCE(c, "fmi3ActivateModelPartition", ANY_MODE);
    return (fmi3Status)instance_unsupported(instance, "fmi3ActivateModelPartition");
}
