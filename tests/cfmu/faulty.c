/* Faulty: an FMU that misbehaves on purpose, as third-party FMUs sometimes do, from the
 * first step that starts at or after t_fault (fault 0: never):
 *   1 segfault   writes through a null pointer (SIGSEGV)
 *   2 abort      abort() (SIGABRT), as a failed assert does
 *   3 hang       never returns from fmi2DoStep
 *   4 exit       exit(7) from inside fmi2DoStep
 *   5 error      logs "step from t = %g s refused: %s" with its printf arguments and
 *                returns fmi2Error
 *   6 flood      logs one message of flood_bytes bytes (a dump of its state), fmi2OK
 *   7 chatter    logs the same warning at every step, and one with the step count
 *                every 100 steps, fmi2OK
 *   8 exit crash steps right, but pins its library (RTLD_NODELETE, as PythonFMU's
 *                GNU-unique symbols do) and aborts in its destructor when the process
 *                ends: a library that crashes at exit() after a run that went well
 * Every step sleeps step_sleep seconds first (a slow model). y = t at the end of the
 * step, echo = u (feedthrough), n = the steps taken. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "variables.h"
#include "fmi2_cs.h"

static void model_reset(Instance *m) { (void)m; }

/* fault 8: set by a step, read when the process ends */
static int abort_at_exit = 0;

__attribute__((destructor)) static void at_the_end_of_the_process(void)
{
    if (abort_at_exit)
        abort();
}

static void pin_this_library(void)
{
    Dl_info info;
    if (!abort_at_exit && dladdr((void *)pin_this_library, &info) && info.dli_fname)
        dlopen(info.dli_fname, RTLD_NOW | RTLD_NODELETE);
    abort_at_exit = 1;
}

static void model_outputs(Instance *m)
{
    m->r[V_y] = m->time;
    m->r[V_echo] = m->r[V_u];
}

static void pause_for(double seconds)
{
    if (seconds <= 0.0)
        return;
    struct timespec ts = {(time_t)seconds, (long)((seconds - (double)(time_t)seconds) * 1e9)};
    while (nanosleep(&ts, &ts) != 0) {
    }
}

static fmi2Status model_step(Instance *m, double t, double h)
{
    pause_for(m->r[V_step_sleep]);
    int fault = m->i[V_fault];
    if (fault && t >= m->r[V_t_fault] - 1e-12) {
        switch (fault) {
        case 1: {
            volatile int *nowhere = NULL;
            *nowhere = 1;
            break;
        }
        case 2:
            abort();
        case 3:
            for (;;)
                pause_for(1.0);
        case 4:
            exit(7);
        case 5:
            LOG(m, fmi2Error, "logStatusError", "step from t = %g s refused: %s", t,
                "chamber pressure out of range");
            return fmi2Error;
        case 6: {
            size_t n = (size_t)m->i[V_flood_bytes];
            char *text = malloc(n + 1);
            if (!text)
                return fmi2Error;
            memset(text, 'x', n);
            text[n] = '\0';
            LOG(m, fmi2Warning, "logStatusWarning", "state dump: %s", text);
            free(text);
            break;
        }
        case 7:
            LOG(m, fmi2Warning, "logStatusWarning", "solver tolerance not met");
            if (m->i[V_n] % 100 == 0)
                LOG(m, fmi2Warning, "logStatusWarning", "%d steps, t = %.3f s", m->i[V_n], t);
            break;
        case 8:
            pin_this_library();
            break;
        }
    }
    m->i[V_n] += 1;
    m->time = t + h;
    return fmi2OK;
}
