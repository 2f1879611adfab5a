/* A C importer of the Bridge FMU: loads libvbi_fmu.so with dlopen, checks that an unknown GUID
 * is refused, then drives the Bridge with a moving force (undamped) and prints "t midspan.w" per
 * step. Used by tests/c_abi.rs; compile with: cc -Iinclude tests/c/bridge_moving_force.c -ldl
 * Usage: bridge_moving_force LIB.so GUID N_MODES [N_ELEMENTS] (N_ELEMENTS >= 2: the FE beam) */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vbi_cosim.h"

static int n_errors_logged = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list ap;
    (void)env;
    if (status == fmi2Error) n_errors_logged++;
    fprintf(stderr, "[%s|%s|%d] ", name, category, (int)status);
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fprintf(stderr, "\n");
}

#define LOAD(f)                                                   \
    __typeof__(f) *p_##f = (__typeof__(f) *)dlsym(lib, #f);       \
    if (!p_##f) {                                                 \
        fprintf(stderr, "missing symbol %s\n", #f);               \
        return 2;                                                 \
    }

#define CHECK(call)                                               \
    do {                                                          \
        fmi2Status s_ = (call);                                   \
        if (s_ != fmi2OK) {                                       \
            fprintf(stderr, "%s returned %d\n", #call, (int)s_);  \
            return 3;                                             \
        }                                                         \
    } while (0)

int main(int argc, char **argv) {
    if (argc != 4 && argc != 5) {
        fprintf(stderr, "usage: %s LIB.so GUID N_MODES [N_ELEMENTS]\n", argv[0]);
        return 1;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 2;
    }
    LOAD(fmi2GetVersion);
    LOAD(fmi2GetTypesPlatform);
    LOAD(fmi2Instantiate);
    LOAD(fmi2SetupExperiment);
    LOAD(fmi2EnterInitializationMode);
    LOAD(fmi2ExitInitializationMode);
    LOAD(fmi2SetReal);
    LOAD(fmi2SetInteger);
    LOAD(fmi2GetReal);
    LOAD(fmi2DoStep);
    LOAD(fmi2Terminate);
    LOAD(fmi2FreeInstance);

    if (strcmp(p_fmi2GetVersion(), "2.0") != 0 || strcmp(p_fmi2GetTypesPlatform(), "default") != 0) {
        fprintf(stderr, "bad version or types platform\n");
        return 4;
    }
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component bad = p_fmi2Instantiate("bad", fmi2CoSimulation, "{not-a-model}", NULL, &cb,
                                          fmi2False, fmi2False);
    if (bad != NULL || n_errors_logged != 1) {
        fprintf(stderr, "an unknown GUID was not refused with one log line\n");
        return 5;
    }
    printf("refused unknown GUID\n");

    fmi2Component c = p_fmi2Instantiate("bridge", fmi2CoSimulation, argv[2], NULL, &cb, fmi2False,
                                        fmi2False);
    if (!c) return 6;
    const double L = 30.0, v = 160.0 / 3.6, P = 17000.0 * 9.81, h = 0.005;
    const fmi2ValueReference vr_c = 4, vr_n = 5, vr_ne = 6, vr_in[3] = {10, 11, 12}, vr_w = 22;
    const fmi2Integer n = atoi(argv[3]);
    const fmi2Integer ne = argc == 5 ? atoi(argv[4]) : 0;
    const fmi2Real zero = 0.0, in[3] = {P, 0.0, v};
    CHECK(p_fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(p_fmi2EnterInitializationMode(c));
    CHECK(p_fmi2SetInteger(c, &vr_n, 1, &n));
    CHECK(p_fmi2SetInteger(c, &vr_ne, 1, &ne));
    CHECK(p_fmi2SetReal(c, &vr_c, 1, &zero));
    CHECK(p_fmi2ExitInitializationMode(c));
    CHECK(p_fmi2SetReal(c, vr_in, 3, in));
    double t = 0.0;
    for (int k = 0; (k + 1) * h <= L / v; k++) {
        CHECK(p_fmi2DoStep(c, t, h, fmi2True));
        t = (k + 1) * h;
        double w;
        CHECK(p_fmi2GetReal(c, &vr_w, 1, &w));
        printf("%.17g %.17g\n", t, w);
    }
    CHECK(p_fmi2Terminate(c));
    p_fmi2FreeInstance(c);
    dlclose(lib);
    return 0;
}
