/* A minimal FMI 2.0 co-simulation importer in C, built for each platform the
 * FMU carries (mingw for Windows, gcc for Linux x86-64 and aarch64). It loads
 * the binary with LoadLibrary or dlopen and runs one lifecycle:
 *
 *   fmu_host LIBRARY OUT_DIR DOF VR_DOF VR_M VR_FN VR_F VR_OUTPUTS [STATE_IN]
 *
 * instantiate, setup (tolerance 1e-6), initialise with the full, dirty load
 * case (m_conveyor = 591, F_N = 5886, f = 4250/5886) and model DOF, 4000 steps
 * of 1e-3 s. It writes OUT_DIR/trajectory.txt (the outputs VR_OUTPUTS, a
 * comma-separated list, after every step, as hexadecimal IEEE bits) and
 * OUT_DIR/state.bin (the state serialized at t = 2 s). It checks itself that
 * restoring the saved state (fmi2SetFMUstate) and the deserialized bytes each
 * repeat the second half bit for bit. With STATE_IN (a state serialized by
 * another binary at t = 2 s) a second instance continues from it and writes
 * OUT_DIR/continued.txt. Exit status 0 only if every call answered fmi2OK.
 *
 *   fmu_host LIBRARY panic
 *
 * calls the test export shellConveyorTestPanic, which panics inside the
 * panic boundary: it must answer fmi2Fatal, and the instance must refuse
 * further calls with fmi2Error instead of crashing. */
#define __USE_MINGW_ANSI_STDIO 1
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#define WIN32_LEAN_AND_MEAN
#include <windows.h>
typedef HMODULE library_t;
static library_t open_library(const char *path) { return LoadLibraryA(path); }
static void *symbol(library_t lib, const char *name) { return (void *)GetProcAddress(lib, name); }
static void close_library(library_t lib) { FreeLibrary(lib); }
#else
#include <dlfcn.h>
typedef void *library_t;
static library_t open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(library_t lib, const char *name) { return dlsym(lib, name); }
static void close_library(library_t lib) { dlclose(lib); }
#endif

/* The FMI 2.0 types this host needs (fmi2TypesPlatform.h, fmi2FunctionTypes.h). */
typedef void *fmi2Component;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Boolean;
typedef unsigned char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate)(const char *, fmi2Type, const char *, const char *,
                                     const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef void (*FreeInstance)(fmi2Component);
typedef fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, double, double, fmi2Boolean, double);
typedef fmi2Status (*Component)(fmi2Component);
typedef fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference *, size_t, const double *);
typedef fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference *, size_t, double *);
typedef fmi2Status (*SetInteger)(fmi2Component, const fmi2ValueReference *, size_t, const int *);
typedef fmi2Status (*DoStep)(fmi2Component, double, double, fmi2Boolean);
typedef fmi2Status (*GetState)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*SetState)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*FreeState)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*StateSize)(fmi2Component, fmi2FMUstate, size_t *);
typedef fmi2Status (*Serialize)(fmi2Component, fmi2FMUstate, fmi2Byte *, size_t);
typedef fmi2Status (*Deserialize)(fmi2Component, const fmi2Byte *, size_t, fmi2FMUstate *);

static struct {
    Instantiate instantiate;
    FreeInstance free_instance;
    SetupExperiment setup;
    Component enter_init, exit_init, terminate;
    SetReal set_real;
    GetReal get_real;
    SetInteger set_integer;
    DoStep do_step;
    GetState get_state;
    SetState set_state;
    FreeState free_state;
    StateSize state_size;
    Serialize serialize;
    Deserialize deserialize;
} fmi;

#define STEPS 4000
#define HALF (STEPS / 2)
#define H 1e-3
#define MAX_OUTPUTS 64

static const char *guid;
static unsigned n_out;
static fmi2ValueReference vr_out[MAX_OUTPUTS];
static fmi2ValueReference vr_dof, vr_m, vr_fn, vr_f;
static int dof;

static void logger(void *env, const char *name, fmi2Status status, const char *category, const char *format, ...) {
    (void)env;
    va_list args;
    va_start(args, format);
    fprintf(stderr, "[%s %d %s] ", name, (int)status, category);
    vfprintf(stderr, format, args);
    fputc('\n', stderr);
    va_end(args);
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void fail(const char *what) {
    fprintf(stderr, "fmu_host: %s\n", what);
    exit(1);
}

static void check(fmi2Status status, const char *what) {
    if (status != fmi2OK) {
        fprintf(stderr, "fmu_host: %s answered %d\n", what, (int)status);
        exit(1);
    }
}

static void *need(library_t lib, const char *name) {
    void *f = symbol(lib, name);
    if (!f) {
        fprintf(stderr, "fmu_host: %s is not exported\n", name);
        exit(1);
    }
    return f;
}

static void bind_functions(library_t lib) {
    fmi.instantiate = (Instantiate)need(lib, "fmi2Instantiate");
    fmi.free_instance = (FreeInstance)need(lib, "fmi2FreeInstance");
    fmi.setup = (SetupExperiment)need(lib, "fmi2SetupExperiment");
    fmi.enter_init = (Component)need(lib, "fmi2EnterInitializationMode");
    fmi.exit_init = (Component)need(lib, "fmi2ExitInitializationMode");
    fmi.terminate = (Component)need(lib, "fmi2Terminate");
    fmi.set_real = (SetReal)need(lib, "fmi2SetReal");
    fmi.get_real = (GetReal)need(lib, "fmi2GetReal");
    fmi.set_integer = (SetInteger)need(lib, "fmi2SetInteger");
    fmi.do_step = (DoStep)need(lib, "fmi2DoStep");
    fmi.get_state = (GetState)need(lib, "fmi2GetFMUstate");
    fmi.set_state = (SetState)need(lib, "fmi2SetFMUstate");
    fmi.free_state = (FreeState)need(lib, "fmi2FreeFMUstate");
    fmi.state_size = (StateSize)need(lib, "fmi2SerializedFMUstateSize");
    fmi.serialize = (Serialize)need(lib, "fmi2SerializeFMUstate");
    fmi.deserialize = (Deserialize)need(lib, "fmi2DeSerializeFMUstate");
}

/* Instantiated and initialised; the full, dirty case for `dof`. */
static fmi2Component initialised(const char *name) {
    fmi2Component c = fmi.instantiate(name, fmi2CoSimulation, guid, NULL, &callbacks, 0, 0);
    if (!c) fail("fmi2Instantiate returned NULL");
    check(fmi.setup(c, 1, 1e-6, 0.0, 0, 0.0), "fmi2SetupExperiment");
    check(fmi.enter_init(c), "fmi2EnterInitializationMode");
    const double m = 591.0, fn = 5886.0, f = 4250.0 / 5886.0;
    check(fmi.set_real(c, &vr_m, 1, &m), "fmi2SetReal m_conveyor");
    check(fmi.set_real(c, &vr_fn, 1, &fn), "fmi2SetReal F_N");
    check(fmi.set_real(c, &vr_f, 1, &f), "fmi2SetReal f");
    check(fmi.set_integer(c, &vr_dof, 1, &dof), "fmi2SetInteger dof");
    check(fmi.exit_init(c), "fmi2ExitInitializationMode");
    return c;
}

/* Steps from step index `from` to `to`, keeping the outputs after each. */
static void run(fmi2Component c, int from, int to, double (*outputs)[MAX_OUTPUTS]) {
    for (int k = from; k < to; k++) {
        check(fmi.do_step(c, k * H, H, 1), "fmi2DoStep");
        check(fmi.get_real(c, vr_out, n_out, outputs[k]), "fmi2GetReal");
    }
}

static void write_rows(const char *path, double (*outputs)[MAX_OUTPUTS], int from, int to) {
    FILE *file = fopen(path, "w");
    if (!file) fail("cannot write the outputs");
    for (int k = from; k < to; k++) {
        for (unsigned i = 0; i < n_out; i++) {
            uint64_t bits;
            memcpy(&bits, &outputs[k][i], sizeof bits);
            fprintf(file, i ? " %016llx" : "%016llx", (unsigned long long)bits);
        }
        fputc('\n', file);
    }
    fclose(file);
}

static void same_second_half(double (*a)[MAX_OUTPUTS], double (*b)[MAX_OUTPUTS], const char *what) {
    for (int k = HALF; k < STEPS; k++)
        if (memcmp(a[k], b[k], n_out * sizeof(double)) != 0) {
            fprintf(stderr, "fmu_host: %s differs at step %d\n", what, k);
            exit(1);
        }
}

static char *joined(const char *dir, const char *file) {
    char *path = malloc(strlen(dir) + strlen(file) + 2);
    sprintf(path, "%s/%s", dir, file);
    return path;
}

static int panic_probe(library_t lib) {
    typedef fmi2Status (*Probe)(fmi2Component);
    Probe probe = (Probe)need(lib, "shellConveyorTestPanic");
    fmi2Component c = fmi.instantiate("panic", fmi2CoSimulation, guid, NULL, &callbacks, 0, 0);
    if (!c) fail("fmi2Instantiate returned NULL");
    fmi2Status status = probe(c);
    if (status != fmi2Fatal) {
        fprintf(stderr, "fmu_host: the panicking call answered %d, not fmi2Fatal\n", (int)status);
        return 1;
    }
    status = fmi.setup(c, 0, 0.0, 0.0, 0, 0.0);
    if (status != fmi2Error) {
        fprintf(stderr, "fmu_host: a call after the panic answered %d, not fmi2Error\n", (int)status);
        return 1;
    }
    fmi.free_instance(c);
    printf("panic contained: fmi2Fatal, then fmi2Error\n");
    return 0;
}

int main(int argc, char **argv) {
    guid = getenv("SHELL_CONVEYOR_GUID");
    if (!guid) fail("set SHELL_CONVEYOR_GUID to the model description's guid");
    library_t lib = argc > 1 ? open_library(argv[1]) : NULL;
    if (!lib) fail("usage: fmu_host LIBRARY (OUT_DIR DOF VR_DOF VR_M VR_FN VR_F VR_OUTPUTS [STATE_IN] | panic)");
    bind_functions(lib);
    if (argc == 3 && strcmp(argv[2], "panic") == 0) return panic_probe(lib);
    if (argc < 9) fail("too few arguments");
    const char *out_dir = argv[2];
    dof = atoi(argv[3]);
    vr_dof = (fmi2ValueReference)strtoul(argv[4], NULL, 10);
    vr_m = (fmi2ValueReference)strtoul(argv[5], NULL, 10);
    vr_fn = (fmi2ValueReference)strtoul(argv[6], NULL, 10);
    vr_f = (fmi2ValueReference)strtoul(argv[7], NULL, 10);
    for (char *item = strtok(argv[8], ","); item; item = strtok(NULL, ",")) {
        if (n_out == MAX_OUTPUTS) fail("too many outputs");
        vr_out[n_out++] = (fmi2ValueReference)strtoul(item, NULL, 10);
    }

    static double first[STEPS][MAX_OUTPUTS], again[STEPS][MAX_OUTPUTS];
    fmi2Component c = initialised("host");
    run(c, 0, HALF, first);
    fmi2FMUstate saved = NULL;
    check(fmi.get_state(c, &saved), "fmi2GetFMUstate");
    size_t size = 0;
    check(fmi.state_size(c, saved, &size), "fmi2SerializedFMUstateSize");
    fmi2Byte *bytes = malloc(size);
    check(fmi.serialize(c, saved, bytes, size), "fmi2SerializeFMUstate");
    run(c, HALF, STEPS, first);
    write_rows(joined(out_dir, "trajectory.txt"), first, 0, STEPS);
    FILE *file = fopen(joined(out_dir, "state.bin"), "wb");
    if (!file || fwrite(bytes, 1, size, file) != size) fail("cannot write the state");
    fclose(file);

    check(fmi.set_state(c, saved), "fmi2SetFMUstate");
    run(c, HALF, STEPS, again);
    same_second_half(first, again, "the run after fmi2SetFMUstate");
    check(fmi.free_state(c, &saved), "fmi2FreeFMUstate");

    fmi2FMUstate restored = NULL;
    check(fmi.deserialize(c, bytes, size, &restored), "fmi2DeSerializeFMUstate");
    check(fmi.set_state(c, restored), "fmi2SetFMUstate (deserialized)");
    check(fmi.free_state(c, &restored), "fmi2FreeFMUstate (deserialized)");
    run(c, HALF, STEPS, again);
    same_second_half(first, again, "the run after fmi2DeSerializeFMUstate");
    check(fmi.terminate(c), "fmi2Terminate");
    fmi.free_instance(c);
    free(bytes);

    if (argc > 9) {
        file = fopen(argv[9], "rb");
        if (!file) fail("cannot read STATE_IN");
        static fmi2Byte foreign[1 << 20];
        size_t n = fread(foreign, 1, sizeof foreign, file);
        fclose(file);
        fmi2Component other = initialised("continued");
        fmi2FMUstate state = NULL;
        check(fmi.deserialize(other, foreign, n, &state), "fmi2DeSerializeFMUstate (STATE_IN)");
        check(fmi.set_state(other, state), "fmi2SetFMUstate (STATE_IN)");
        check(fmi.free_state(other, &state), "fmi2FreeFMUstate (STATE_IN)");
        run(other, HALF, STEPS, again);
        write_rows(joined(out_dir, "continued.txt"), again, HALF, STEPS);
        check(fmi.terminate(other), "fmi2Terminate (continued)");
        fmi.free_instance(other);
    }
    close_library(lib);
    return 0;
}
