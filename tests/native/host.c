/*
 * Minimal FMI 2.0 co-simulation host without Python, for the shim tests.
 *
 *   host <binary.so> <resources-uri> <guid> <h> <n_steps> <in_vr> <in_value> <out_vr>...
 *
 * Instantiates the FMU, sets the input once, takes n_steps steps of h seconds and prints
 * "vr=value" for each output, then whether the process had libpython before the FMU was
 * loaded ("python_before=0|1"). Exit status 1 on any FMI error.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list ap;
    (void)env;
    va_start(ap, message);
    fprintf(stderr, "[%s %d %s] ", name ? name : "?", (int)status, category ? category : "");
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

#define SYM(T, name) T *name = (T *)dlsym(lib, #name); if (!name) return fail(#name)
#define CHECK(call) if ((call) > fmi2Warning) return fail(#call)

static int fail(const char *what)
{
    fprintf(stderr, "host: failed: %s\n", what);
    return 1;
}

int main(int argc, char **argv)
{
    if (argc < 9)
        return fail("usage: host so uri guid h n in_vr in_value out_vr...");
    int python_before = dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL;
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "host: %s\n", dlerror());
        return 1;
    }
    SYM(fmi2InstantiateTYPE, fmi2Instantiate);
    SYM(fmi2SetupExperimentTYPE, fmi2SetupExperiment);
    SYM(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode);
    SYM(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode);
    SYM(fmi2SetRealTYPE, fmi2SetReal);
    SYM(fmi2GetRealTYPE, fmi2GetReal);
    SYM(fmi2DoStepTYPE, fmi2DoStep);
    SYM(fmi2TerminateTYPE, fmi2Terminate);
    SYM(fmi2FreeInstanceTYPE, fmi2FreeInstance);

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, argv[3], argv[2], &cb,
                                      fmi2False, fmi2False);
    if (!c)
        return fail("fmi2Instantiate");
    double h = atof(argv[4]);
    int n = atoi(argv[5]);
    fmi2ValueReference in_vr = (fmi2ValueReference)atol(argv[6]);
    double in_value = atof(argv[7]);
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(fmi2EnterInitializationMode(c));
    CHECK(fmi2SetReal(c, &in_vr, 1, &in_value));
    CHECK(fmi2ExitInitializationMode(c));
    for (int i = 0; i < n; i++)
        CHECK(fmi2DoStep(c, i * h, h, fmi2True));
    for (int k = 8; k < argc; k++) {
        fmi2ValueReference vr = (fmi2ValueReference)atol(argv[k]);
        double v;
        CHECK(fmi2GetReal(c, &vr, 1, &v));
        printf("%u=%.17g\n", vr, v);
    }
    printf("python_before=%d\n", python_before);
    CHECK(fmi2Terminate(c));
    fmi2FreeInstance(c);
    dlclose(lib);
    return 0;
}
