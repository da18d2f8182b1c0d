/*
 * libpython shim for PythonFMU FMUs (FMI 2.0 co-simulation).
 *
 * PythonFMU's binary (shipped next to this one as binaries/linux64/pythonfmu-export.so)
 * leaves every Python C-API symbol undefined: it works inside a Python host (fmpy), but a
 * C/C++ host (libcosim, ecos, a plain dlopen) fails with "undefined symbol:
 * _Py_NoneStruct". This library is the FMU's binaries/linux64/<modelIdentifier>.so. On
 * first use it
 *   1. looks for a libpython already in the process (dlsym RTLD_DEFAULT) and, only if
 *      there is none, dlopen()s the one found at build time, RTLD_GLOBAL, so that the real
 *      library's Python symbols resolve against it;
 *   2. if nobody has initialised Python yet, initialises it with the build-time home and
 *      puts the build-time site-packages (the project's venv: numpy, scipy) in front of
 *      the base interpreter's, without signal handlers, and releases the GIL so that
 *      PythonFMU's PyGILState_Ensure works from any host thread;
 *   3. dlopen()s the real library and forwards every fmi2* call of the CS API to it,
 *      except the gets and sets it can serve itself (the fast path below).
 * The environment variables PNEUSIM_PYTHON_LIB, PNEUSIM_PYTHON_HOME and
 * PNEUSIM_SITE_PACKAGES (':'-separated) override the build-time paths.
 *
 * Why we initialise Python here rather than let PythonFMU do it: PythonFMU finalises the
 * interpreter when its last instance is freed, and numpy cannot be imported again after
 * Py_Finalize; an interpreter that the shim started stays up for the life of the process.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "shim_config.h" /* PNEUSIM_PYTHON_LIB, PNEUSIM_PYTHON_HOME, PNEUSIM_SITE_PACKAGES */
#include "shim_contract.h" /* the fast path's names and numbers, from fmus/base.py */

#define REAL_LIBRARY "pythonfmu-export.so"

/* Run once in __main__ after initialisation: put our site-packages (and their .pth
 * entries) just before the first site-packages of the base interpreter, as a venv
 * would see them. The list comes in an environment variable to avoid quoting paths. */
static const char SITE_SETUP[] =
    "def _pneusim_shim_paths():\n"
    "    import os, site, sys\n"
    "    sp = [p for p in os.environ.pop('_PNEUSIM_SHIM_SITE', '').split(os.pathsep) if p]\n"
    "    before = list(sys.path)\n"
    "    for p in sp:\n"
    "        site.addsitedir(p)\n"
    "    added = [p for p in sys.path if p not in before]\n"
    "    at = next((i for i, p in enumerate(before) if p.endswith('site-packages')),\n"
    "              len(before))\n"
    "    sys.path[:] = before[:at] + added + before[at:]\n"
    "_pneusim_shim_paths()\n"
    "del _pneusim_shim_paths\n";

static pthread_once_t load_once = PTHREAD_ONCE_INIT;
static void *real_handle = NULL;
static char load_error[PATH_MAX + 512] = "";
static void (*real_finalize)(void) = NULL;

/* PythonFMU 0.7.0 keeps its interpreter guard in a static std::shared_ptr `pyState`
 * and resets it again from a library destructor (finalizePythonInterpreter). At exit()
 * glibc runs the C++ static destructors (atexit handlers, freeing the shared_ptr's
 * control block) before the libraries' destructors, so that reset decrements a count
 * inside a freed 128-byte heap chunk: the intermittent "corrupted double-linked list"
 * at the end of a run (valgrind: invalid read in finalizePythonInterpreter of a block
 * freed by __run_exit_handlers). The library stays loaded until exit whatever the
 * host does (its GNU-unique symbols make it NODELETE). Resetting pyState here, before
 * its destructor, leaves the late reset with an empty pointer, which is harmless. */
static void release_real_state(void)
{
    if (real_finalize)
        real_finalize();
}

static void set_error(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(load_error, sizeof load_error, fmt, ap);
    va_end(ap);
}

static const char *setting(const char *env, const char *built_in)
{
    const char *v = getenv(env);
    return (v && *v) ? v : built_in;
}

/* Python symbol: from the process if libpython is global there, else from `lib`. */
static void *py_symbol(void *lib, const char *name)
{
    void *p = dlsym(RTLD_DEFAULT, name);
    return (p || !lib) ? p : dlsym(lib, name);
}

/* Set `name` to `value` for the duration of Py_InitializeEx; NULL old value = unset. */
static char *swap_env(const char *name, const char *value)
{
    const char *old = getenv(name);
    char *saved = old ? strdup(old) : NULL;
    if (value)
        setenv(name, value, 1);
    else
        unsetenv(name);
    return saved;
}

static int start_python(void *lib)
{
    int (*is_init)(void) = py_symbol(lib, "Py_IsInitialized");
    void (*init_ex)(int) = py_symbol(lib, "Py_InitializeEx");
    int (*run)(const char *) = py_symbol(lib, "PyRun_SimpleString");
    void *(*save_thread)(void) = py_symbol(lib, "PyEval_SaveThread");
    if (!is_init || !init_ex || !run || !save_thread) {
        set_error("pneusim shim: the Python library lacks the embedding API");
        return -1;
    }
    if (is_init())
        return 0; /* a Python host (e.g. fmpy): its interpreter and sys.path are used */
    /* A PYTHONHOME of the user's own wins over ours; ours is set only while Python
     * reads it, so child processes of the host do not inherit it. */
    const char *user_home = getenv("PYTHONHOME");
    char *old_home = swap_env("PYTHONHOME",
                              user_home ? user_home
                                        : setting("PNEUSIM_PYTHON_HOME", PNEUSIM_PYTHON_HOME));
    char *old_site = swap_env("_PNEUSIM_SHIM_SITE",
                              setting("PNEUSIM_SITE_PACKAGES", PNEUSIM_SITE_PACKAGES));
    init_ex(0); /* 0: leave the host's signal handlers alone */
    swap_env("PYTHONHOME", old_home);
    int rc = run(SITE_SETUP);
    swap_env("_PNEUSIM_SHIM_SITE", old_site);
    free(old_home);
    free(old_site);
    save_thread(); /* release the GIL; PythonFMU takes it per call */
    if (rc != 0) {
        set_error("pneusim shim: could not set up site-packages (see stderr)");
        return -1;
    }
    return 0;
}

static void *load_python(void)
{
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized"))
        return NULL; /* already in the process: never load a second libpython */
    const char *path = setting("PNEUSIM_PYTHON_LIB", PNEUSIM_PYTHON_LIB);
    /* NODELETE: an interpreter cannot be unloaded from a running process. */
    void *lib = dlopen(path, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE);
    if (!lib)
        set_error("pneusim shim: cannot load libpython (set PNEUSIM_PYTHON_LIB): %s",
                  dlerror());
    return lib;
}

static int real_library_path(char *out, size_t size)
{
    Dl_info info;
    if (!dladdr((void *)&real_library_path, &info) || !info.dli_fname) {
        set_error("pneusim shim: cannot find its own path (dladdr)");
        return -1;
    }
    const char *slash = strrchr(info.dli_fname, '/');
    int dir_len = slash ? (int)(slash - info.dli_fname) : 1;
    const char *dir = slash ? info.dli_fname : ".";
    if (snprintf(out, size, "%.*s/%s", dir_len, dir, REAL_LIBRARY) >= (int)size) {
        set_error("pneusim shim: path too long: %s", info.dli_fname);
        return -1;
    }
    return 0;
}

static void load(void)
{
    char path[PATH_MAX];
    void *lib = load_python();
    if (!lib && load_error[0])
        return;
    if (start_python(lib) != 0 || real_library_path(path, sizeof path) != 0)
        return;
    real_handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!real_handle) {
        set_error("pneusim shim: cannot load %s: %s", path, dlerror());
        return;
    }
    /* Registered after the real library's constructors, so it runs before its static
     * destructors at exit (see release_real_state). */
    real_finalize = (void (*)(void))dlsym(real_handle, "finalizePythonInterpreter");
    if (real_finalize)
        atexit(release_real_state);
}

static void *resolve(const char *name)
{
    pthread_once(&load_once, load);
    if (!real_handle)
        return NULL;
    void *fn = dlsym(real_handle, name);
    if (!fn)
        set_error("pneusim shim: %s has no %s", REAL_LIBRARY, name);
    return fn;
}

__attribute__((destructor)) static void unload(void)
{
    /* Mirror what the host would have done to the real library: unload it with us,
     * its interpreter guard released first (see release_real_state). */
    release_real_state();
    real_finalize = NULL;
    if (real_handle)
        dlclose(real_handle);
    real_handle = NULL;
}

/* ---- The fast path: Real values served from the unit's own array ---------------
 *
 * Our units (fmus/base.py, UnitSlave) keep every Real variable in one array of doubles
 * indexed by value reference, followed by FLAG_SLOTS flags: [n + SLOT_DIRTY] all outputs
 * stale, [n + SLOT_STALE] an input was set since the outputs were computed. While its
 * constructor runs (inside the real fmi2Instantiate, on the host's thread) a unit calls
 * pneusim_fast_register() with the interface it speaks, the array's address, n, one
 * flag byte per value reference (FAST_* bits) and itself. These names and numbers are
 * fmus/base.py's, written into shim_contract.h when the shim is built; a unit of
 * another FAST_INTERFACE gets no fast path, and the host a warning. The shim answers
 *   fmi2GetReal of Real variables from the array, after calling the unit's _sync() if a
 *     flag says the values asked for are stale (it recomputes the outputs and clears the
 *     flags; if it raises, the get goes to PythonFMU, which reports the error), and
 *   fmi2SetReal of Real inputs by writing the array and raising the STALE flag, without
 *     entering Python (with the gets, 16 of the 23 FMI calls per step of the pneumatic
 *     quarter car), and
 *   fmi2DoStep by calling the unit's _fast_step(t, h) itself (fast_step below),
 * without PythonFMU's per-call work (a Python list per call, a method looked up by name,
 * the log buffer cleared). Anything else (other types, parameters, FMU state, an unknown
 * value reference, a unit that did not register) goes to PythonFMU as before. The array lives as long as
 * the Python instance, which PythonFMU keeps until fmi2FreeInstance; fmi2Reset makes a
 * new instance, which registers again. FMI allows one thread per instance at a time,
 * and Python touches the array only inside calls on that instance, under the GIL. */
typedef struct {
    double *values;              /* NULL: no fast path for this instance */
    size_t n;
    const unsigned char *flags;
    void *slave;                 /* the Python instance (borrowed: PythonFMU owns it) */
} Fast;

/* The few C-API functions the fast path calls, looked up in the process at the first
 * registration (the unit registering runs in Python, so libpython is loaded). */
static struct {
    int (*gil_ensure)(void);
    void (*gil_release)(int);
    void *(*call_method)(void *, void *, ...);  /* PyObject_CallMethodObjArgs */
    void *(*intern)(const char *);               /* PyUnicode_InternFromString */
    void (*decref)(void *);                      /* Py_DecRef */
    void (*clear_error)(void);                   /* PyErr_Clear */
    void *(*float_from)(double);                 /* PyFloat_FromDouble */
    long (*as_long)(void *);                     /* PyLong_AsLong */
    void *none;                                  /* &_Py_NoneStruct */
    int (*matches)(void *);                      /* PyErr_ExceptionMatches */
    void **keyboard_interrupt;                   /* &PyExc_KeyboardInterrupt */
    void **system_exit;                          /* &PyExc_SystemExit */
    void (*fetch)(void **, void **, void **);    /* PyErr_Fetch */
    void (*restore)(void *, void *, void *);     /* PyErr_Restore */
    int (*add_pending)(int (*)(void *), void *); /* Py_AddPendingCall */
    void (*set_interrupt)(void);                 /* PyErr_SetInterrupt */
    void *sync_name;                             /* SYNC_METHOD, interned, never freed */
    void *step_name;                             /* STEP_METHOD, likewise */
} py;
static pthread_once_t py_once = PTHREAD_ONCE_INIT;

static void find_python_api(void)
{
    py.gil_ensure = (int (*)(void))dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    py.gil_release = (void (*)(int))dlsym(RTLD_DEFAULT, "PyGILState_Release");
    py.call_method = (void *(*)(void *, void *, ...))dlsym(RTLD_DEFAULT,
                                                            "PyObject_CallMethodObjArgs");
    py.intern = (void *(*)(const char *))dlsym(RTLD_DEFAULT, "PyUnicode_InternFromString");
    py.decref = (void (*)(void *))dlsym(RTLD_DEFAULT, "Py_DecRef");
    py.clear_error = (void (*)(void))dlsym(RTLD_DEFAULT, "PyErr_Clear");
    py.float_from = (void *(*)(double))dlsym(RTLD_DEFAULT, "PyFloat_FromDouble");
    py.as_long = (long (*)(void *))dlsym(RTLD_DEFAULT, "PyLong_AsLong");
    py.none = dlsym(RTLD_DEFAULT, "_Py_NoneStruct");
    py.matches = (int (*)(void *))dlsym(RTLD_DEFAULT, "PyErr_ExceptionMatches");
    py.keyboard_interrupt = (void **)dlsym(RTLD_DEFAULT, "PyExc_KeyboardInterrupt");
    py.system_exit = (void **)dlsym(RTLD_DEFAULT, "PyExc_SystemExit");
    py.fetch = (void (*)(void **, void **, void **))dlsym(RTLD_DEFAULT, "PyErr_Fetch");
    py.restore = (void (*)(void *, void *, void *))dlsym(RTLD_DEFAULT, "PyErr_Restore");
    py.add_pending = (int (*)(int (*)(void *), void *))dlsym(RTLD_DEFAULT,
                                                             "Py_AddPendingCall");
    py.set_interrupt = (void (*)(void))dlsym(RTLD_DEFAULT, "PyErr_SetInterrupt");
    if (py.gil_ensure && py.gil_release && py.call_method && py.intern && py.decref &&
        py.clear_error && py.float_from && py.as_long && py.none && py.matches &&
        py.keyboard_interrupt && py.system_exit && py.fetch && py.restore &&
        py.add_pending && py.set_interrupt) {
        /* from pneusim_fast_register, called by Python (ctypes.PyDLL keeps the GIL;
         * ensuring it again is harmless, and right for any other caller) */
        int gil = py.gil_ensure();
        py.sync_name = py.intern(SYNC_METHOD);
        py.step_name = py.intern(STEP_METHOD);
        py.gil_release(gil);
    }
}

/* The host's interrupts. A Python host's signal handlers run in its main thread at the
 * next bytecode of whatever Python code runs there, the units' included (most of a
 * step's time): a Ctrl-C raises KeyboardInterrupt, a handler that calls sys.exit()
 * SystemExit, inside _sync or _fast_step. Such an exception is the host's, not the
 * model's: the shim neither clears it nor lets it pass for a model error. It takes the
 * exception out of the call (C must not return into the host with one set) and gives it
 * back to the interpreter as a pending call, which raises it again in the main thread
 * as soon as that runs Python code: in a ctypes host (fmpy, our master, libcosimpy)
 * where the FMI call returns, as if it had raised there. The FMI call itself returns
 * fmi2Error (the get or step did not complete). No Python code may run in between (in
 * particular not a logger callback of the host's, which would take the exception and
 * lose it), so the unit's messages are not delivered then. A C host has no Python
 * signal handlers (the shim starts Python without them): this does not arise there. */
typedef struct {
    void *type, *value, *traceback;
} HeldError;

static int raise_held(void *arg)  /* the pending call: main thread, GIL held */
{
    HeldError *e = arg;
    py.restore(e->type, e->value, e->traceback);  /* steals the three references */
    free(e);
    return -1;  /* -1 with an exception set: it propagates from where Python is */
}

/* After a call of the unit's Python failed (GIL held): 1 if the exception was the
 * host's, now queued to be raised again in the host; 0 if the unit's, cleared. */
static int hand_back_interrupt(void)
{
    if (!py.matches(*py.keyboard_interrupt) && !py.matches(*py.system_exit)) {
        py.clear_error();
        return 0;
    }
    HeldError *e = malloc(sizeof *e);
    if (e) {
        py.fetch(&e->type, &e->value, &e->traceback);
        if (py.add_pending(raise_held, e) == 0)
            return 1;
        py.restore(e->type, e->value, e->traceback);
        free(e);
    }
    py.clear_error();
    py.set_interrupt();  /* no room in the queue: a SIGINT is what it was, mostly */
    return 1;
}

/* Bring the outputs up to date by calling the unit's _sync() (what PythonFMU's get_real
 * would do before reading them), without PythonFMU's list building and log handling.
 * Returns 1 if done, 0 if it failed (left for PythonFMU's get to raise again and
 * report), -1 if the host's interrupt came up in it (see hand_back_interrupt). */
static int fast_sync(const Fast *f)
{
    if (!f->slave || !py.sync_name)
        return 0;
    int gil = py.gil_ensure();
    void *r = py.call_method(f->slave, py.sync_name, NULL);
    int done = 1;
    if (r)
        py.decref(r);
    else
        done = hand_back_interrupt() ? -1 : 0;
    py.gil_release(gil);
    return done;
}

typedef struct {
    fmi2Component real;          /* PythonFMU's instance */
    const fmi2CallbackFunctions *functions;  /* the host's (FMI: valid until freed) */
    char *name;                  /* the instance name, for messages */
    Fast fast;
    int stepped;                 /* a fast step succeeded: last_time is the answer to */
    double last_time;            /* fmi2GetRealStatus(fmi2LastSuccessfulTime) */
} Instance;

/* The cached entry points of the hot calls (resolve() would look them up each time). */
static fmi2GetRealTYPE *real_get_real;
static fmi2SetRealTYPE *real_set_real;
static fmi2DoStepTYPE *real_do_step;

static __thread Fast pending;    /* set by pneusim_fast_register during instantiation */
static __thread long pending_interface;  /* what the unit registered with; 0: nothing */

/* The unit's registration. The interface comes first, so that a unit that passes
 * something else there (an older one passed the array) is told apart, not trusted. */
void pneusim_fast_register(long interface, double *values, size_t n,
                           const unsigned char *flags, void *slave)
{
    pending_interface = interface;
    if (interface != FAST_INTERFACE)
        return;                  /* no fast path; fmi2Instantiate tells the host */
    pthread_once(&py_once, find_python_api);
    pending.values = values;
    pending.n = n;
    pending.flags = flags;
    pending.slave = slave;
}

static const Fast no_fast;       /* all NULL: no fast path */

/* A message to the host's logger. `text` goes as the format (a host that drops the
 * varargs, as fmpy's does, would see only a "%s"), its '%' doubled. */
static void host_log(const fmi2CallbackFunctions *functions, fmi2String instance,
                     fmi2Status status, const char *category, const char *text)
{
    char buf[sizeof load_error * 2];
    size_t j = 0;
    for (const char *p = text; *p && j + 2 < sizeof buf; p++) {
        if (*p == '%')
            buf[j++] = '%';
        buf[j++] = *p;
    }
    buf[j] = '\0';
    if (functions && functions->logger)
        functions->logger(functions->componentEnvironment, instance, status, category,
                          buf);
    else
        fprintf(stderr, "%s\n", text);
}

static void take_pending(Instance *in, const fmi2CallbackFunctions *functions,
                         fmi2String instance)
{
    if (pending_interface != 0 && pending_interface != FAST_INTERFACE) {
        char text[256];
        snprintf(text, sizeof text,
                 "pneusim shim: the unit speaks fast-path interface %ld, this shim %ld: "
                 "every call goes through PythonFMU (rebuild the FMU)",
                 pending_interface, FAST_INTERFACE);
        host_log(functions, instance, fmi2Warning, "logStatusWarning", text);
    }
    in->fast = pending;
    pending = no_fast;
    pending_interface = 0;
}

/* 1: all of vr read from the array; 0: not (stale values, or not ours to serve). */
static int fast_read(const Fast *f, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    const double *x = f->values;
    if (x[f->n + SLOT_DIRTY] != 0.0)
        return 0;
    unsigned char stale = x[f->n + SLOT_STALE] != 0.0 ? FAST_FEEDTHROUGH : 0;
    for (size_t i = 0; i < n; i++) {
        fmi2ValueReference r = vr[i];
        if (r >= f->n || (f->flags[r] & (FAST_REAL | stale)) != FAST_REAL)
            return 0;
        v[i] = x[r];
    }
    return 1;
}

/* 1: served; 0: not (PythonFMU serves it); -1: the host's interrupt in _sync. */
static int fast_get(const Fast *f, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    if (!f->values)
        return 0;
    if (fast_read(f, vr, n, v))
        return 1;
    for (size_t i = 0; i < n; i++)  /* not ours to serve: leave it all to PythonFMU */
        if (vr[i] >= f->n || !(f->flags[vr[i]] & FAST_REAL))
            return 0;
    int synced = fast_sync(f);
    return synced < 0 ? -1 : synced && fast_read(f, vr, n, v);
}

/* fmi2DoStep by calling the unit's _fast_step(t, h) (UnitSlave.do_step with its errors
 * turned into a status), without PythonFMU's argument building and log handling. It
 * returns None: done, nothing to log; or an FMI status, the unit's messages waiting in
 * its log queue: an empty fmi2GetReal through PythonFMU then delivers them to the host's
 * logger as PythonFMU delivers all messages. If the host's interrupt comes up in it,
 * fmi2Error, with the interrupt handed back (hand_back_interrupt). 0: not handled here
 * (no fast path). */
static int fast_step(const Fast *f, fmi2Component real, double t, double h,
                     fmi2Status *status)
{
    if (!f->values || !f->slave || !py.step_name || !real_get_real)
        return 0;
    int gil = py.gil_ensure();
    void *a = py.float_from(t), *b = py.float_from(h);
    void *r = (a && b) ? py.call_method(f->slave, py.step_name, a, b, NULL) : NULL;
    if (a)
        py.decref(a);
    if (b)
        py.decref(b);
    long code = 0;
    int flush = 0;
    if (!r) {   /* _fast_step catches the unit's errors: the host's interrupt, or a
                 * broken interpreter */
        code = hand_back_interrupt() ? fmi2Error : fmi2Fatal;
    } else {
        if (r != py.none) {
            code = py.as_long(r);
            if (code == -1)  /* not an int: leave no exception behind */
                py.clear_error();
            flush = 1;
        }
        py.decref(r);
    }
    py.gil_release(gil);
    if (flush)
        real_get_real(real, NULL, 0, NULL);
    *status = (code >= fmi2OK && code <= fmi2Pending) ? (fmi2Status)code : fmi2Fatal;
    return 1;
}

static int fast_set(const Fast *f, const fmi2ValueReference vr[], size_t n,
                    const fmi2Real v[])
{
    double *x = f->values;
    if (!x)
        return 0;
    for (size_t i = 0; i < n; i++)
        if (vr[i] >= f->n || !(f->flags[vr[i]] & FAST_INPUT))
            return 0;
    for (size_t i = 0; i < n; i++)
        x[vr[i]] = v[i];
    if (n)
        x[f->n + SLOT_STALE] = 1.0;
    return 1;
}

/* ---- FMI 2.0 API -------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                              fmi2String fmuGUID, fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    fmi2InstantiateTYPE *fn = (fmi2InstantiateTYPE *)resolve("fmi2Instantiate");
    if (fn) {
        Instance *in = calloc(1, sizeof *in);
        if (!in)
            return NULL;
        pending = no_fast;
        pending_interface = 0;
        in->functions = functions;
        in->name = strdup(instanceName ? instanceName : "");
        in->real = fn(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions,
                      visible, loggingOn);
        take_pending(in, functions, in->name);
        if (!real_get_real)  /* fast_step delivers a unit's messages through it */
            real_get_real = (fmi2GetRealTYPE *)resolve("fmi2GetReal");
        if (!in->real) {
            free(in->name);
            free(in);
            return NULL;
        }
        return in;
    }
    host_log(functions, instanceName, fmi2Fatal, "logStatusFatal", load_error);
    return NULL;
}

void fmi2FreeInstance(fmi2Component c)
{
    fmi2FreeInstanceTYPE *fn = (fmi2FreeInstanceTYPE *)resolve("fmi2FreeInstance");
    if (!c)
        return;
    if (fn)
        fn(((Instance *)c)->real);
    free(((Instance *)c)->name);
    free(c);
}

#define REAL(c) (((Instance *)(c))->real)


fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       fmi2Real v[])
{
    if (!c)
        return fmi2Error;
    int served = fast_get(&((Instance *)c)->fast, vr, n, v);
    if (served)
        return served > 0 ? fmi2OK : fmi2Error;
    if (!real_get_real && !(real_get_real = (fmi2GetRealTYPE *)resolve("fmi2GetReal")))
        return fmi2Error;
    return real_get_real(REAL(c), vr, n, v);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real v[])
{
    if (!c)
        return fmi2Error;
    if (fast_set(&((Instance *)c)->fast, vr, n, v))
        return fmi2OK;
    if (!real_set_real && !(real_set_real = (fmi2SetRealTYPE *)resolve("fmi2SetReal")))
        return fmi2Error;
    return real_set_real(REAL(c), vr, n, v);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior)
{
    if (!c)
        return fmi2Error;
    Instance *in = c;
    fmi2Status status;
    if (fast_step(&in->fast, in->real, t, h, &status)) {
        if (status <= fmi2Warning) {  /* what PythonFMU's wrapper would have noted */
            in->stepped = 1;
            in->last_time = t + h;
        }
        return status;
    }
    if (!real_do_step && !(real_do_step = (fmi2DoStepTYPE *)resolve("fmi2DoStep")))
        return fmi2Error;
    return real_do_step(REAL(c), t, h, noPrior);
}

fmi2Status fmi2Reset(fmi2Component c)
{
    fmi2ResetTYPE *fn = (fmi2ResetTYPE *)resolve("fmi2Reset");
    if (!c || !fn)
        return fmi2Error;
    /* PythonFMU makes a new Python instance, which registers its own array */
    Instance *in = c;
    in->fast = no_fast;
    in->stepped = 0;
    pending = no_fast;
    pending_interface = 0;
    fmi2Status status = fn(in->real);
    take_pending(in, in->functions, in->name);
    return status;
}

/* Every other function returns fmi2Status: forward it to PythonFMU's instance, or
 * fmi2Error if the library is not loaded. */
#define FORWARD(NAME, PARAMS, ARGS)                                                      \
    fmi2Status NAME PARAMS                                                               \
    {                                                                                    \
        NAME##TYPE *fn = (NAME##TYPE *)resolve(#NAME);                                   \
        if (!c)                                                                          \
            return fmi2Error;                                                            \
        return fn ? fn ARGS : fmi2Error;                                                 \
    }

typedef const fmi2ValueReference VRs[];

FORWARD(fmi2SetDebugLogging,
        (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]), (REAL(c), on, n, cats))
FORWARD(fmi2SetupExperiment,
        (fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef,
         fmi2Real t1),
        (REAL(c), tolDef, tol, t0, stopDef, t1))
FORWARD(fmi2EnterInitializationMode, (fmi2Component c), (REAL(c)))
FORWARD(fmi2ExitInitializationMode, (fmi2Component c), (REAL(c)))
FORWARD(fmi2Terminate, (fmi2Component c), (REAL(c)))
FORWARD(fmi2GetInteger, (fmi2Component c, VRs vr, size_t n, fmi2Integer v[]), (REAL(c), vr, n, v))
FORWARD(fmi2GetBoolean, (fmi2Component c, VRs vr, size_t n, fmi2Boolean v[]), (REAL(c), vr, n, v))
FORWARD(fmi2GetString, (fmi2Component c, VRs vr, size_t n, fmi2String v[]), (REAL(c), vr, n, v))
FORWARD(fmi2SetInteger, (fmi2Component c, VRs vr, size_t n, const fmi2Integer v[]),
        (REAL(c), vr, n, v))
FORWARD(fmi2SetBoolean, (fmi2Component c, VRs vr, size_t n, const fmi2Boolean v[]),
        (REAL(c), vr, n, v))
FORWARD(fmi2SetString, (fmi2Component c, VRs vr, size_t n, const fmi2String v[]),
        (REAL(c), vr, n, v))
FORWARD(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (REAL(c), s))
FORWARD(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (REAL(c), s))
FORWARD(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (REAL(c), s))
FORWARD(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *size),
        (REAL(c), s, size))
FORWARD(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size),
        (REAL(c), s, b, size))
FORWARD(fmi2DeSerializeFMUstate,
        (fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s), (REAL(c), b, size, s))
FORWARD(fmi2GetDirectionalDerivative,
        (fmi2Component c, VRs vu, size_t nu, VRs vk, size_t nk, const fmi2Real dk[],
         fmi2Real dv[]),
        (REAL(c), vu, nu, vk, nk, dk, dv))
FORWARD(fmi2SetRealInputDerivatives,
        (fmi2Component c, VRs vr, size_t n, const fmi2Integer order[], const fmi2Real v[]),
        (REAL(c), vr, n, order, v))
FORWARD(fmi2GetRealOutputDerivatives,
        (fmi2Component c, VRs vr, size_t n, const fmi2Integer order[], fmi2Real v[]),
        (REAL(c), vr, n, order, v))
FORWARD(fmi2CancelStep, (fmi2Component c), (REAL(c)))
FORWARD(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status *v), (REAL(c), s, v))
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v)
{
    fmi2GetRealStatusTYPE *fn = (fmi2GetRealStatusTYPE *)resolve("fmi2GetRealStatus");
    if (!c)
        return fmi2Error;
    Instance *in = c;
    if (s == fmi2LastSuccessfulTime && in->stepped && v) {
        *v = in->last_time;  /* the fast steps bypass PythonFMU's own record of it */
        return fmi2OK;
    }
    return fn ? fn(in->real, s, v) : fmi2Error;
}
FORWARD(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer *v),
        (REAL(c), s, v))
FORWARD(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v),
        (REAL(c), s, v))
FORWARD(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String *v),
        (REAL(c), s, v))
