/* A minimal FMI 2.0 Co-Simulation host for the supply FMU's binary, for valgrind
 * (tests/test_system.py): two instances, steps with the inputs changing, refused
 * calls, FMU states saved, serialized, restored and freed, a reset, and the end.
 *
 *   supply_driver BINARY GUID STEPS
 *
 * Exit status 0 when every valid call succeeded and every invalid one was refused.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

#define LOAD(name)                                         \
    name##TYPE* name = (name##TYPE*)dlsym(lib, #name);     \
    if (name == NULL) {                                    \
        fprintf(stderr, "missing symbol %s\n", #name);     \
        return 2;                                          \
    }

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...) {
    (void)e, (void)n, (void)s, (void)c, (void)m;
}

static int failures = 0;
#define EXPECT(ok)                                                           \
    do {                                                                     \
        if (!(ok)) failures++, fprintf(stderr, "failed at line %d\n", __LINE__); \
    } while (0)

int main(int argc, char** argv) {
    if (argc != 4) return 2;
    void* lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) return 2;
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetReal) LOAD(fmi2GetReal) LOAD(fmi2DoStep) LOAD(fmi2GetFMUstate)
    LOAD(fmi2SetFMUstate) LOAD(fmi2FreeFMUstate) LOAD(fmi2SerializedFMUstateSize) LOAD(fmi2SerializeFMUstate)
    LOAD(fmi2DeSerializeFMUstate) LOAD(fmi2Reset) LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)
    LOAD(fmi2GetDirectionalDerivative)
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    long steps = atol(argv[3]);
    fmi2Component c[2];
    for (int k = 0; k < 2; ++k) {
        c[k] = fmi2Instantiate(k ? "b" : "a", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
        EXPECT(c[k] != NULL);
        EXPECT(fmi2SetupExperiment(c[k], fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
        EXPECT(fmi2EnterInitializationMode(c[k]) == fmi2OK);
        EXPECT(fmi2ExitInitializationMode(c[k]) == fmi2OK);
    }
    const fmi2ValueReference volume = 1, source = 2, valve = 3, pressure = 11, flow = 12, bad = 4242;
    fmi2FMUstate saved = NULL;
    for (long j = 0; j < steps; ++j) {
        double t = 1e-3 * j, v[3] = {1e-7 * (1.0 + sin(0.01 * j)), 100.0 + 100.0 * (j % 300 > 150), (j % 500) > 80},
               y[2];
        fmi2ValueReference in[3] = {volume, source, valve}, out[2] = {pressure, flow};
        for (int k = 0; k < 2; ++k) {
            EXPECT(fmi2SetReal(c[k], in, 3, v) == fmi2OK);
            EXPECT(fmi2DoStep(c[k], t, 1e-3, fmi2True) == fmi2OK);
            EXPECT(fmi2GetReal(c[k], out, 2, y) == fmi2OK && isfinite(y[0]) && isfinite(y[1]));
        }
        double nan = NAN, d;
        EXPECT(fmi2SetReal(c[0], &valve, 1, &nan) == fmi2Error);
        EXPECT(fmi2GetReal(c[0], &bad, 1, &d) == fmi2Error);
        double seed = 1.0;
        EXPECT(fmi2GetDirectionalDerivative(c[1], &pressure, 1, &volume, 1, &seed, &d) == fmi2OK && d < 0.0);
        if (j % 97 == 0) {
            EXPECT(fmi2GetFMUstate(c[0], &saved) == fmi2OK);
            size_t size = 0;
            EXPECT(fmi2SerializedFMUstateSize(c[0], saved, &size) == fmi2OK);
            char* bytes = malloc(size);
            EXPECT(fmi2SerializeFMUstate(c[0], saved, bytes, size) == fmi2OK);
            fmi2FMUstate copy = NULL;
            EXPECT(fmi2DeSerializeFMUstate(c[0], bytes, size, &copy) == fmi2OK);
            EXPECT(fmi2SetFMUstate(c[0], copy) == fmi2OK);
            EXPECT(fmi2FreeFMUstate(c[0], &copy) == fmi2OK);
            free(bytes);
        }
    }
    EXPECT(fmi2FreeFMUstate(c[0], &saved) == fmi2OK);
    EXPECT(fmi2Reset(c[1]) == fmi2OK);
    EXPECT(fmi2DoStep(c[1], 0.0, 1e-3, fmi2True) == fmi2Error); /* not initialized after the reset */
    EXPECT(fmi2Terminate(c[0]) == fmi2OK);
    for (int k = 0; k < 2; ++k) fmi2FreeInstance(c[k]);
    dlclose(lib);
    printf("failures=%d\n", failures);
    return failures ? 1 : 0;
}
