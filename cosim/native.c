/*
 * The master's C side of FMUs loaded in its process: their logger, and a note of which
 * FMU a crash happened in. Built and loaded by cosim/native.py through ctypes, as
 * fastloop.c is; no Python API is used here.
 *
 * The logger. fmi2CallbackLogger is variadic: the FMU passes a printf format and its
 * arguments, and the host formats them (FMI 2.0 section 2.1.5). A ctypes callback cannot
 * take variadic arguments (fmpy's logger sees the format only: "error at t = %g s").
 * cosim_logger formats the message with vsnprintf into a buffer of MESSAGE_MAX bytes
 * (a longer one is cut there, its full length passed on) and hands it to the one sink
 * the master set (cosim_set_sink), a fixed-argument ctypes callback. A message that
 * is text rather than a format (see cosim_logger) is passed on as it is.
 *
 * The crash note. A fatal signal (SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT) in the
 * master's process is most often an FMU's. cosim_guard_install puts a handler before
 * the ones there (Python's faulthandler, whose traceback of the master's Python then
 * follows), which writes one line to stderr naming the signal and the FMU, found as the
 * first frame of the crashing stack whose code is in an FMU's directory (registered
 * with cosim_guard_register: the directory and the components using it), then hands
 * the signal on to the previous handler.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <execinfo.h>
#include <signal.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#define MESSAGE_MAX 4096

typedef void (*sink_fn)(void *env, const char *instance, int status, const char *category,
                        const char *text, size_t length);

static sink_fn sink;

void cosim_set_sink(sink_fn fn)
{
    sink = fn;
}

/* Whether a format has a %n conversion (a write through an argument): such a message
 * is not formatted but taken as it is. */
static int writes_through(const char *format)
{
    for (const char *p = strchr(format, '%'); p; p = strchr(p, '%')) {
        p++;
        if (*p == '%') {
            p++;
            continue;
        }
        p += strspn(p, "-+ #0'123456789.*$hlLqjzt");
        if (*p == 'n')
            return 1;
    }
    return 0;
}

/* An fmi2CallbackLogger. The environment is the master's number for the instance,
 * shifted left by one; its lowest bit set means "the message is text, not a format"
 * (FMUs made with PythonFMU pass their Python strings as the format, unescaped). */
void cosim_logger(void *env, const char *instance, int status, const char *category,
                  const char *message, ...)
{
    char text[MESSAGE_MAX];
    int n;
    if (!message) {
        text[0] = '\0';
        n = 0;
    } else if (((uintptr_t)env & 1) || !strchr(message, '%') || writes_through(message)) {
        n = snprintf(text, sizeof text, "%s", message);
    } else {
        va_list args;
        va_start(args, message);
        n = vsnprintf(text, sizeof text, message, args);
        va_end(args);
        if (n < 0)  /* a format vsnprintf refuses: the format itself */
            n = snprintf(text, sizeof text, "%s", message);
    }
    if (sink)
        sink(env, instance ? instance : "", status, category ? category : "", text,
             (size_t)(n < 0 ? 0 : n));
}

size_t cosim_message_max(void)
{
    return MESSAGE_MAX;
}

/* -- the crash note ---------------------------------------------------------------- */

#define MAX_FMUS 256
#define DIR_MAX 1024
#define NAMES_MAX 200

static struct {
    char dir[DIR_MAX];       /* the FMU's extraction directory, with a trailing '/' */
    size_t len;
    char names[NAMES_MAX];   /* "'car'" or "'car_1', 'car_2' and 62 more" */
} fmus[MAX_FMUS];
static volatile sig_atomic_t n_fmus;

static const int fatal[] = {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT};
#define N_FATAL (sizeof fatal / sizeof fatal[0])
static struct sigaction previous[N_FATAL];
static int installed;

static void say(const char *s)
{
    ssize_t r = write(STDERR_FILENO, s, strlen(s));
    (void)r;
}

static const char *signal_name(int sig)
{
    switch (sig) {
    case SIGSEGV: return "SIGSEGV (segmentation fault)";
    case SIGBUS: return "SIGBUS (bus error)";
    case SIGFPE: return "SIGFPE (arithmetic exception)";
    case SIGILL: return "SIGILL (illegal instruction)";
    case SIGABRT: return "SIGABRT (abort)";
    default: return "a fatal signal";
    }
}

static void on_fatal(int sig, siginfo_t *info, void *context)
{
    (void)info;
    (void)context;
    void *frames[128];
    int n = backtrace(frames, 128);
    int found = -1;
    for (int i = 0; i < n && found < 0; i++) {
        Dl_info where;
        if (!dladdr(frames[i], &where) || !where.dli_fname)
            continue;
        for (int k = 0; k < n_fmus; k++)
            if (strncmp(where.dli_fname, fmus[k].dir, fmus[k].len) == 0) {
                found = k;
                break;
            }
    }
    say("cosim: fatal: ");
    say(signal_name(sig));
    if (found >= 0) {
        say(" in the FMU of component ");
        say(fmus[found].names);
    } else {
        say(" outside the FMUs (in the master or a library it uses)");
    }
    say(" (the master dies with it; --isolate runs an FMU in a process of its own)\n");
    for (size_t k = 0; k < N_FATAL; k++)
        if (fatal[k] == sig)
            sigaction(sig, &previous[k], NULL);
    raise(sig);  /* blocked until this returns; then the previous handler, or death */
}

/* Put the handler in place (once); returns 0 on success. */
int cosim_guard_install(void)
{
    if (installed)
        return 0;
    void *warm[2];
    backtrace(warm, 2);  /* the first call may load libgcc: not in a signal handler */
    struct sigaction act;
    memset(&act, 0, sizeof act);
    act.sa_sigaction = on_fatal;
    act.sa_flags = SA_SIGINFO | SA_ONSTACK;
    sigemptyset(&act.sa_mask);
    for (size_t k = 0; k < N_FATAL; k++)
        if (sigaction(fatal[k], &act, &previous[k]) != 0)
            return -1;
    installed = 1;
    return 0;
}

/* Note that code loaded from under `dir` is the FMU of the components `names`. */
int cosim_guard_register(const char *dir, const char *names)
{
    int k = n_fmus;
    if (k >= MAX_FMUS || strlen(dir) + 2 > DIR_MAX)
        return -1;
    snprintf(fmus[k].dir, DIR_MAX, "%s%s", dir,
             dir[0] && dir[strlen(dir) - 1] == '/' ? "" : "/");
    fmus[k].len = strlen(fmus[k].dir);
    snprintf(fmus[k].names, NAMES_MAX, "%s", names);
    n_fmus = k + 1;
    return 0;
}

/* Forget the FMU registered for `dir` (its run is over). */
void cosim_guard_forget(const char *dir)
{
    size_t len = strlen(dir);
    for (int k = 0; k < n_fmus; k++)
        if (strncmp(fmus[k].dir, dir, len) == 0 && fmus[k].len <= len + 1) {
            fmus[k] = fmus[n_fmus - 1];
            n_fmus = n_fmus - 1;
            return;
        }
}
