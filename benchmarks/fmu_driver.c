/* A minimal FMI 2.0 Co-Simulation host for the FMU's binary: no importer overhead. Portable C:
 * it loads the binary with dlopen, or LoadLibrary where compiled for Windows (tests/test_fmu_platforms.py
 * runs it under wine against the win64 binary).
 *
 *   fmu_driver BINARY GUID loop H T_END REPEATS SHAPE INPUT BASE AMPLITUDE [INPUTS OUTPUTS]
 *                                                 the loop as importers run it: every step sets
 *                                                 input INPUT (0 pressure, 1 matrix, 2 fiber field)
 *                                                 to BASE + AMPLITUDE shape(t) (SHAPE: held, step at
 *                                                 t = 0.5 s, sine at 2 Hz, ramp from 0 to 1 at T_END),
 *                                                 calls doStep and reads all six outputs; with
 *                                                 INPUTS and OUTPUTS (the sheet rung's FMU: one
 *                                                 field input per zone and field) the model's counts,
 *                                                 and INPUT -1 sets every input after the pressure to
 *                                                 its start value times BASE + AMPLITUDE shape(t)
 *   fmu_driver BINARY GUID random CALLS SEED      a long random call sequence (valid and
 *                                                 invalid calls), for valgrind
 *
 * Prints one line of key=value pairs; exit status 0 when every valid call
 * succeeded and every invalid call was refused.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

#ifdef _WIN32
#include <windows.h>
typedef HMODULE library;
static library open_library(const char* path) { return LoadLibraryA(path); }
static void* symbol(library lib, const char* name) { return (void*)GetProcAddress(lib, name); }
static void close_library(library lib) { FreeLibrary(lib); }
static const char* library_error(void) { return "LoadLibrary failed"; }
static double now(void) {
    LARGE_INTEGER frequency, count;
    QueryPerformanceFrequency(&frequency);
    QueryPerformanceCounter(&count);
    return (double)count.QuadPart / (double)frequency.QuadPart;
}
static double cpu_now(void) { return now(); } /* no thread CPU clock used here: the wall clock */
#else
#include <dlfcn.h>
typedef void* library;
static library open_library(const char* path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void* symbol(library lib, const char* name) { return dlsym(lib, name); }
static void close_library(library lib) { dlclose(lib); }
static const char* library_error(void) { return dlerror(); }
static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}
/* The thread's CPU time: what a step costs without the time other processes took the core from it
 * (a shared machine's preemption inflates the wall clock only). */
static double cpu_now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}
#endif

#define LOAD(name)                                                            \
    name##TYPE* name = (name##TYPE*)symbol(lib, #name);                       \
    if (name == NULL) {                                                       \
        fprintf(stderr, "missing symbol %s\n", #name);                        \
        return 2;                                                             \
    }

static long logged = 0, refusals = 0;
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env, (void)name, (void)category;
    logged++;
    if (getenv("FMU_DRIVER_VERBOSE") && status >= fmi2Error) {
        va_list args;
        va_start(args, message);
        fprintf(stderr, "[%s] ", name);
        vfprintf(stderr, message, args);
        fputc('\n', stderr);
        va_end(args);
    }
}

static int failures = 0;
/* Count a failed expectation and say which one (line) on stderr. */
#define EXPECT(ok) expect((ok), __LINE__)
static void expect(int ok, int line) {
    if (!ok) {
        failures++;
        fprintf(stderr, "expectation failed at line %d\n", line);
    }
}

static double shape(const char* kind, double t, double t_end) {
    if (strcmp(kind, "step") == 0) return t >= 0.5 ? 1.0 : 0.0;
    if (strcmp(kind, "sine") == 0) return sin(2.0 * 3.141592653589793 * 2.0 * t);
    if (strcmp(kind, "ramp") == 0) return t / t_end;
    return 0.0; /* held */
}

static int compare(const void* a, const void* b) {
    double x = *(const double*)a, y = *(const double*)b;
    return (x > y) - (x < y);
}

static unsigned long long rng_state = 88172645463325252ULL;
static double uniform(void) { /* xorshift64 */
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (rng_state >> 11) * (1.0 / 9007199254740992.0);
}

int main(int argc, char** argv) {
    if (argc < 5) {
        fprintf(stderr, "usage: %s BINARY GUID loop H T_END REPEATS SHAPE INPUT BASE AMPLITUDE [INPUTS OUTPUTS] | random "
                "CALLS SEED\n", argv[0]);
        return 2;
    }
    library lib = open_library(argv[1]);
    if (lib == NULL) {
        fprintf(stderr, "%s: %s\n", argv[1], library_error());
        return 2;
    }
    LOAD(fmi2Instantiate) LOAD(fmi2FreeInstance) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2GetReal) LOAD(fmi2SetReal) LOAD(fmi2Reset)
    LOAD(fmi2Terminate) LOAD(fmi2GetFMUstate) LOAD(fmi2SetFMUstate) LOAD(fmi2FreeFMUstate)
    LOAD(fmi2SerializedFMUstateSize) LOAD(fmi2SerializeFMUstate) LOAD(fmi2DeSerializeFMUstate)
    LOAD(fmi2GetRealStatus) LOAD(fmi2GetDirectionalDerivative)
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    enum { MAX_IO = 10 }; /* value references: inputs from 1, outputs from 11 (fmu/interface.py) */
    const fmi2ValueReference outputs[MAX_IO] = {11, 12, 13, 14, 15, 16, 17, 18, 19, 20},
                             inputs[MAX_IO] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
    double y[MAX_IO];
    int n_outputs = 6;

    if (strcmp(argv[3], "loop") == 0 && (argc == 11 || argc == 13)) {
        double h = atof(argv[4]), t_end = atof(argv[5]), base = atof(argv[9]), amplitude = atof(argv[10]);
        long repeats = atol(argv[6]), steps = lround(t_end / h);
        const char* kind = argv[7];
        int n_inputs = argc == 13 ? atoi(argv[11]) : 3, scaled = atoi(argv[8]) < 0;
        if (argc == 13) n_outputs = atoi(argv[12]);
        if (n_inputs < 2 || n_inputs > MAX_IO || n_outputs < 1 || n_outputs > MAX_IO) return 2;
        /* the inputs set every step: INPUT, or (scaled) every one after the pressure */
        const fmi2ValueReference* input = scaled ? inputs + 1 : inputs + atoi(argv[8]);
        int n_set = scaled ? n_inputs - 1 : 1;
        double start_values[MAX_IO], u[MAX_IO];
        int held = strcmp(kind, "held") == 0;
        /* per step and repeat: the whole step (set, doStep, read) and the read alone */
        double *whole = malloc(sizeof(double) * steps * repeats), *read = malloc(sizeof(double) * steps * repeats);
        double *per_step = malloc(sizeof(double) * repeats), *worst = malloc(sizeof(double) * steps);
        double *cpu = malloc(sizeof(double) * steps * repeats), *cpu_worst = malloc(sizeof(double) * steps);
        size_t state_bytes = 0;
        for (long r = 0; r < repeats; ++r) {
            fmi2Component c = fmi2Instantiate("loop", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
            if (c == NULL) return 2;
            fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
            fmi2EnterInitializationMode(c);
            if (fmi2ExitInitializationMode(c) != fmi2OK) return 3;
            if (fmi2GetReal(c, input, n_set, start_values) != fmi2OK) return 3;
            for (int i = 0; i < n_set; ++i) u[i] = scaled ? start_values[i] * base : base;
            if (!held && fmi2SetReal(c, input, n_set, u) != fmi2OK) return 3;
            fmi2GetReal(c, outputs, n_outputs, y); /* the initial equilibrium is lazy: solve it before the clock starts */
            double start = now();
            for (long k = 0; k < steps; ++k) {
                double t = k * h, c0 = cpu_now(), t0 = now(), level = base + amplitude * shape(kind, t, t_end);
                for (int i = 0; i < n_set; ++i) u[i] = scaled ? start_values[i] * level : level;
                if (!held && fmi2SetReal(c, input, n_set, u) != fmi2OK) return 3;
                if (fmi2DoStep(c, t, h, fmi2True) != fmi2OK) return 3;
                double t1 = now();
                if (fmi2GetReal(c, outputs, n_outputs, y) != fmi2OK) return 3;
                double t2 = now();
                cpu[k * repeats + r] = cpu_now() - c0;
                whole[k * repeats + r] = t2 - t0;
                read[k * repeats + r] = t2 - t1;
            }
            per_step[r] = (now() - start) / steps;
            if (r == repeats - 1) { /* the size of an FMU state at the end, serialized */
                fmi2FMUstate state = NULL;
                if (fmi2GetFMUstate(c, &state) != fmi2OK || fmi2SerializedFMUstateSize(c, state, &state_bytes) != fmi2OK)
                    return 3;
                fmi2FreeFMUstate(c, &state);
            }
            fmi2FreeInstance(c);
        }
        long worst_at = 0; /* the worst step's index, before sorting */
        double worst_later = 0.0; /* the worst after the first step, which starts the viscous response */
        for (long k = 0; k < steps; ++k) { /* a step's cost: its median over the repeats (the host's noise out) */
            qsort(whole + k * repeats, repeats, sizeof(double), compare);
            worst[k] = whole[k * repeats + repeats / 2];
            if (worst[k] > worst[worst_at]) worst_at = k;
            if (k > 0 && worst[k] > worst_later) worst_later = worst[k];
            qsort(cpu + k * repeats, repeats, sizeof(double), compare);
            cpu_worst[k] = cpu[k * repeats + repeats / 2];
        }
        double cpu_mean = 0.0;
        for (long k = 0; k < steps; ++k) cpu_mean += cpu_worst[k] / steps;
        qsort(cpu_worst, steps, sizeof(double), compare);
        qsort(read, steps * repeats, sizeof(double), compare);
        qsort(per_step, repeats, sizeof(double), compare);
        double worst_at_s = worst_at * h, mean = 0.0;
        for (long k = 0; k < steps; ++k) mean += worst[k] / steps;
        qsort(worst, steps, sizeof(double), compare);
        /* the steps' costs (each its median over the repeats): mean, median, 99th percentile, worst;
         * and the wall time per step of a whole run (its median over the repeats), the noise in */
        printf("mean_step_s=%.6g median_step_s=%.6g p99_step_s=%.6g worst_step_s=%.6g worst_at_s=%.6g "
               "worst_after_first_s=%.6g wall_step_s=%.6g median_read_s=%.6g state_bytes=%zu", mean, worst[steps / 2],
               worst[(long)(0.99 * (steps - 1))], worst[steps - 1], worst_at_s, worst_later, per_step[repeats / 2],
               read[steps * repeats / 2], state_bytes);
        /* the same of the thread's CPU time per step */
        printf(" cpu_mean_step_s=%.6g cpu_median_step_s=%.6g cpu_p99_step_s=%.6g cpu_worst_step_s=%.6g", cpu_mean,
               cpu_worst[steps / 2], cpu_worst[(long)(0.99 * (steps - 1))], cpu_worst[steps - 1]);
        if (argc == 11) /* the 1D rungs' outputs (fmu/interface.py) */
            printf(" peak_deflection_m=%.17g volume_m3=%.17g min_principal_stress_Pa=%.17g pullin_margin=%.17g", y[0],
                   y[1], y[4], y[5]);
        for (int i = 0; i < n_outputs; ++i) printf(" y%d=%.17g", i, y[i]);
        printf("\n");
        free(whole), free(read), free(per_step), free(worst), free(cpu), free(cpu_worst);
        return 0;
    }
    if (strcmp(argv[3], "random") == 0 && argc == 6) {
        long calls = atol(argv[4]);
        rng_state += (unsigned long long)atol(argv[5]);
        fmi2Component c = fmi2Instantiate("random", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2True);
        fmi2Component other = fmi2Instantiate("other", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
        if (c == NULL || other == NULL) return 2;
        fmi2FMUstate saved = NULL;
        double t = 0.0, t_other = 0.0;
        int running = 0;
        for (long k = 0; k < calls; ++k) {
            double u = uniform();
            if (!running) {
                fmi2SetupExperiment(c, fmi2True, 1e-6, 0.0, fmi2False, 0.0);
                fmi2EnterInitializationMode(c);
                EXPECT(fmi2ExitInitializationMode(c) == fmi2OK);
                running = 1;
                t = 0.0;
            } else if (u < 0.30) {
                int valid = uniform() < 0.9;
                double h = valid ? 1e-4 + 0.02 * uniform() : -0.01;
                fmi2FMUstate before = NULL;
                static int dumped = 0;
                const char* dump = dumped ? NULL : getenv("FMU_DRIVER_DUMP");
                if (dump) fmi2GetFMUstate(c, &before);
                fmi2Status s = fmi2DoStep(c, t, h, fmi2False);
                if (dump && valid && s != fmi2OK) { /* keep the state that failed, to replay it */
                    size_t size;
                    fmi2SerializedFMUstateSize(c, before, &size);
                    char* bytes = malloc(size);
                    fmi2SerializeFMUstate(c, before, bytes, size);
                    FILE* f = fopen(dump, "wb");
                    fwrite(bytes, 1, size, f);
                    fclose(f);
                    free(bytes);
                    fprintf(stderr, "dumped the state before the failed step (t = %.17g, h = %.17g) to %s\n", t, h, dump);
                    dumped = 1;
                }
                if (before) fmi2FreeFMUstate(c, &before);
                if (valid && s != fmi2OK) { /* the physics refused (a limit point): Discard, the state kept */
                    double last = -1.0;
                    refusals++;
                    EXPECT(s == fmi2Discard);
                    EXPECT(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &last) == fmi2OK && last == t);
                    if (uniform() < 0.5) { /* go on from there (the next inputs may be possible), or end the run */
                        EXPECT(fmi2Terminate(c) == fmi2OK);
                        EXPECT(fmi2Reset(c) == fmi2OK);
                        running = 0;
                    }
                    continue;
                }
                EXPECT(valid == (s == fmi2OK));
                if (valid) t += h;
            } else if (u < 0.50) {
                double value[3] = {60.0 + 80.0 * uniform(), 4e6 * uniform(), 12e6 * uniform()};
                if (uniform() < 0.1) value[(int)(3 * uniform()) % 3] = uniform() < 0.5 ? NAN : -1.0 / 0.0;
                fmi2Status s = fmi2SetReal(c, inputs, 3, value);
                EXPECT((isfinite(value[0]) && isfinite(value[1]) && isfinite(value[2])) == (s == fmi2OK));
            } else if (u < 0.65) {
                int invalid = uniform() < 0.1;
                fmi2ValueReference vr[2] = {outputs[(int)(6 * uniform()) % 6], invalid ? 4242 : 11};
                fmi2Status s = fmi2GetReal(c, vr, 2, y);
                if (!invalid && s != fmi2OK) { /* applying the new inputs met a limit point: Discard */
                    refusals++;
                    EXPECT(s == fmi2Discard);
                    continue;
                }
                EXPECT(invalid != (s == fmi2OK));
            } else if (u < 0.70) { /* d(outputs)/d(inputs); the margin has no derivative */
                int invalid = uniform() < 0.2;
                fmi2ValueReference unknown[2] = {11, invalid ? 16 : 14}, known[1] = {1 + (int)(3 * uniform()) % 3};
                double seed[1] = {1.0}, sensitivity[2];
                fmi2Status s = fmi2GetDirectionalDerivative(c, unknown, 2, known, 1, seed, sensitivity);
                if (!invalid && s != fmi2OK) { /* applying new inputs met a limit point: Discard */
                    refusals++;
                    EXPECT(s == fmi2Discard);
                    continue;
                }
                EXPECT(invalid != (s == fmi2OK));
            } else if (u < 0.75) {
                EXPECT(fmi2GetFMUstate(c, &saved) == fmi2OK);
            } else if (u < 0.80 && saved != NULL) { /* roll back, through a serialized copy */
                size_t size;
                EXPECT(fmi2SerializedFMUstateSize(c, saved, &size) == fmi2OK);
                char* bytes = malloc(size);
                EXPECT(fmi2SerializeFMUstate(c, saved, bytes, size) == fmi2OK);
                fmi2FMUstate copy = NULL, bad = NULL;
                EXPECT(fmi2DeSerializeFMUstate(c, bytes, size, &copy) == fmi2OK);
                EXPECT(fmi2SetFMUstate(c, copy) == fmi2OK);
                EXPECT(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &t) == fmi2OK);
                bytes[0] ^= 0x5a; /* a corrupted state must be refused */
                EXPECT(fmi2DeSerializeFMUstate(c, bytes, size, &bad) != fmi2OK);
                fmi2FreeFMUstate(c, &copy);
                if (bad != NULL) fmi2FreeFMUstate(c, &bad);
                free(bytes);
            } else if (u < 0.90) {
                if (t_other == 0.0) {
                    fmi2SetupExperiment(other, fmi2False, 0.0, 0.0, fmi2False, 0.0);
                    fmi2EnterInitializationMode(other);
                    EXPECT(fmi2ExitInitializationMode(other) == fmi2OK);
                }
                EXPECT(fmi2DoStep(other, t_other, 1e-3, fmi2True) == fmi2OK);
                t_other += 1e-3;
            } else if (u < 0.95) {
                EXPECT(fmi2Terminate(c) == fmi2OK);
                EXPECT(fmi2Reset(c) == fmi2OK);
                running = 0;
            } else {
                /* wrong time: must be refused */
                EXPECT(fmi2DoStep(c, t + 1.0, 1e-3, fmi2False) != fmi2OK);
            }
        }
        if (saved != NULL) fmi2FreeFMUstate(c, &saved);
        fmi2FreeInstance(c);
        fmi2FreeInstance(other);
        close_library(lib);
        printf("calls=%ld failures=%d physical_refusals=%ld logged=%ld\n", calls, failures, refusals, logged);
        return failures == 0 ? 0 : 1;
    }
    fprintf(stderr, "unknown mode %s\n", argv[3]);
    return 2;
}
