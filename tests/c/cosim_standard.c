/* A Bridge + Vehicle co-simulation through the FMI 2.0 C ABI of the binaries of Bridge.fmu and
 * Vehicle.fmu, compiled against the standard's own headers only (fmi2Functions.h, as fmpy's wheel
 * ships them under fmpy/c-code/): every function is loaded with dlsym into a pointer typed by the
 * standard's fmi2...TYPE, so a mismatch of our exports with the standard shows here.
 * Used by tests/python/test_c_standard_headers.py, which compiles it with
 *     cc -std=c11 -Wall -Wextra -Werror -I <fmpy>/c-code tests/c/cosim_standard.c -ldl
 *
 * Usage: cosim_standard BRIDGE.so VEHICLE.so BRIDGE_GUID VEHICLE_GUID H N MODE VR...
 *   MODE  "free": FMU states are freed with fmi2FreeFMUstate; "leave": some are left to
 *         fmi2FreeInstance (run under valgrind to check that it frees them).
 *   VR    12 value references: Bridge contact.F contact.x contact.vx contact.w contact.v
 *         midspan.w, Vehicle contact.w contact.v contact.F contact.x contact.vx u.
 * The master is Jacobi with zero-order hold and macro step H, N steps from t = 0, as
 * `vbi cosim --algorithm jacobi --extrapolation 0 --no-restart`: after initialization, four
 * exchange sweeps (Vehicle, then Bridge) at t = 0, then per step both FMUs get the last exchanged values and step, and two
 * sweeps follow. Prints "t midspan.w u" after each step. Halfway, both FMUs' states are saved,
 * 10 steps run, the states are restored and the 10 steps run again: they must repeat bit for bit.
 * Also checked: every common and Co-Simulation function is exported; each binary refuses the
 * other model's GUID with a log line; a handle of one binary passed to the other, a freed handle
 * and a freed FMU state are refused with fmi2Error; fmi2FreeInstance twice is harmless. */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

/* Every function of the common and Co-Simulation API, typed by the standard. */
typedef struct {
    void *lib;
    fmi2GetTypesPlatformTYPE *GetTypesPlatform;
    fmi2GetVersionTYPE *GetVersion;
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *GetDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE *SetRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE *GetRealOutputDerivatives;
    fmi2DoStepTYPE *DoStep;
    fmi2CancelStepTYPE *CancelStep;
    fmi2GetStatusTYPE *GetStatus;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetIntegerStatusTYPE *GetIntegerStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
    fmi2GetStringStatusTYPE *GetStringStatus;
} Api;

static int n_errors = 0;
static char last_error[4096];

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    char buf[sizeof last_error];
    va_list ap;
    (void)env;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message, ap);
    va_end(ap);
    if (status == fmi2Error) {
        n_errors++;
        memcpy(last_error, buf, sizeof buf);
    }
    fprintf(stderr, "[%s|%s|%d] %s\n", name ? name : "?", category ? category : "?", (int)status,
            buf);
}

/* POSIX guarantees that dlsym's result converts to a function pointer; ISO C has no such cast. */
#define LOAD(api, f)                                                       \
    do {                                                                   \
        void *sym_ = dlsym((api)->lib, "fmi2" #f);                         \
        if (!sym_) {                                                       \
            fprintf(stderr, "%s: missing symbol fmi2%s\n", path, #f);      \
            return 0;                                                      \
        }                                                                  \
        memcpy(&(api)->f, &sym_, sizeof sym_);                             \
    } while (0)

static int load(Api *api, const char *path) {
    api->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!api->lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 0;
    }
    LOAD(api, GetTypesPlatform);
    LOAD(api, GetVersion);
    LOAD(api, SetDebugLogging);
    LOAD(api, Instantiate);
    LOAD(api, FreeInstance);
    LOAD(api, SetupExperiment);
    LOAD(api, EnterInitializationMode);
    LOAD(api, ExitInitializationMode);
    LOAD(api, Terminate);
    LOAD(api, Reset);
    LOAD(api, GetReal);
    LOAD(api, GetInteger);
    LOAD(api, GetBoolean);
    LOAD(api, GetString);
    LOAD(api, SetReal);
    LOAD(api, SetInteger);
    LOAD(api, SetBoolean);
    LOAD(api, SetString);
    LOAD(api, GetFMUstate);
    LOAD(api, SetFMUstate);
    LOAD(api, FreeFMUstate);
    LOAD(api, SerializedFMUstateSize);
    LOAD(api, SerializeFMUstate);
    LOAD(api, DeSerializeFMUstate);
    LOAD(api, GetDirectionalDerivative);
    LOAD(api, SetRealInputDerivatives);
    LOAD(api, GetRealOutputDerivatives);
    LOAD(api, DoStep);
    LOAD(api, CancelStep);
    LOAD(api, GetStatus);
    LOAD(api, GetRealStatus);
    LOAD(api, GetIntegerStatus);
    LOAD(api, GetBooleanStatus);
    LOAD(api, GetStringStatus);
    if (strcmp(api->GetVersion(), fmi2Version) != 0 ||
        strcmp(api->GetTypesPlatform(), fmi2TypesPlatform) != 0) {
        fprintf(stderr, "%s: version or types platform differ from the standard's\n", path);
        return 0;
    }
    return 1;
}

#define CHECK(call)                                                        \
    do {                                                                   \
        fmi2Status s_ = (call);                                            \
        if (s_ != fmi2OK) {                                                \
            fprintf(stderr, "line %d: %s returned %d\n", __LINE__, #call,  \
                    (int)s_);                                              \
            exit(3);                                                       \
        }                                                                  \
    } while (0)

#define EXPECT(cond)                                                       \
    do {                                                                   \
        if (!(cond)) {                                                     \
            fprintf(stderr, "line %d: expected %s\n", __LINE__, #cond);   \
            exit(4);                                                       \
        }                                                                  \
    } while (0)

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

/* One FMU of the co-simulation: its API, instance and the value references of its ports. */
typedef struct {
    Api api;
    fmi2Component c;
    fmi2ValueReference in[3], out[3];
    size_t n_in, n_out;
    fmi2Real out_val[3];
} Fmu;

/* The master's coupling: the Vehicle's outputs F, x, vx feed the Bridge's inputs, the Bridge's
 * outputs w, v feed the Vehicle's. */
typedef struct {
    Fmu *bridge, *vehicle;
} System;

static void set_inputs(Fmu *to, const Fmu *from) {
    CHECK(to->api.SetReal(to->c, to->in, to->n_in, from->out_val));
}

static void get_outputs(Fmu *f) {
    CHECK(f->api.GetReal(f->c, f->out, f->n_out, f->out_val));
}

static void exchange(System *s, int sweeps) {
    for (int k = 0; k < sweeps; k++) {
        set_inputs(s->vehicle, s->bridge);
        get_outputs(s->vehicle);
        set_inputs(s->bridge, s->vehicle);
        get_outputs(s->bridge);
    }
}

static void step(System *s, double t, double h) {
    set_inputs(s->vehicle, s->bridge);
    set_inputs(s->bridge, s->vehicle);
    CHECK(s->vehicle->api.DoStep(s->vehicle->c, t, h, fmi2False));
    CHECK(s->bridge->api.DoStep(s->bridge->c, t, h, fmi2False));
    exchange(s, 2);
}

/* Midspan deflection and body displacement after a step. */
static void observe(System *s, fmi2ValueReference vr_mid, fmi2ValueReference vr_u, double *w,
                    double *u) {
    CHECK(s->bridge->api.GetReal(s->bridge->c, &vr_mid, 1, w));
    CHECK(s->vehicle->api.GetReal(s->vehicle->c, &vr_u, 1, u));
}

/* The calls a master must not get wrong, on the live instances: each refused, nothing broken. */
static void misuse(Fmu *b, Fmu *v, const char *bridge_guid, const char *vehicle_guid) {
    int before = n_errors;
    /* Each binary serves its own model only. */
    EXPECT(b->api.Instantiate("x", fmi2CoSimulation, vehicle_guid, NULL, &callbacks, fmi2False,
                              fmi2False) == NULL);
    EXPECT(n_errors == before + 1 && strstr(last_error, "is the GUID of model Vehicle"));
    EXPECT(v->api.Instantiate("x", fmi2CoSimulation, bridge_guid, NULL, &callbacks, fmi2False,
                              fmi2False) == NULL);
    EXPECT(n_errors == before + 2 && strstr(last_error, "is the GUID of model Bridge"));
    /* A handle of one binary is foreign to the other: refused without being read. */
    fmi2Real x = 0.0;
    EXPECT(v->api.DoStep(b->c, 0.0, 1e-3, fmi2False) == fmi2Error);
    EXPECT(v->api.GetReal(b->c, v->out, 1, &x) == fmi2Error && x == 0.0);
    EXPECT(b->api.SetFMUstate(b->c, (fmi2FMUstate)v->c) == fmi2Error);
    v->api.FreeInstance(b->c);
    b->api.FreeInstance(v->c);
    /* A freed handle: freed twice, then called. */
    fmi2Component gone = b->api.Instantiate("gone", fmi2CoSimulation, bridge_guid, NULL,
                                            &callbacks, fmi2False, fmi2False);
    EXPECT(gone != NULL);
    b->api.FreeInstance(gone);
    b->api.FreeInstance(gone);
    EXPECT(b->api.DoStep(gone, 0.0, 1e-3, fmi2False) == fmi2Error);
    EXPECT(b->api.EnterInitializationMode(gone) == fmi2Error);
    /* A freed FMU state. */
    fmi2FMUstate s = NULL, copy;
    CHECK(b->api.GetFMUstate(b->c, &s));
    copy = s;
    CHECK(b->api.FreeFMUstate(b->c, &s));
    EXPECT(s == NULL);
    EXPECT(b->api.SetFMUstate(b->c, copy) == fmi2Error);
    EXPECT(b->api.FreeFMUstate(b->c, &copy) == fmi2Error);
}

static Fmu open_fmu(const char *path, const char *name, const char *guid, double stop) {
    Fmu f;
    memset(&f, 0, sizeof f);
    if (!load(&f.api, path)) exit(2);
    f.c = f.api.Instantiate(name, fmi2CoSimulation, guid, NULL, &callbacks, fmi2False, fmi2False);
    if (!f.c) {
        fprintf(stderr, "fmi2Instantiate of %s failed\n", path);
        exit(5);
    }
    CHECK(f.api.SetupExperiment(f.c, fmi2False, 0.0, 0.0, fmi2True, stop));
    CHECK(f.api.EnterInitializationMode(f.c));
    return f;
}

/* Saves the state of each FMU (and keeps it in an extra serialized copy when leaving states). */
static void save(System *s, fmi2FMUstate st[2], int leave) {
    Fmu *f[2] = {s->bridge, s->vehicle};
    for (int i = 0; i < 2; i++) {
        st[i] = NULL;
        CHECK(f[i]->api.GetFMUstate(f[i]->c, &st[i]));
        if (leave) {
            size_t n = 0;
            CHECK(f[i]->api.SerializedFMUstateSize(f[i]->c, st[i], &n));
            fmi2Byte *bytes = malloc(n);
            EXPECT(bytes != NULL);
            CHECK(f[i]->api.SerializeFMUstate(f[i]->c, st[i], bytes, n));
            fmi2FMUstate extra = NULL;
            CHECK(f[i]->api.DeSerializeFMUstate(f[i]->c, bytes, n, &extra));
            free(bytes);
        }
    }
}

int main(int argc, char **argv) {
    if (argc != 8 + 12) {
        fprintf(stderr,
                "usage: %s BRIDGE.so VEHICLE.so BRIDGE_GUID VEHICLE_GUID H N free|leave VR*12\n",
                argv[0]);
        return 1;
    }
    const double h = atof(argv[5]);
    const int n = atoi(argv[6]);
    const int leave = strcmp(argv[7], "leave") == 0;
    fmi2ValueReference vr[12];
    for (int i = 0; i < 12; i++) vr[i] = (fmi2ValueReference)strtoul(argv[8 + i], NULL, 10);
    if (!(h > 0.0) || n < 20 || n > 1000000) {
        fprintf(stderr, "H must be > 0 and N in 20..1000000\n");
        return 1;
    }
    Fmu b = open_fmu(argv[1], "bridge", argv[3], h * n);
    Fmu v = open_fmu(argv[2], "vehicle", argv[4], h * n);
    memcpy(b.in, vr, sizeof b.in);
    memcpy(b.out, vr + 3, 2 * sizeof b.out[0]);
    b.n_in = 3;
    b.n_out = 2;
    memcpy(v.in, vr + 6, 2 * sizeof v.in[0]);
    memcpy(v.out, vr + 8, sizeof v.out);
    v.n_in = 2;
    v.n_out = 3;
    System s = {&b, &v};
    CHECK(b.api.ExitInitializationMode(b.c));
    CHECK(v.api.ExitInitializationMode(v.c));
    exchange(&s, 4);
    misuse(&b, &v, argv[3], argv[4]);

    int left = 0;
    double t = 0.0;
    for (int k = 0; k < n; k++) {
        if (k == n / 2) {
            /* Save, run 10 steps, restore, run them again: the same bits. */
            fmi2FMUstate st[2];
            double keep_b[3], keep_v[3], first[10][2], again[2];
            memcpy(keep_b, b.out_val, sizeof keep_b);
            memcpy(keep_v, v.out_val, sizeof keep_v);
            save(&s, st, leave);
            for (int j = 0; j < 10; j++) {
                step(&s, k * h + j * h, h);
                observe(&s, vr[5], vr[11], &first[j][0], &first[j][1]);
            }
            CHECK(b.api.SetFMUstate(b.c, st[0]));
            CHECK(v.api.SetFMUstate(v.c, st[1]));
            memcpy(b.out_val, keep_b, sizeof keep_b);
            memcpy(v.out_val, keep_v, sizeof keep_v);
            for (int j = 0; j < 10; j++) {
                step(&s, k * h + j * h, h);
                observe(&s, vr[5], vr[11], &again[0], &again[1]);
                EXPECT(memcmp(again, first[j], sizeof again) == 0);
            }
            CHECK(b.api.SetFMUstate(b.c, st[0]));
            CHECK(v.api.SetFMUstate(v.c, st[1]));
            memcpy(b.out_val, keep_b, sizeof keep_b);
            memcpy(v.out_val, keep_v, sizeof keep_v);
            if (leave) {
                left += 4; /* two saved, two deserialized per FMU pair */
            } else {
                CHECK(b.api.FreeFMUstate(b.c, &st[0]));
                CHECK(v.api.FreeFMUstate(v.c, &st[1]));
            }
        }
        step(&s, t, h);
        t = (k + 1) * h;
        double w, u;
        observe(&s, vr[5], vr[11], &w, &u);
        printf("%.17g %.17g %.17g\n", t, w, u);
    }
    CHECK(b.api.Terminate(b.c));
    CHECK(v.api.Terminate(v.c));
    b.api.FreeInstance(b.c);
    v.api.FreeInstance(v.c);
    b.api.FreeInstance(b.c); /* twice: ignored */
    EXPECT(b.api.DoStep(b.c, t, h, fmi2False) == fmi2Error);
    fprintf(stderr, "%d FMU states left to fmi2FreeInstance\n", left);
    dlclose(b.api.lib);
    dlclose(v.api.lib);
    return 0;
}
