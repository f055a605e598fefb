/* A null FMI 2.0 co-simulation binary for benchmarking a master alone.
 *
 * Built by benchmarks/run.py into copies of the pass-through FMUs (same model descriptions):
 * every call returns at once, getters answer zeros. The time a master spends stepping these
 * is its own overhead, with no FMU cost inside it.
 */
#include <stdlib.h>
#include "fmi2Functions.h"

#define UNUSED(x) (void)(x)

typedef struct { int instantiated; } Null;

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    UNUSED(c); UNUSED(on); UNUSED(n); UNUSED(cat);
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions* functions,
                              fmi2Boolean visible, fmi2Boolean logging) {
    UNUSED(name); UNUSED(type); UNUSED(guid); UNUSED(resources); UNUSED(functions);
    UNUSED(visible); UNUSED(logging);
    Null* null = calloc(1, sizeof(Null));
    if (null) null->instantiated = 1;
    return null;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                               fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop) {
    UNUSED(c); UNUSED(tolerance_defined); UNUSED(tolerance); UNUSED(start); UNUSED(stop_defined);
    UNUSED(stop);
    return fmi2OK;
}

#define NO_ARGS(name) fmi2Status name(fmi2Component c) { UNUSED(c); return fmi2OK; }
NO_ARGS(fmi2EnterInitializationMode)
NO_ARGS(fmi2ExitInitializationMode)
NO_ARGS(fmi2Terminate)
NO_ARGS(fmi2Reset)
NO_ARGS(fmi2EnterEventMode)
NO_ARGS(fmi2EnterContinuousTimeMode)
NO_ARGS(fmi2CancelStep)

#define GETTER(name, type, zero)                                                         \
    fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t n, type v[]) { \
        UNUSED(c); UNUSED(vr);                                                           \
        for (size_t i = 0; i < n; i++) v[i] = zero;                                      \
        return fmi2OK;                                                                   \
    }
GETTER(fmi2GetReal, fmi2Real, 0.0)
GETTER(fmi2GetInteger, fmi2Integer, 0)
GETTER(fmi2GetBoolean, fmi2Boolean, fmi2False)
GETTER(fmi2GetString, fmi2String, "")

#define SETTER(name, type)                                                                     \
    fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t n, const type v[]) { \
        UNUSED(c); UNUSED(vr); UNUSED(n); UNUSED(v);                                           \
        return fmi2OK;                                                                         \
    }
SETTER(fmi2SetReal, fmi2Real)
SETTER(fmi2SetInteger, fmi2Integer)
SETTER(fmi2SetBoolean, fmi2Boolean)
SETTER(fmi2SetString, fmi2String)

/* no FMU state: the model descriptions' canGetAndSetFMUstate is not used by the benchmark */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) { UNUSED(c); UNUSED(s); return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { UNUSED(c); UNUSED(s); return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s) { UNUSED(c); UNUSED(s); return fmi2OK; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* size) {
    UNUSED(c); UNUSED(s); UNUSED(size);
    return fmi2Error;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size) {
    UNUSED(c); UNUSED(s); UNUSED(b); UNUSED(size);
    return fmi2Error;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size,
                                   fmi2FMUstate* s) {
    UNUSED(c); UNUSED(b); UNUSED(size); UNUSED(s);
    return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real du[], fmi2Real dz[]) {
    UNUSED(c); UNUSED(u); UNUSED(nu); UNUSED(z); UNUSED(nz); UNUSED(du); UNUSED(dz);
    return fmi2Error;
}

/* model exchange: declared by the standard's header, never called on a co-simulation FMU */
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo* info) {
    UNUSED(c); UNUSED(info);
    return fmi2Error;
}
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean no_set_state,
                                       fmi2Boolean* enter_event, fmi2Boolean* terminate) {
    UNUSED(c); UNUSED(no_set_state); UNUSED(enter_event); UNUSED(terminate);
    return fmi2Error;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { UNUSED(c); UNUSED(t); return fmi2Error; }
#define ME_VECTOR(name, qualifier)                                      \
    fmi2Status name(fmi2Component c, qualifier fmi2Real x[], size_t n) { \
        UNUSED(c); UNUSED(x); UNUSED(n);                                \
        return fmi2Error;                                               \
    }
ME_VECTOR(fmi2SetContinuousStates, const)
ME_VECTOR(fmi2GetDerivatives, )
ME_VECTOR(fmi2GetEventIndicators, )
ME_VECTOR(fmi2GetContinuousStates, )
ME_VECTOR(fmi2GetNominalsOfContinuousStates, )

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) {
    UNUSED(c); UNUSED(vr); UNUSED(n); UNUSED(order); UNUSED(v);
    return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) {
    UNUSED(c); UNUSED(vr); UNUSED(n); UNUSED(order); UNUSED(v);
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set_state) {
    UNUSED(c); UNUSED(t); UNUSED(h); UNUSED(no_set_state);
    return fmi2OK;
}

#define STATUS_GETTER(name, type)                                                 \
    fmi2Status name(fmi2Component c, const fmi2StatusKind s, type* v) {           \
        UNUSED(c); UNUSED(s); UNUSED(v);                                          \
        return fmi2Discard;                                                       \
    }
STATUS_GETTER(fmi2GetStatus, fmi2Status)
STATUS_GETTER(fmi2GetRealStatus, fmi2Real)
STATUS_GETTER(fmi2GetIntegerStatus, fmi2Integer)
STATUS_GETTER(fmi2GetBooleanStatus, fmi2Boolean)
STATUS_GETTER(fmi2GetStringStatus, fmi2String)
