/* A minimal FMI 2.0 co-simulation host in C, without Python (tests/test_fmu.py): what Simulink or
   OpenModelica do with the FMU, reduced to its calls.  Sets tau_1 = 0.5 N m, steps 0.1 s in 1 ms
   communication steps, prints tip_y. */
#include <dlfcn.h>
#include <stdio.h>
#include <stdarg.h>
#include <stdlib.h>
#include "fmi2Functions.h"
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String cat, fmi2String msg, ...) {
    va_list ap; va_start(ap, msg); printf("[%s %d] ", cat ? cat : "", status); vprintf(msg, ap); printf("\n"); va_end(ap);
}
int main(int argc, char **argv) {
    /* argv: 1 the binary, 2 the resources URI, 3 the guid, 4 the value reference of tau_1, 5 of tip_y */
    void *h = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!h) { printf("dlopen: %s\n", dlerror()); return 1; }
    fmi2InstantiateTYPE *inst = (fmi2InstantiateTYPE *)dlsym(h, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)dlsym(h, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)dlsym(h, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_ = (fmi2ExitInitializationModeTYPE *)dlsym(h, "fmi2ExitInitializationMode");
    fmi2DoStepTYPE *step = (fmi2DoStepTYPE *)dlsym(h, "fmi2DoStep");
    fmi2SetRealTYPE *setr = (fmi2SetRealTYPE *)dlsym(h, "fmi2SetReal");
    fmi2GetRealTYPE *getr = (fmi2GetRealTYPE *)dlsym(h, "fmi2GetReal");
    fmi2TerminateTYPE *term = (fmi2TerminateTYPE *)dlsym(h, "fmi2Terminate");
    fmi2FreeInstanceTYPE *freei = (fmi2FreeInstanceTYPE *)dlsym(h, "fmi2FreeInstance");
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = inst("arm", fmi2CoSimulation, argv[3], argv[2], &cb, fmi2False, fmi2True);
    if (!c) { printf("instantiate failed\n"); return 1; }
    fmi2ValueReference tau = atoi(argv[4]), tip = atoi(argv[5]);
    fmi2Real u = 0.5, y = 0;
    setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    enter(c); setr(c, &tau, 1, &u); exit_(c);
    for (int k = 0; k < 100; k++) {
        fmi2Real t = k * 1e-3, next = (k + 1) * 1e-3; /* the points as FMPy computes them */
        if (step(c, t, next - t, fmi2True) != fmi2OK) { printf("doStep failed\n"); return 1; }
    }
    getr(c, &tip, 1, &y);
    printf("tip_y %.17g\n", y);
    term(c); printf("terminated\n"); fflush(stdout); freei(c); printf("freed\n"); fflush(stdout);
    return 0;
}
