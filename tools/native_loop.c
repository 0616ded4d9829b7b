/* A minimal FMI 2.0 co-simulation host in C for tools/bench_native_loop.py: runs the
 * native closed loop Trajectory -> FGDSControllerNative <-> PSMPlant with the same
 * Gauss-Seidel order as fgds_fmu/cosim/master.py (controller, plant, trajectory), so the
 * cost of the FMUs themselves can be seen without any Python per step.
 *
 * usage: native_loop CONFIG N_STEPS STEP [breakdown]
 * CONFIG holds, per FMU (trajectory, controller, plant), one line
 *     <binary.so> <guid> <resource-uri>
 * then the value-reference lines, each "<name> <count> <vr>...":
 *     traj_out (12: q_ref, qd_ref, qdd_ref, F_e), ctl_in (18: the same four, then q, qd,
 *     in the controller's input order), ctl_tau (3), plant_tau (3), plant_fe (3),
 *     plant_q0 (3), q0 (3 values: written to plant_q0 before initialization), plant_out (6: q, qd),
 *     and optionally "plant_real <n>" then n pairs "<vr> <value>": more plant parameters.
 * Prints "us_per_step <x>" and "q_end <q1> <q2> <q3>". With "breakdown", each doStep is
 * also timed on its own and "us_do_step <controller> <plant> <trajectory>" printed, with
 * "us_timer" (the cost of one clock_gettime pair, already subtracted); the timers add to
 * us_per_step, so the total comes from a run without them.
 */
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

typedef struct {
    void *lib;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
} Fmu;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    (void)category;
    if (status > fmi2Warning) {
        va_list args;
        va_start(args, message);
        fprintf(stderr, "[%s] ", name);
        vfprintf(stderr, message, args);
        fprintf(stderr, "\n");
        va_end(args);
    }
}

static const fmi2CallbackFunctions CALLBACKS = {logger, calloc, free, NULL, NULL};

static void *symbol(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "missing %s\n", name);
        exit(2);
    }
    return f;
}

static void load(Fmu *f, const char *so, const char *guid, const char *uri, const char *name) {
    f->lib = dlopen(so, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) {
        fprintf(stderr, "dlopen %s: %s\n", so, dlerror());
        exit(2);
    }
    f->instantiate = (fmi2InstantiateTYPE *)symbol(f->lib, "fmi2Instantiate");
    f->setup = (fmi2SetupExperimentTYPE *)symbol(f->lib, "fmi2SetupExperiment");
    f->enter = (fmi2EnterInitializationModeTYPE *)symbol(f->lib, "fmi2EnterInitializationMode");
    f->exit_init = (fmi2ExitInitializationModeTYPE *)symbol(f->lib, "fmi2ExitInitializationMode");
    f->set_real = (fmi2SetRealTYPE *)symbol(f->lib, "fmi2SetReal");
    f->get_real = (fmi2GetRealTYPE *)symbol(f->lib, "fmi2GetReal");
    f->do_step = (fmi2DoStepTYPE *)symbol(f->lib, "fmi2DoStep");
    f->terminate = (fmi2TerminateTYPE *)symbol(f->lib, "fmi2Terminate");
    f->free_instance = (fmi2FreeInstanceTYPE *)symbol(f->lib, "fmi2FreeInstance");
    f->c = f->instantiate(name, fmi2CoSimulation, guid, uri, &CALLBACKS, fmi2False, fmi2False);
    if (!f->c) {
        fprintf(stderr, "instantiate %s failed\n", name);
        exit(2);
    }
    f->setup(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
}

static void check(fmi2Status s, const char *what, long k) {
    if (s > fmi2Warning) {
        fprintf(stderr, "%s failed at step %ld (status %d)\n", what, k, (int)s);
        exit(1);
    }
}

static int read_vrs(FILE *in, const char *name, fmi2ValueReference *vr, int expect) {
    char tag[64];
    int n, i;
    if (fscanf(in, "%63s %d", tag, &n) != 2 || strcmp(tag, name) != 0 || n != expect) {
        fprintf(stderr, "config: expected %s with %d entries\n", name, expect);
        exit(2);
    }
    for (i = 0; i < n; i++)
        if (fscanf(in, "%u", &vr[i]) != 1) exit(2);
    return n;
}

static double elapsed_us(const struct timespec *a, const struct timespec *b) {
    return (b->tv_sec - a->tv_sec) * 1e6 + (b->tv_nsec - a->tv_nsec) * 1e-3;
}

/* Run CALL, adding its wall time to spent[SLOT] when timing the breakdown. */
#define TIMED(SLOT, CALL)                                     \
    do {                                                      \
        struct timespec ta_, tb_;                             \
        if (breakdown) clock_gettime(CLOCK_MONOTONIC, &ta_);  \
        CALL;                                                 \
        if (breakdown) {                                      \
            clock_gettime(CLOCK_MONOTONIC, &tb_);             \
            spent[SLOT] += elapsed_us(&ta_, &tb_);            \
        }                                                     \
    } while (0)

int main(int argc, char **argv) {
    Fmu traj, ctl, plant;
    char so[3][4096], guid[3][256], uri[3][4096];
    fmi2ValueReference traj_out[12], ctl_in[18], ctl_tau[3], plant_tau[3], plant_fe[3], plant_q0[3], plant_out[6];
    fmi2ValueReference extra_vr[16];
    double extra_value[16];
    int n_extra = 0;
    double q0[3], traj_y[12], ctl_u[18], tau[3], plant_y[6], h;
    long n, k;
    int i;
    struct timespec t0, t1;
    double spent[3] = {0.0, 0.0, 0.0}, timer = 0.0;
    int breakdown;
    FILE *in;
    if (argc != 4 && !(argc == 5 && strcmp(argv[4], "breakdown") == 0)) {
        fprintf(stderr, "usage: %s CONFIG N_STEPS STEP [breakdown]\n", argv[0]);
        return 2;
    }
    breakdown = argc == 5;
    in = fopen(argv[1], "r");
    if (!in) return 2;
    for (i = 0; i < 3; i++)
        if (fscanf(in, "%4095s %255s %4095s", so[i], guid[i], uri[i]) != 3) return 2;
    read_vrs(in, "traj_out", traj_out, 12);
    read_vrs(in, "ctl_in", ctl_in, 18);
    read_vrs(in, "ctl_tau", ctl_tau, 3);
    read_vrs(in, "plant_tau", plant_tau, 3);
    read_vrs(in, "plant_fe", plant_fe, 3);
    read_vrs(in, "plant_q0", plant_q0, 3);
    if (fscanf(in, " q0 %lf %lf %lf", &q0[0], &q0[1], &q0[2]) != 3) return 2;
    read_vrs(in, "plant_out", plant_out, 6);
    if (fscanf(in, " plant_real %d", &n_extra) == 1) {
        if (n_extra < 0 || n_extra > 16) return 2;
        for (i = 0; i < n_extra; i++)
            if (fscanf(in, "%u %lf", &extra_vr[i], &extra_value[i]) != 2) return 2;
    }
    fclose(in);
    n = atol(argv[2]);
    h = atof(argv[3]);

    load(&traj, so[0], guid[0], uri[0], "trajectory");
    load(&ctl, so[1], guid[1], uri[1], "controller");
    load(&plant, so[2], guid[2], uri[2], "plant");
    check(plant.set_real(plant.c, plant_q0, 3, q0), "set q0", -1);
    if (n_extra) check(plant.set_real(plant.c, extra_vr, (size_t)n_extra, extra_value), "set plant_real", -1);
    check(traj.enter(traj.c), "init", -1);
    check(ctl.enter(ctl.c), "init", -1);
    check(plant.enter(plant.c), "init", -1);
    check(traj.exit_init(traj.c), "init", -1);
    check(ctl.exit_init(ctl.c), "init", -1);
    check(plant.exit_init(plant.c), "init", -1);
    check(traj.get_real(traj.c, traj_out, 12, traj_y), "get", -1);
    check(plant.get_real(plant.c, plant_out, 6, plant_y), "get", -1);

    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (k = 0; k < n; k++) {
        double t = k * h;
        memcpy(ctl_u, traj_y, sizeof traj_y);         /* q_ref, qd_ref, qdd_ref, F_e */
        memcpy(ctl_u + 12, plant_y, sizeof plant_y);  /* q, qd */
        check(ctl.set_real(ctl.c, ctl_in, 18, ctl_u), "controller set", k);
        TIMED(0, check(ctl.do_step(ctl.c, t, h, fmi2True), "controller step", k));
        check(ctl.get_real(ctl.c, ctl_tau, 3, tau), "controller get", k);
        check(plant.set_real(plant.c, plant_tau, 3, tau), "plant set", k);
        check(plant.set_real(plant.c, plant_fe, 3, traj_y + 9), "plant set", k);
        TIMED(1, check(plant.do_step(plant.c, t, h, fmi2True), "plant step", k));
        check(plant.get_real(plant.c, plant_out, 6, plant_y), "plant get", k);
        TIMED(2, check(traj.do_step(traj.c, t, h, fmi2True), "trajectory step", k));
        check(traj.get_real(traj.c, traj_out, 12, traj_y), "trajectory get", k);
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    printf("us_per_step %.4f\n", ((t1.tv_sec - t0.tv_sec) * 1e6 + (t1.tv_nsec - t0.tv_nsec) * 1e-3) / n);
    printf("q_end %.17g %.17g %.17g\n", plant_y[0], plant_y[1], plant_y[2]);
    if (breakdown) {
        struct timespec a, b;
        for (k = 0; k < n; k++) {
            clock_gettime(CLOCK_MONOTONIC, &a);
            clock_gettime(CLOCK_MONOTONIC, &b);
            timer += elapsed_us(&a, &b);
        }
        timer /= n;
        printf("us_timer %.4f\n", timer);
        printf("us_do_step %.4f %.4f %.4f\n", spent[0] / n - timer, spent[1] / n - timer, spent[2] / n - timer);
    }
    traj.terminate(traj.c);
    ctl.terminate(ctl.c);
    plant.terminate(plant.c);
    traj.free_instance(traj.c);
    ctl.free_instance(ctl.c);
    plant.free_instance(plant.c);
    return 0;
}
