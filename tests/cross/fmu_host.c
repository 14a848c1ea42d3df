/* A minimal FMI 2.0 co-simulation importer in C, built for each platform the
 * FMUs carry (mingw for Windows, gcc for Linux x86-64 and aarch64). It loads
 * the binaries with LoadLibrary or dlopen and runs one lifecycle:
 *
 *   fmu_host LIBRARY OUT_DIR DOF VR_DOF VR_M VR_FN VR_F VR_OUTPUTS
 *            [--controller CONTROLLER VR_LINKS VR_CONTROLLER_OUTPUTS] [STATE_DIR]
 *
 * instantiate, setup (tolerance 1e-6), initialise the conveyor (LIBRARY) with
 * the full, dirty load case (m_conveyor = 591, F_N = 5886, f = 4250/5886) and
 * model DOF, 4000 steps of 1e-3 s. It writes OUT_DIR/trajectory.txt (the
 * outputs VR_OUTPUTS, a comma-separated list, after every step, as
 * hexadecimal IEEE bits) and OUT_DIR/state.bin (the state serialized at
 * t = 2 s). It checks itself that restoring the saved state (fmi2SetFMUstate)
 * and the deserialized bytes each repeat the second half bit for bit. With
 * STATE_DIR (OUT_DIR of a run of another binary) a second instance continues
 * from the state serialized there and writes OUT_DIR/continued.txt. Exit
 * status 0 only if every call answered fmi2OK.
 *
 * With --controller, the valve controller (CONTROLLER, default parameters)
 * runs coupled with the conveyor, as in the loading cycle: before each step
 * its valve_command is set on the conveyor and the conveyor's bed and locked
 * on it (VR_LINKS: the value references of valve_command, bed and locked in
 * the conveyor, then in the controller), then both step. Each row of the
 * outputs goes on with the controller's valve_command and its Integer
 * outputs VR_CONTROLLER_OUTPUTS (as doubles); its state is saved, restored
 * and carried over with the conveyor's (controller-state.bin).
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
typedef fmi2Status (*GetInteger)(fmi2Component, const fmi2ValueReference *, size_t, int *);
typedef fmi2Status (*SetBoolean)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Boolean *);
typedef fmi2Status (*GetBoolean)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Boolean *);
typedef fmi2Status (*DoStep)(fmi2Component, double, double, fmi2Boolean);
typedef fmi2Status (*GetState)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*SetState)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*FreeState)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*StateSize)(fmi2Component, fmi2FMUstate, size_t *);
typedef fmi2Status (*Serialize)(fmi2Component, fmi2FMUstate, fmi2Byte *, size_t);
typedef fmi2Status (*Deserialize)(fmi2Component, const fmi2Byte *, size_t, fmi2FMUstate *);

/* The functions of one FMU's binary. */
typedef struct {
    Instantiate instantiate;
    FreeInstance free_instance;
    SetupExperiment setup;
    Component enter_init, exit_init, terminate;
    SetReal set_real;
    GetReal get_real;
    SetInteger set_integer;
    GetInteger get_integer;
    SetBoolean set_boolean;
    GetBoolean get_boolean;
    DoStep do_step;
    GetState get_state;
    SetState set_state;
    FreeState free_state;
    StateSize state_size;
    Serialize serialize;
    Deserialize deserialize;
} Functions;

/* A binary and the GUID its instances are created with. */
typedef struct {
    library_t lib;
    const char *guid;
    Functions fmi;
} Fmu;

/* What runs: the conveyor, then the controller when coupled. */
enum { CONVEYOR, CONTROLLER, PARTS };
typedef struct {
    fmi2Component c[PARTS];
} System;
typedef struct {
    fmi2FMUstate state[PARTS];
} Saved;
/* A serialized state. */
typedef struct {
    fmi2Byte *bytes;
    size_t size;
} Blob;

#define STEPS 4000
#define HALF (STEPS / 2)
#define H 1e-3
#define MAX_OUTPUTS 64

static Fmu fmus[PARTS];
static const char *const state_files[PARTS] = {"state.bin", "controller-state.bin"};
static const Functions *const conveyor = &fmus[CONVEYOR].fmi, *const controller = &fmus[CONTROLLER].fmi;
/* How many run: 1, the conveyor alone, or PARTS, with the controller. */
static unsigned parts = 1;
static int coupled(void) { return parts == PARTS; }
static unsigned n_out, n_controller_out;
static fmi2ValueReference vr_out[MAX_OUTPUTS], vr_controller_out[MAX_OUTPUTS];
static fmi2ValueReference vr_dof, vr_m, vr_fn, vr_f;
/* valve_command, bed, locked: in the conveyor, then in the controller. */
static fmi2ValueReference vr_links[6];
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

static Fmu loaded(const char *path, const char *guid_variable) {
    Fmu fmu = {open_library(path), getenv(guid_variable), {0}};
    if (!fmu.lib) {
        fprintf(stderr, "fmu_host: cannot load %s\n", path);
        exit(1);
    }
    if (!fmu.guid) {
        fprintf(stderr, "fmu_host: set %s to the model description's guid\n", guid_variable);
        exit(1);
    }
    Functions *f = &fmu.fmi;
    f->instantiate = (Instantiate)need(fmu.lib, "fmi2Instantiate");
    f->free_instance = (FreeInstance)need(fmu.lib, "fmi2FreeInstance");
    f->setup = (SetupExperiment)need(fmu.lib, "fmi2SetupExperiment");
    f->enter_init = (Component)need(fmu.lib, "fmi2EnterInitializationMode");
    f->exit_init = (Component)need(fmu.lib, "fmi2ExitInitializationMode");
    f->terminate = (Component)need(fmu.lib, "fmi2Terminate");
    f->set_real = (SetReal)need(fmu.lib, "fmi2SetReal");
    f->get_real = (GetReal)need(fmu.lib, "fmi2GetReal");
    f->set_integer = (SetInteger)need(fmu.lib, "fmi2SetInteger");
    f->get_integer = (GetInteger)need(fmu.lib, "fmi2GetInteger");
    f->set_boolean = (SetBoolean)need(fmu.lib, "fmi2SetBoolean");
    f->get_boolean = (GetBoolean)need(fmu.lib, "fmi2GetBoolean");
    f->do_step = (DoStep)need(fmu.lib, "fmi2DoStep");
    f->get_state = (GetState)need(fmu.lib, "fmi2GetFMUstate");
    f->set_state = (SetState)need(fmu.lib, "fmi2SetFMUstate");
    f->free_state = (FreeState)need(fmu.lib, "fmi2FreeFMUstate");
    f->state_size = (StateSize)need(fmu.lib, "fmi2SerializedFMUstateSize");
    f->serialize = (Serialize)need(fmu.lib, "fmi2SerializeFMUstate");
    f->deserialize = (Deserialize)need(fmu.lib, "fmi2DeSerializeFMUstate");
    return fmu;
}

/* Instantiated and set up; the caller sets its values, then exit_init. */
static fmi2Component started(const Fmu *fmu, const char *name) {
    fmi2Component c = fmu->fmi.instantiate(name, fmi2CoSimulation, fmu->guid, NULL, &callbacks, 0, 0);
    if (!c) fail("fmi2Instantiate returned NULL");
    check(fmu->fmi.setup(c, 1, 1e-6, 0.0, 0, 0.0), "fmi2SetupExperiment");
    check(fmu->fmi.enter_init(c), "fmi2EnterInitializationMode");
    return c;
}

/* Instantiated and initialised: the conveyor with the full, dirty case for
 * `dof`, the controller (when coupled) with its defaults. */
static System initialised(const char *name) {
    System s = {{started(&fmus[CONVEYOR], name), NULL}};
    const double m = 591.0, fn = 5886.0, f = 4250.0 / 5886.0;
    check(conveyor->set_real(s.c[CONVEYOR], &vr_m, 1, &m), "fmi2SetReal m_conveyor");
    check(conveyor->set_real(s.c[CONVEYOR], &vr_fn, 1, &fn), "fmi2SetReal F_N");
    check(conveyor->set_real(s.c[CONVEYOR], &vr_f, 1, &f), "fmi2SetReal f");
    check(conveyor->set_integer(s.c[CONVEYOR], &vr_dof, 1, &dof), "fmi2SetInteger dof");
    check(conveyor->exit_init(s.c[CONVEYOR]), "fmi2ExitInitializationMode");
    if (coupled()) {
        s.c[CONTROLLER] = started(&fmus[CONTROLLER], name);
        check(controller->exit_init(s.c[CONTROLLER]), "fmi2ExitInitializationMode (controller)");
    }
    return s;
}

/* The loading cycle's connections, at the communication point. */
static void exchange(System s) {
    double command;
    int bed;
    fmi2Boolean locked;
    check(controller->get_real(s.c[CONTROLLER], &vr_links[3], 1, &command), "fmi2GetReal valve_command (controller)");
    check(conveyor->get_integer(s.c[CONVEYOR], &vr_links[1], 1, &bed), "fmi2GetInteger bed");
    check(conveyor->get_boolean(s.c[CONVEYOR], &vr_links[2], 1, &locked), "fmi2GetBoolean locked");
    check(conveyor->set_real(s.c[CONVEYOR], &vr_links[0], 1, &command), "fmi2SetReal valve_command");
    check(controller->set_integer(s.c[CONTROLLER], &vr_links[4], 1, &bed), "fmi2SetInteger bed (controller)");
    check(controller->set_boolean(s.c[CONTROLLER], &vr_links[5], 1, &locked), "fmi2SetBoolean locked (controller)");
}

/* The outputs of one row: the conveyor's, then the controller's. */
static void read_outputs(System s, double *row) {
    check(conveyor->get_real(s.c[CONVEYOR], vr_out, n_out, row), "fmi2GetReal");
    if (!coupled()) return;
    check(controller->get_real(s.c[CONTROLLER], &vr_links[3], 1, &row[n_out]), "fmi2GetReal (controller)");
    int values[MAX_OUTPUTS];
    check(controller->get_integer(s.c[CONTROLLER], vr_controller_out, n_controller_out, values),
          "fmi2GetInteger (controller)");
    for (unsigned i = 0; i < n_controller_out; i++) row[n_out + 1 + i] = values[i];
}

/* Steps from step index `from` to `to`, keeping the outputs after each. */
static void run(System s, int from, int to, double (*outputs)[MAX_OUTPUTS]) {
    for (int k = from; k < to; k++) {
        if (coupled()) exchange(s);
        for (unsigned i = 0; i < parts; i++) check(fmus[i].fmi.do_step(s.c[i], k * H, H, 1), "fmi2DoStep");
        read_outputs(s, outputs[k]);
    }
}

static unsigned row_width(void) { return n_out + (coupled() ? 1 + n_controller_out : 0); }

static Saved saved_states(System s) {
    Saved saved = {{NULL, NULL}};
    for (unsigned i = 0; i < parts; i++) check(fmus[i].fmi.get_state(s.c[i], &saved.state[i]), "fmi2GetFMUstate");
    return saved;
}

static void set_states(System s, Saved saved, const char *what) {
    for (unsigned i = 0; i < parts; i++) check(fmus[i].fmi.set_state(s.c[i], saved.state[i]), what);
}

static void free_states(System s, Saved *saved) {
    for (unsigned i = 0; i < parts; i++) check(fmus[i].fmi.free_state(s.c[i], &saved->state[i]), "fmi2FreeFMUstate");
}

static Blob serialized(unsigned part, fmi2Component c, fmi2FMUstate state) {
    Blob blob = {NULL, 0};
    check(fmus[part].fmi.state_size(c, state, &blob.size), "fmi2SerializedFMUstateSize");
    blob.bytes = malloc(blob.size);
    check(fmus[part].fmi.serialize(c, state, blob.bytes, blob.size), "fmi2SerializeFMUstate");
    return blob;
}

/* Deserializes each part's blob and sets it. */
static void restore(System s, const Blob *blobs, const char *what) {
    Saved restored = {{NULL, NULL}};
    for (unsigned i = 0; i < parts; i++)
        check(fmus[i].fmi.deserialize(s.c[i], blobs[i].bytes, blobs[i].size, &restored.state[i]), what);
    set_states(s, restored, what);
    free_states(s, &restored);
}

static void finish(System s) {
    for (unsigned i = 0; i < parts; i++) {
        check(fmus[i].fmi.terminate(s.c[i]), "fmi2Terminate");
        fmus[i].fmi.free_instance(s.c[i]);
    }
}

static void write_rows(const char *path, double (*outputs)[MAX_OUTPUTS], int from, int to) {
    FILE *file = fopen(path, "w");
    if (!file) fail("cannot write the outputs");
    for (int k = from; k < to; k++) {
        for (unsigned i = 0; i < row_width(); i++) {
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
        if (memcmp(a[k], b[k], row_width() * sizeof(double)) != 0) {
            fprintf(stderr, "fmu_host: %s differs at step %d\n", what, k);
            exit(1);
        }
}

static char *joined(const char *dir, const char *file) {
    char *path = malloc(strlen(dir) + strlen(file) + 2);
    sprintf(path, "%s/%s", dir, file);
    return path;
}

static void write_blob(const char *path, Blob blob) {
    FILE *file = fopen(path, "wb");
    if (!file || fwrite(blob.bytes, 1, blob.size, file) != blob.size) fail("cannot write the state");
    fclose(file);
}

static Blob read_blob(const char *path) {
    FILE *file = fopen(path, "rb");
    if (!file) fail("cannot read a state in STATE_DIR");
    Blob blob = {malloc(1 << 20), 0};
    blob.size = fread(blob.bytes, 1, 1 << 20, file);
    fclose(file);
    return blob;
}

static int panic_probe(const Fmu *fmu) {
    typedef fmi2Status (*Probe)(fmi2Component);
    Probe probe = (Probe)need(fmu->lib, "shellConveyorTestPanic");
    fmi2Component c = fmu->fmi.instantiate("panic", fmi2CoSimulation, fmu->guid, NULL, &callbacks, 0, 0);
    if (!c) fail("fmi2Instantiate returned NULL");
    fmi2Status status = probe(c);
    if (status != fmi2Fatal) {
        fprintf(stderr, "fmu_host: the panicking call answered %d, not fmi2Fatal\n", (int)status);
        return 1;
    }
    status = fmu->fmi.setup(c, 0, 0.0, 0.0, 0, 0.0);
    if (status != fmi2Error) {
        fprintf(stderr, "fmu_host: a call after the panic answered %d, not fmi2Error\n", (int)status);
        return 1;
    }
    fmu->fmi.free_instance(c);
    printf("panic contained: fmi2Fatal, then fmi2Error\n");
    return 0;
}

static unsigned parse_list(char *list, fmi2ValueReference *vrs, unsigned most) {
    unsigned n = 0;
    for (char *item = strtok(list, ","); item; item = strtok(NULL, ",")) {
        if (n == most) fail("too many value references");
        vrs[n++] = (fmi2ValueReference)strtoul(item, NULL, 10);
    }
    return n;
}

int main(int argc, char **argv) {
    if (argc < 3)
        fail("usage: fmu_host LIBRARY (OUT_DIR DOF VR_DOF VR_M VR_FN VR_F VR_OUTPUTS "
             "[--controller CONTROLLER VR_LINKS VR_CONTROLLER_OUTPUTS] [STATE_DIR] | panic)");
    fmus[CONVEYOR] = loaded(argv[1], "SHELL_CONVEYOR_GUID");
    if (argc == 3 && strcmp(argv[2], "panic") == 0) return panic_probe(&fmus[CONVEYOR]);
    if (argc < 9) fail("too few arguments");
    const char *out_dir = argv[2];
    dof = atoi(argv[3]);
    vr_dof = (fmi2ValueReference)strtoul(argv[4], NULL, 10);
    vr_m = (fmi2ValueReference)strtoul(argv[5], NULL, 10);
    vr_fn = (fmi2ValueReference)strtoul(argv[6], NULL, 10);
    vr_f = (fmi2ValueReference)strtoul(argv[7], NULL, 10);
    n_out = parse_list(argv[8], vr_out, MAX_OUTPUTS);
    int next = 9;
    if (argc > next && strcmp(argv[next], "--controller") == 0) {
        if (argc < next + 4) fail("--controller needs CONTROLLER VR_LINKS VR_CONTROLLER_OUTPUTS");
        fmus[CONTROLLER] = loaded(argv[next + 1], "VALVE_CONTROLLER_GUID");
        if (parse_list(argv[next + 2], vr_links, 6) != 6) fail("VR_LINKS needs 6 value references");
        n_controller_out = parse_list(argv[next + 3], vr_controller_out, MAX_OUTPUTS);
        parts = PARTS;
        next += 4;
    }
    if (row_width() > MAX_OUTPUTS) fail("too many outputs");
    const char *state_dir = argc > next ? argv[next] : NULL;

    static double first[STEPS][MAX_OUTPUTS], again[STEPS][MAX_OUTPUTS];
    System s = initialised("host");
    run(s, 0, HALF, first);
    Saved saved = saved_states(s);
    Blob blobs[PARTS];
    for (unsigned i = 0; i < parts; i++) blobs[i] = serialized(i, s.c[i], saved.state[i]);
    run(s, HALF, STEPS, first);
    write_rows(joined(out_dir, "trajectory.txt"), first, 0, STEPS);
    for (unsigned i = 0; i < parts; i++) write_blob(joined(out_dir, state_files[i]), blobs[i]);

    set_states(s, saved, "fmi2SetFMUstate");
    run(s, HALF, STEPS, again);
    same_second_half(first, again, "the run after fmi2SetFMUstate");
    free_states(s, &saved);

    restore(s, blobs, "fmi2DeSerializeFMUstate");
    run(s, HALF, STEPS, again);
    same_second_half(first, again, "the run after fmi2DeSerializeFMUstate");
    finish(s);

    if (state_dir) {
        Blob foreign[PARTS];
        for (unsigned i = 0; i < parts; i++) foreign[i] = read_blob(joined(state_dir, state_files[i]));
        System other = initialised("continued");
        restore(other, foreign, "fmi2DeSerializeFMUstate (STATE_DIR)");
        run(other, HALF, STEPS, again);
        write_rows(joined(out_dir, "continued.txt"), again, HALF, STEPS);
        finish(other);
    }
    for (unsigned i = 0; i < parts; i++) close_library(fmus[i].lib);
    return 0;
}
