/* A minimal FMI 2.0 co-simulation host for Windows (cross-compiled with mingw-w64, run
 * under wine by tools/win64_check.py): loads an FMU's binaries/win64 DLL, instantiates it,
 * runs N_STEPS steps of STEP seconds with the start values, and prints the listed Real
 * variables at the end, one "%.17g" per line. Exit status 0 only if every call returned
 * fmi2OK or fmi2Warning.
 *
 * usage: win64_host DLL GUID RESOURCE_URI N_STEPS STEP VR...
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <windows.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list args;
    (void)env;
    (void)category;
    if (status == fmi2OK) return;
    va_start(args, message);
    fprintf(stderr, "[%s] ", name);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

static FARPROC need(HMODULE lib, const char *name) {
    FARPROC f = GetProcAddress(lib, name);
    if (!f) {
        fprintf(stderr, "missing %s\n", name);
        exit(3);
    }
    return f;
}

#define CHECK(call, what)                                          \
    do {                                                           \
        fmi2Status s_ = (call);                                    \
        if (s_ > fmi2Warning) {                                    \
            fprintf(stderr, "%s returned status %d\n", what, (int)s_); \
            return 1;                                              \
        }                                                          \
    } while (0)

int main(int argc, char **argv) {
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    HMODULE lib;
    fmi2Component c;
    long n, k;
    double h;
    int i, n_vr = argc - 6;
    fmi2ValueReference vr[64];
    double value[64];
    if (argc < 7 || n_vr > 64) {
        fprintf(stderr, "usage: %s DLL GUID RESOURCE_URI N_STEPS STEP VR...\n", argv[0]);
        return 2;
    }
    n = atol(argv[4]);
    h = atof(argv[5]);
    for (i = 0; i < n_vr; i++) vr[i] = (fmi2ValueReference)strtoul(argv[6 + i], NULL, 10);
    lib = LoadLibraryA(argv[1]);
    if (!lib) {
        fprintf(stderr, "LoadLibrary %s failed (%lu)\n", argv[1], (unsigned long)GetLastError());
        return 3;
    }
    {
        fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)(void *)need(lib, "fmi2Instantiate");
        fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)(void *)need(lib, "fmi2SetupExperiment");
        fmi2EnterInitializationModeTYPE *enter =
            (fmi2EnterInitializationModeTYPE *)(void *)need(lib, "fmi2EnterInitializationMode");
        fmi2ExitInitializationModeTYPE *exit_init =
            (fmi2ExitInitializationModeTYPE *)(void *)need(lib, "fmi2ExitInitializationMode");
        fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)(void *)need(lib, "fmi2DoStep");
        fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)(void *)need(lib, "fmi2GetReal");
        fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)(void *)need(lib, "fmi2Terminate");
        fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)(void *)need(lib, "fmi2FreeInstance");
        c = instantiate("win64", fmi2CoSimulation, argv[2], argv[3], &callbacks, fmi2False, fmi2False);
        if (!c) {
            fprintf(stderr, "fmi2Instantiate failed\n");
            return 1;
        }
        CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
        CHECK(enter(c), "fmi2EnterInitializationMode");
        CHECK(exit_init(c), "fmi2ExitInitializationMode");
        for (k = 0; k < n; k++) CHECK(do_step(c, k * h, h, fmi2True), "fmi2DoStep");
        CHECK(get_real(c, vr, (size_t)n_vr, value), "fmi2GetReal");
        for (i = 0; i < n_vr; i++) printf("%.17g\n", value[i]);
        CHECK(terminate(c), "fmi2Terminate");
        free_instance(c);
    }
    FreeLibrary(lib);
    return 0;
}
