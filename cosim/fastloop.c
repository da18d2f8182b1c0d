/*
 * The master's inner loop in C: the micro-ticks of one base step of
 * cosim.algorithm.FixedStepAlgorithm, for phases made only of raw FMI calls.
 *
 * Per micro-tick m (phase m % cycle): every component due steps with
 * fmi2DoStep(t0 + (m + 1 - p) delta, p delta) and, if that succeeded, has its time
 * set to the tick's end; then the tick's gets and sets run in schedule order, a set
 * gathering its values from the master's vector y first, an Integer or Boolean get
 * copying its values to their slots of y after (a set of Reals through a unit
 * conversion computes y * factor + offset, rounded after each operation as numpy
 * does; a Real get with a watch stops the loop at a watched value that is NaN
 * or infinite). These are the calls, in the order, with the arithmetic, of the Python
 * executor in cosim/executor.py (which runs whatever this cannot: loops, non-Real
 * sets, instrumented slaves). A status above fmi2Warning stops the loop and is reported with where it
 * happened, for the Python side to raise the same error the Python executor would.
 * Built and loaded by cosim/fastloop.py through ctypes, whose mirrors of the structs
 * below are checked against pneusim_layout() on loading; no Python API is used here.
 */
#define _POSIX_C_SOURCE 199309L
#include <stddef.h>
#include <math.h>
#include <stdint.h>
#include <time.h>

typedef int (*step_fn)(void *c, double t, double h, int no_set_prior_state);
typedef int (*xfer_fn)(void *c, const unsigned int *vr, size_t n, void *values);

typedef struct {
    step_fn fn;
    void *c;
    long long period;          /* micro-ticks */
    double *time;              /* the slave's time: the tick's end after a good step */
} Stepper;

typedef struct {
    xfer_fn fn;
    void *c;
    const unsigned int *vr;
    size_t n;
    void *values;              /* a Real get: its slots of y; else the batch's buffer */
    const intptr_t *src;       /* a set of Reals: the slots of y to gather; else NULL */
    const intptr_t *dst;       /* an Integer/Boolean get: the slots of y it goes to */
    const double *factor;      /* a set through a conversion: y * factor + offset; */
    const double *offset;      /* else both NULL */
    const unsigned char *watch; /* a Real get: per value, 1 to stop at one that is not
                                  finite (its slots of the plan's watch); else NULL */
} Xfer;

typedef struct {
    const Stepper *steppers;
    size_t n_steppers;
    const Xfer *xfers;
    size_t n_xfers;
} Phase;

typedef struct {
    long long tick;            /* micro-tick at which the call failed */
    long long kind;            /* 1: a step, 2: a get or set, 3: a get's value not finite */
    long long index;           /* which stepper or transfer of that tick's phase */
    long long status;          /* the FMI status it returned (kind 3: which value) */
} Failure;

typedef struct {
    double seconds;            /* wall time inside the FMI calls */
    long long calls;
} Timer;

#define WARNING 1

/* The layout of the structs above, for cosim/fastloop.py to compare with its ctypes
 * mirrors before it runs anything: each struct's size and each field's offset. */
typedef struct {
    const char *name;          /* "Stepper" (its size) or "Stepper.fn" (an offset) */
    size_t value;
} Layout;

#define SIZE(T) {#T, sizeof(T)}
#define FIELD(T, f) {#T "." #f, offsetof(T, f)}

static const Layout layout[] = {
    SIZE(Stepper), FIELD(Stepper, fn), FIELD(Stepper, c), FIELD(Stepper, period),
    FIELD(Stepper, time),
    SIZE(Xfer), FIELD(Xfer, fn), FIELD(Xfer, c), FIELD(Xfer, vr), FIELD(Xfer, n),
    FIELD(Xfer, values), FIELD(Xfer, src), FIELD(Xfer, dst), FIELD(Xfer, factor),
    FIELD(Xfer, offset), FIELD(Xfer, watch),
    SIZE(Phase), FIELD(Phase, steppers), FIELD(Phase, n_steppers), FIELD(Phase, xfers),
    FIELD(Phase, n_xfers),
    SIZE(Failure), FIELD(Failure, tick), FIELD(Failure, kind), FIELD(Failure, index),
    FIELD(Failure, status),
    SIZE(Timer), FIELD(Timer, seconds), FIELD(Timer, calls),
};

/* Point *out at the layout table; return its length. */
size_t pneusim_layout(const Layout **out)
{
    *out = layout;
    return sizeof layout / sizeof layout[0];
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Add the time since `since` to *timer, if there is one (benchmarks: the master's own
 * share is the stepping time outside the FMI calls). */
static void tally(Timer *timer, double since)
{
    if (timer) {
        timer->seconds += now() - since;
        timer->calls += 1;
    }
}

/* Note where a call failed (see Failure); returns -1. */
static int fail(Failure *failure, long long *tick, long long m, long long kind, size_t i,
                int status)
{
    *tick = m;
    failure->tick = m;
    failure->kind = kind;
    failure->index = (long long)i;
    failure->status = status;
    return -1;
}

/* Run micro-ticks *tick .. end - 1; return 0, or -1 with *failure filled in (*tick is
 * then the failing tick). *time is the last communication point reached. timer: NULL,
 * or where to add the time spent inside the FMI calls. */
int pneusim_run_ticks(const Phase *phases, long long cycle, double *y, long long *tick,
                      long long end, double t0, double delta, double *time,
                      Failure *failure, Timer *timer)
{
    for (long long m = *tick; m < end; m++) {
        const Phase *ph = &phases[m % cycle];
        *time = t0 + (double)(m + 1) * delta;
        for (size_t i = 0; i < ph->n_steppers; i++) {
            const Stepper *s = &ph->steppers[i];
            double t = t0 + (double)(m + 1 - s->period) * delta;
            double h = (double)s->period * delta;
            double since = timer ? now() : 0.0;
            int status = s->fn(s->c, t, h, 1);
            tally(timer, since);
            if (status > WARNING)
                return fail(failure, tick, m, 1, i, status);
            *s->time = *time;
        }
        for (size_t i = 0; i < ph->n_xfers; i++) {
            const Xfer *x = &ph->xfers[i];
            if (x->factor)  /* two roundings: compiled with -ffp-contract=off */
                for (size_t k = 0; k < x->n; k++)
                    ((double *)x->values)[k] = y[x->src[k]] * x->factor[k] + x->offset[k];
            else if (x->src)
                for (size_t k = 0; k < x->n; k++)
                    ((double *)x->values)[k] = y[x->src[k]];
            double since = timer ? now() : 0.0;
            int status = x->fn(x->c, x->vr, x->n, x->values);
            tally(timer, since);
            if (status > WARNING)
                return fail(failure, tick, m, 2, i, status);
            if (x->watch)  /* before any set hands a NaN or inf on */
                for (size_t k = 0; k < x->n; k++)
                    if (x->watch[k] && !isfinite(((const double *)x->values)[k]))
                        return fail(failure, tick, m, 3, i, (int)k);
            if (x->dst)  /* fmi2Integer and fmi2Boolean are C ints */
                for (size_t k = 0; k < x->n; k++)
                    y[x->dst[k]] = (double)((const int *)x->values)[k];
        }
    }
    *tick = end;
    return 0;
}

/* Run n_steps whole base steps of per_step micro-ticks from *tick (a base-step
 * boundary), sampling after each: times[k] = the communication point, row k of rows
 * (n_rec values) = y[rec[j]], as the algorithm's sample() would. *done = steps completed
 * (their samples are valid also when a call of the next one failed). deadline > 0: stop
 * after the step that ends past it (CLOCK_MONOTONIC seconds, Python's time.monotonic),
 * so that the host gets control back soon enough (its signals, its file). Returns as
 * pneusim_run_ticks. */
int pneusim_run_steps(const Phase *phases, long long cycle, double *y, long long *tick,
                      long long per_step, long long n_steps, double t0, double delta,
                      double *time, Failure *failure, Timer *timer, const intptr_t *rec,
                      size_t n_rec, double *times, double *rows, long long *done,
                      double deadline)
{
    for (long long k = 0; k < n_steps; k++) {
        long long end = (*tick / per_step + 1) * per_step;
        if (pneusim_run_ticks(phases, cycle, y, tick, end, t0, delta, time, failure,
                              timer) != 0) {
            *done = k;
            return -1;
        }
        times[k] = *time;
        double *row = rows + (size_t)k * n_rec;
        for (size_t j = 0; j < n_rec; j++)
            row[j] = y[rec[j]];
        if (deadline > 0.0 && now() >= deadline) {
            *done = k + 1;
            return 0;
        }
    }
    *done = n_steps;
    return 0;
}
