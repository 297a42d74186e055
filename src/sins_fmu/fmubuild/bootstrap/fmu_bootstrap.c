/*
 * fmu_bootstrap.c: the Linux binary of a sins-fmu FMU (binaries/linux64/<Model>.so), built by
 * `sins-fmu build` with the system C compiler (sins_fmu.fmubuild.native). It makes a pythonfmu FMU
 * load in any host with no setup: no LD_PRELOAD, PYTHONHOME or PYTHONPATH, dlopen with RTLD_LOCAL.
 *
 * At the first fmi2Instantiate of the process it
 *  1. finds an interpreter: the one recorded at build time in resources/python_interpreter.txt
 *     (lines key=value: executable, libpython, version, site), else the Python executable named by
 *     SINS_FMU_PYTHON, else python3.X then python3 on PATH (default /usr/local/bin:/usr/bin:/bin);
 *     the two last are asked for the same keys (`python -I -c ...`);
 *  2. if no Python is in the process yet: dlopen()s its libpython with RTLD_GLOBAL (pythonfmu's
 *     library leaves the C-API symbols undefined), starts it once with an isolated configuration
 *     in UTF-8 mode (the host's locale may be "C": FMI strings and paths are UTF-8 all the same;
 *     the host's PYTHON* variables are ignored; program name = the recorded executable, so a
 *     virtual environment's pyvenv.cfg applies), releases the GIL and never finalizes it;
 *     in a Python host (fmpy, libcosimpy) the host's own interpreter is used as it is;
 *  3. adds the recorded site-packages (site.addsitedir, .pth files included) and checks that numpy
 *     imports (else: a logged error naming what is missing and where it looked, and NULL), and
 *     logs a warning if numba does not (the kernels then run uncompiled);
 *  4. dlopen()s pythonfmu's own library, kept next to this file as SINS_WRAPPED_LIB, RTLD_LOCAL.
 * Every FMI 2.0 function is forwarded to it, after the checks pythonfmu's library lacks (each of
 * which crashed the host before):
 *  - the resource location is decoded here (pythonfmu 0.7.0 only turns "%20" into a space and cuts
 *    "file://", so a folder with any other percent-encoded byte -- ', ", \, %, non-ASCII -- was
 *    not found, its findClass returned NULL without a Python error and the constructor called
 *    PyObject_Call(NULL): SIGSEGV); `file:///p`, `file://localhost/p`, `file:/p` and a plain
 *    `/p` are accepted, %XX decoded, the folder must hold slavemodule.txt and the slave script,
 *    and pythonfmu gets `file://<decoded path>` (a path containing "%20" itself is refused: pythonfmu
 *    would change it); a NULL or non-UTF-8 instance name or resource path is refused (pythonfmu
 *    builds Python strings from them and crashes on a NULL);
 *  - live instances and FMU states are kept in registries: fmi2FreeInstance of a freed or unknown
 *    component does nothing, any other call with one returns fmi2Error (no logger of it can be
 *    trusted, so nothing is logged); an FMU state that this library did not hand out (or that was
 *    freed) is refused with fmi2Error instead of being Py_DECREF'd;
 *  - fmi2DeSerializeFMUstate checks the fixed header of a serialized state (fmu_adapter.state:
 *    magic, format version, header and body lengths that add up to exactly the bytes given) and
 *    returns fmi2Error with a logged reason; the Python side checks the rest and, as its class-level
 *    hook cannot raise (pythonfmu's error path would drop references it cannot restore), returns a
 *    str naming the problem instead of a state, which is mapped to fmi2Error here; the instance
 *    stays usable. fmi2SerializeFMUstate checks the host's buffer size (pythonfmu copies as many
 *    bytes as the host says, reading past its own) and maps a state that could not be encoded
 *    (kind 1 of the format) to fmi2Error.
 * The first fmi2Instantiate of each FMU library is
 * serialised by a lock of that library; two different FMUs instantiated at the same moment from
 * two threads of a host without Python could both try to start it (hosts instantiate in turn). The component this library returns wraps
 * pythonfmu's: the callbacks pythonfmu gets carry a logger that never passes NULL to the host's
 * (pythonfmu 0.7.0 calls it with category NULL, see sins_compat.pythonfmu_binary).
 *
 * Built against the build interpreter's headers (PyConfig); every Python function is looked up
 * with dlsym, nothing links libpython (-Wl,--no-undefined keeps it so). An interpreter of another
 * major.minor version is refused with a message: this library's PyConfig layout, the bundled
 * extension modules of the recorded site-packages and pythonfmu's library are that version's.
 */
#define _GNU_SOURCE
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#ifndef SINS_WRAPPED_LIB
#define SINS_WRAPPED_LIB "libpythonfmu-export.so"
#endif
#define RECORD_FILE "python_interpreter.txt"
#define ENV_PYTHON "SINS_FMU_PYTHON"
#define EXPORT __attribute__((visibility("default")))

/* ---- FMI 2.0 types (fmi2TypesPlatform.h / fmi2FunctionTypes.h, standard values) ---------- */
typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef void* fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char* fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void* (*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void*);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* one instance: pythonfmu's component and the callbacks it was given (alive until free) */
typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host;     /* the host's callbacks */
    fmi2CallbackFunctions mine;     /* what pythonfmu gets: our logger, env = this struct */
    char name[256];
} Instance;

/* ---- registries of live instances and FMU states (a pointer set each, under reg_lock) ----- */
typedef struct { void** p; size_t n, cap; } PtrSet;
static pthread_mutex_t reg_lock = PTHREAD_MUTEX_INITIALIZER;
static PtrSet live_instances, live_states;

static int set_add(PtrSet* s, void* p) {
    int ok = 1;
    pthread_mutex_lock(&reg_lock);
    if (s->n == s->cap) {
        size_t cap = s->cap ? 2 * s->cap : 16;
        void** q = realloc(s->p, cap * sizeof *q);
        if (q) { s->p = q; s->cap = cap; } else ok = 0;
    }
    if (ok) s->p[s->n++] = p;
    pthread_mutex_unlock(&reg_lock);
    return ok;
}

static int set_find(PtrSet* s, void* p, int remove) {   /* 1 if p is in s (and removed if asked) */
    int found = 0;
    if (!p) return 0;
    pthread_mutex_lock(&reg_lock);
    for (size_t i = 0; i < s->n; i++) {
        if (s->p[i] != p) continue;
        found = 1;
        if (remove) s->p[i] = s->p[--s->n];
        break;
    }
    pthread_mutex_unlock(&reg_lock);
    return found;
}

/* ---- messages to the host's logger, never with a NULL string ------------------------------ */
static const char* category_of(fmi2Status st) {
    switch (st) {  /* the categories pythonfmu declares in modelDescription.xml */
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

/* the host formats `message` printf-style and no text here carries arguments: a lone '%' becomes
 * "%%"; "%%" stays (fmu_adapter already escapes its messages), so escaping twice changes nothing */
static void host_log(const fmi2CallbackFunctions* cb, const char* inst, fmi2Status st, const char* cat,
                     const char* text) {
    if (!cb || !cb->logger) return;
    if (!inst) inst = "";
    if (!cat) cat = category_of(st);
    if (!text) text = "";
    if (!strchr(text, '%')) { cb->logger(cb->componentEnvironment, inst, st, cat, text); return; }
    size_t n = strlen(text);
    char* esc = malloc(2 * n + 1);
    if (!esc) { cb->logger(cb->componentEnvironment, inst, st, cat, "(message dropped: out of memory)"); return; }
    char* w = esc;
    for (const char* r = text; *r; r++) {
        *w++ = *r;
        if (*r == '%') { *w++ = '%'; if (r[1] == '%') r++; }
    }
    *w = 0;
    cb->logger(cb->componentEnvironment, inst, st, cat, esc);
    free(esc);
}

static void host_logf(const fmi2CallbackFunctions* cb, const char* inst, fmi2Status st, const char* fmt, ...) {
    char buf[8192];
    va_list ap; va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    host_log(cb, inst, st, NULL, buf);
}

/* the logger pythonfmu calls: it passes its text as the format, with no arguments */
static void wrapped_logger(fmi2ComponentEnvironment env, fmi2String inst, fmi2Status st, fmi2String cat,
                           fmi2String msg, ...) {
    Instance* x = env;
    if (x) host_log(&x->host, inst ? inst : x->name, st, cat, msg);
}

/* ---- the interpreter ---------------------------------------------------------------------- */
#define MAXSITES 8
typedef struct {
    char executable[PATH_MAX], libpython[PATH_MAX], version[32];
    char sites[MAXSITES][PATH_MAX];
    int nsites;
} Interp;

static struct {  /* the Python C API, looked up in the process or in the loaded libpython */
    int (*IsInitialized)(void);
    const char* (*GetVersion)(void);
    void (*InitIsolatedConfig)(PyConfig*);
    void (*PreInitIsolatedConfig)(PyPreConfig*);
    PyStatus (*PreInitialize)(const PyPreConfig*);
    PyStatus (*SetBytesString)(PyConfig*, wchar_t**, const char*);
    void (*ConfigClear)(PyConfig*);
    PyStatus (*InitializeFromConfig)(const PyConfig*);
    int (*StatusException)(PyStatus);
    PyThreadState* (*SaveThread)(void);
    PyGILState_STATE (*GILEnsure)(void);
    void (*GILRelease)(PyGILState_STATE);
    PyObject* (*DictNew)(void);
    int (*DictSetItemString)(PyObject*, const char*, PyObject*);
    PyObject* (*DictGetItemString)(PyObject*, const char*);
    PyObject* (*GetBuiltins)(void);
    PyObject* (*UnicodeFromString)(const char*);
    const char* (*UnicodeAsUTF8)(PyObject*);
    PyObject* (*LongFromLong)(long);
    PyObject* (*RunString)(const char*, int, PyObject*, PyObject*, PyCompilerFlags*);
    void (*ErrPrint)(void);
    void (*DecRef)(PyObject*);
} py;

static int resolve_python(void* where, char* err, size_t errsz) {
#define SYM(field, name) if (!(*(void**)&py.field = dlsym(where, name))) { \
        snprintf(err, errsz, "%s not found in the interpreter's library", name); return 0; }
    SYM(IsInitialized, "Py_IsInitialized") SYM(GetVersion, "Py_GetVersion")
    SYM(InitIsolatedConfig, "PyConfig_InitIsolatedConfig") SYM(SetBytesString, "PyConfig_SetBytesString")
    SYM(PreInitIsolatedConfig, "PyPreConfig_InitIsolatedConfig") SYM(PreInitialize, "Py_PreInitialize")
    SYM(ConfigClear, "PyConfig_Clear") SYM(InitializeFromConfig, "Py_InitializeFromConfig")
    SYM(StatusException, "PyStatus_Exception") SYM(SaveThread, "PyEval_SaveThread")
    SYM(GILEnsure, "PyGILState_Ensure") SYM(GILRelease, "PyGILState_Release")
    SYM(DictNew, "PyDict_New") SYM(DictSetItemString, "PyDict_SetItemString")
    SYM(DictGetItemString, "PyDict_GetItemString") SYM(GetBuiltins, "PyEval_GetBuiltins")
    SYM(UnicodeFromString, "PyUnicode_FromString") SYM(UnicodeAsUTF8, "PyUnicode_AsUTF8")
    SYM(LongFromLong, "PyLong_FromLong") SYM(RunString, "PyRun_StringFlags")
    SYM(ErrPrint, "PyErr_Print") SYM(DecRef, "Py_DecRef")
#undef SYM
    return 1;
}

static PyObject* run_string(const char* code, int start, PyObject* g) {
    return py.RunString(code, start, g, g, NULL);
}

static void parse_record(Interp* ip, FILE* f) {
    char line[PATH_MAX + 64];
    while (fgets(line, sizeof line, f)) {
        line[strcspn(line, "\r\n")] = 0;
        char* eq = strchr(line, '=');
        if (line[0] == '#' || !eq) continue;
        *eq = 0;
        const char* v = eq + 1;
        if (!strcmp(line, "executable")) snprintf(ip->executable, sizeof ip->executable, "%s", v);
        else if (!strcmp(line, "libpython")) snprintf(ip->libpython, sizeof ip->libpython, "%s", v);
        else if (!strcmp(line, "version")) snprintf(ip->version, sizeof ip->version, "%s", v);
        else if (!strcmp(line, "site") && ip->nsites < MAXSITES) snprintf(ip->sites[ip->nsites++], PATH_MAX, "%s", v);
    }
}

static int usable(const Interp* ip, char* why, size_t whysz) {
    char want[32];
    snprintf(want, sizeof want, "%d.%d", PY_MAJOR_VERSION, PY_MINOR_VERSION);
    if (!ip->libpython[0]) { snprintf(why, whysz, "no libpython given"); return 0; }
    if (access(ip->libpython, R_OK)) { snprintf(why, whysz, "libpython %s not found", ip->libpython); return 0; }
    if (strcmp(ip->version, want)) { snprintf(why, whysz, "Python %s, this FMU needs %s", ip->version, want); return 0; }
    return 1;
}

/* ask a Python executable for the record's keys */
static int query_executable(const char* exe, Interp* ip) {
    if (strchr(exe, '\'')) return 0;
    char cmd[PATH_MAX + 1024];
    snprintf(cmd, sizeof cmd, "'%s' -I -c \"import sys, sysconfig, os; v = sysconfig.get_config_var; "
             "p = sysconfig.get_paths(); print('executable=' + sys.executable); "
             "print('libpython=' + os.path.join(v('LIBDIR') or '', v('INSTSONAME') or '')); "
             "print('version=%%d.%%d' %% sys.version_info[:2]); "
             "[print('site=' + s) for s in dict.fromkeys([p['purelib'], p['platlib']])]\" 2>/dev/null", exe);
    FILE* f = popen(cmd, "r");
    if (!f) return 0;
    memset(ip, 0, sizeof *ip);
    parse_record(ip, f);
    return pclose(f) == 0 && ip->libpython[0];
}

static int on_path(const char* name, char* out, size_t outsz) {
    const char* path = getenv("PATH");
    if (!path || !*path) path = "/usr/local/bin:/usr/bin:/bin";
    for (const char* p = path; *p; ) {
        size_t n = strcspn(p, ":");
        snprintf(out, outsz, "%.*s/%s", (int)n, p, name);
        if (n && !access(out, X_OK)) return 1;
        p += n + (p[n] == ':');
    }
    return 0;
}

/* where this library sits: .../binaries/linux64 */
static void own_dir(char* out, size_t outsz) {
    Dl_info info;
    char buf[PATH_MAX];
    out[0] = 0;
    if (dladdr((void*)&own_dir, &info) && info.dli_fname && realpath(info.dli_fname, buf)) {
        char* slash = strrchr(buf, '/');
        if (slash) *slash = 0;
        snprintf(out, outsz, "%s", buf);
    }
}

/* the interpreter by the documented order; `looked` lists every place tried and why not */
static int find_interpreter(const char* bindir, Interp* ip, char* looked, size_t lookedsz) {
    char why[PATH_MAX + 64], rec[PATH_MAX + 64];
    size_t used = 0;
#define NOTE(...) (used += (size_t)snprintf(looked + used, used < lookedsz ? lookedsz - used : 0, __VA_ARGS__), \
                   used = used < lookedsz ? used : lookedsz)
    snprintf(rec, sizeof rec, "%s/../../resources/" RECORD_FILE, bindir);
    FILE* f = fopen(rec, "r");
    if (f) {
        memset(ip, 0, sizeof *ip);
        parse_record(ip, f);
        fclose(f);
        if (usable(ip, why, sizeof why)) return 1;
        NOTE("recorded interpreter (resources/" RECORD_FILE "): %s; ", why);
    } else {
        NOTE("recorded interpreter: resources/" RECORD_FILE " missing; ");
    }
    const char* env = getenv(ENV_PYTHON);
    if (env && *env) {
        if (query_executable(env, ip) && usable(ip, why, sizeof why)) return 1;
        NOTE(ENV_PYTHON "=%s: %s; ", env, ip->libpython[0] ? why : "not a working Python executable");
    } else {
        NOTE(ENV_PYTHON ": not set; ");
    }
    char name[32], exe[PATH_MAX];
    snprintf(name, sizeof name, "python%d.%d", PY_MAJOR_VERSION, PY_MINOR_VERSION);
    const char* names[] = {name, "python3"};
    for (int i = 0; i < 2; i++) {
        if (!on_path(names[i], exe, sizeof exe)) { NOTE("%s: not on PATH; ", names[i]); continue; }
        if (query_executable(exe, ip) && usable(ip, why, sizeof why)) return 1;
        NOTE("%s: %s; ", exe, ip->libpython[0] ? why : "not a working Python executable");
    }
    const char* path = getenv("PATH");
    NOTE("PATH=%s", path && *path ? path : "(unset: /usr/local/bin:/usr/bin:/bin)");
#undef NOTE
    return 0;
}

/* checks (and site-packages) run in the interpreter; result "O", "W<text>" or "E<text>" */
static const char PROBE[] =
    "import sys, site\n"
    "def _probe(sites, add):\n"
    "    if add or getattr(sys, '_sins_fmu_embedded', False):\n"
    "        sys._sins_fmu_embedded = True\n"
    "        for p in sites:\n"
    "            site.addsitedir(p)\n"
    "    try:\n"
    "        import numpy  # noqa: F401\n"
    "    except Exception as e:\n"
    "        return ('Enumpy cannot be imported by Python %s (%s): %s: %s; sys.path = %s'\n"
    "                % (sys.version.split()[0], sys.executable, type(e).__name__, e, sys.path))\n"
    "    try:\n"
    "        import numba  # noqa: F401\n"
    "    except Exception as e:\n"
    "        return ('Wnumba cannot be imported (%s: %s): the navigation kernels run uncompiled, '\n"
    "                'much slower (docs/other_tools.md); install numba into %s' % (type(e).__name__, e, sys.prefix))\n"
    "    return 'O'\n"
    "result = _probe([s for s in SITES.split('\\n') if s], ADD)\n";

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static int ready = 0;            /* 1: Python and pythonfmu's library are usable */
static int warned = 0;
static char failure[16384];      /* why not, once it failed */
static Interp interp;
static void* wrapped_lib = NULL;
static struct {
    void *fmi2Instantiate, *fmi2FreeInstance, *fmi2SetDebugLogging, *fmi2SetupExperiment,
        *fmi2EnterInitializationMode, *fmi2ExitInitializationMode, *fmi2Terminate, *fmi2Reset,
        *fmi2GetReal, *fmi2GetInteger, *fmi2GetBoolean, *fmi2GetString,
        *fmi2SetReal, *fmi2SetInteger, *fmi2SetBoolean, *fmi2SetString,
        *fmi2GetFMUstate, *fmi2SetFMUstate, *fmi2FreeFMUstate, *fmi2SerializedFMUstateSize,
        *fmi2SerializeFMUstate, *fmi2DeSerializeFMUstate, *fmi2GetDirectionalDerivative,
        *fmi2SetRealInputDerivatives, *fmi2GetRealOutputDerivatives, *fmi2DoStep, *fmi2CancelStep,
        *fmi2GetStatus, *fmi2GetRealStatus, *fmi2GetIntegerStatus, *fmi2GetBooleanStatus,
        *fmi2GetStringStatus;
} wrapped;

/* the probe's verdict; warning text (numba) into `warning` */
static int probe(int added, char* warning, size_t warnsz) {
    PyGILState_STATE g = py.GILEnsure();
    int ok = 0;
    PyObject* d = py.DictNew();
    PyObject* sites = NULL;
    char all[MAXSITES * (PATH_MAX + 1)] = "";
    for (int i = 0; i < interp.nsites; i++) { strcat(all, interp.sites[i]); strcat(all, "\n"); }
    if (d && (sites = py.UnicodeFromString(all))) {
        PyObject* add = py.LongFromLong(added);
        py.DictSetItemString(d, "__builtins__", py.GetBuiltins());
        py.DictSetItemString(d, "SITES", sites);
        py.DictSetItemString(d, "ADD", add);
        py.DecRef(add);
        PyObject* r = run_string(PROBE, Py_file_input, d);
        if (!r) {
            py.ErrPrint();
            snprintf(failure, sizeof failure, "the interpreter's start-up check failed (traceback on stderr)");
        } else {
            py.DecRef(r);
            PyObject* res = py.DictGetItemString(d, "result");   /* borrowed */
            const char* s = res ? py.UnicodeAsUTF8(res) : NULL;
            if (!s) snprintf(failure, sizeof failure, "the interpreter's start-up check gave no result");
            else if (s[0] == 'E') snprintf(failure, sizeof failure, "%s", s + 1);
            else { ok = 1; if (s[0] == 'W') snprintf(warning, warnsz, "%s", s + 1); }
        }
    } else {
        snprintf(failure, sizeof failure, "cannot allocate in the interpreter");
    }
    if (sites) py.DecRef(sites);
    if (d) py.DecRef(d);
    py.GILRelease(g);
    return ok;
}

static int start_python(const char* bindir) {
    char err[512];
    void* have = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    int host_python = have && ((int (*)(void))have)();
    if (host_python) {   /* a Python host, or another FMU started it: use it as it is */
        char rec[PATH_MAX + 64];   /* our site-packages, added if a bootstrap started Python */
        snprintf(rec, sizeof rec, "%s/../../resources/" RECORD_FILE, bindir);
        FILE* f = fopen(rec, "r");
        if (f) { parse_record(&interp, f); fclose(f); }
        if (!resolve_python(RTLD_DEFAULT, err, sizeof err)) {
            snprintf(failure, sizeof failure, "the process's Python: %s", err);
            return 0;
        }
        return 1;
    }
    char looked[8192];
    if (!find_interpreter(bindir, &interp, looked, sizeof looked)) {
        snprintf(failure, sizeof failure, "no Python %d.%d interpreter found; looked at: %s",
                 PY_MAJOR_VERSION, PY_MINOR_VERSION, looked);
        return 0;
    }
    void* lib = dlopen(interp.libpython, RTLD_NOW | RTLD_GLOBAL);
    if (!lib) {
        snprintf(failure, sizeof failure, "cannot load %s: %s", interp.libpython, dlerror());
        return 0;
    }
    if (!resolve_python(lib, err, sizeof err)) {
        snprintf(failure, sizeof failure, "%s: %s", interp.libpython, err);
        return 0;
    }
    if (py.IsInitialized()) return 1;
    /* UTF-8 mode, whatever the host's locale (a host run with env -i has LC_CTYPE "C"): FMI strings,
     * instance names and the resource folder are UTF-8, and with the C locale's ASCII file-system
     * encoding Python could not even import the slave script from a folder named in UTF-8; the
     * host's own locale is left alone (configure_locale = 0 in the isolated pre-configuration) */
    PyPreConfig pre;
    py.PreInitIsolatedConfig(&pre);
    pre.utf8_mode = 1;
    PyStatus pst = py.PreInitialize(&pre);
    if (py.StatusException(pst)) {
        snprintf(failure, sizeof failure, "Python %s (%s) does not pre-initialize: %s", interp.version,
                 interp.executable, pst.err_msg ? pst.err_msg : "unknown error");
        return 0;
    }
    PyConfig cfg;
    py.InitIsolatedConfig(&cfg);
    cfg.install_signal_handlers = 0;   /* leave SIGINT etc. to the host */
    cfg.parse_argv = 0;
    PyStatus st = py.SetBytesString(&cfg, &cfg.program_name, interp.executable);
    if (!py.StatusException(st)) st = py.InitializeFromConfig(&cfg);
    py.ConfigClear(&cfg);
    if (py.StatusException(st)) {
        snprintf(failure, sizeof failure, "Python %s (%s) does not start: %s", interp.version, interp.executable,
                 st.err_msg ? st.err_msg : "unknown error");
        return 0;
    }
    py.SaveThread();   /* release the GIL: pythonfmu takes it with PyGILState_Ensure */
    return 2;
}

static int load_wrapped(const char* bindir) {
    char path[PATH_MAX + 64];
    snprintf(path, sizeof path, "%s/" SINS_WRAPPED_LIB, bindir);
    wrapped_lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!wrapped_lib) {
        snprintf(failure, sizeof failure, "cannot load pythonfmu's library: %s", dlerror());
        return 0;
    }
#define W(name) if (!(wrapped.name = dlsym(wrapped_lib, #name))) { \
        snprintf(failure, sizeof failure, "%s has no %s", path, #name); return 0; }
    W(fmi2Instantiate) W(fmi2FreeInstance) W(fmi2SetDebugLogging) W(fmi2SetupExperiment)
    W(fmi2EnterInitializationMode) W(fmi2ExitInitializationMode) W(fmi2Terminate) W(fmi2Reset)
    W(fmi2GetReal) W(fmi2GetInteger) W(fmi2GetBoolean) W(fmi2GetString)
    W(fmi2SetReal) W(fmi2SetInteger) W(fmi2SetBoolean) W(fmi2SetString)
    W(fmi2GetFMUstate) W(fmi2SetFMUstate) W(fmi2FreeFMUstate) W(fmi2SerializedFMUstateSize)
    W(fmi2SerializeFMUstate) W(fmi2DeSerializeFMUstate) W(fmi2GetDirectionalDerivative)
    W(fmi2SetRealInputDerivatives) W(fmi2GetRealOutputDerivatives) W(fmi2DoStep) W(fmi2CancelStep)
    W(fmi2GetStatus) W(fmi2GetRealStatus) W(fmi2GetIntegerStatus) W(fmi2GetBooleanStatus)
    W(fmi2GetStringStatus)
#undef W
    return 1;
}

/* once per process (per FMU library); 1 if ready, else `failure` says why */
static int set_up(char* warning, size_t warnsz) {
    if (ready) return 1;
    if (failure[0]) return 0;   /* do not retry a failed start: it would fail the same way */
    char bindir[PATH_MAX];
    own_dir(bindir, sizeof bindir);
    if (!bindir[0]) { snprintf(failure, sizeof failure, "cannot find this library's own folder (dladdr)"); return 0; }
    int started = start_python(bindir);
    if (!started || !probe(started == 2, warning, warnsz) || !load_wrapped(bindir)) return 0;
    ready = 1;
    return 1;
}

/* ---- the resource location -------------------------------------------------------------- */
static int hexval(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* 1 if the NUL-terminated s is well-formed UTF-8 (no overlong forms, surrogates or > U+10FFFF) */
static int is_utf8(const char* s) {
    const unsigned char* u = (const unsigned char*)s;
    while (*u) {
        unsigned c = *u, n, cp;
        if (c < 0x80) { u++; continue; }
        if (c >= 0xC2 && c <= 0xDF) { n = 1; cp = c & 0x1F; }
        else if (c >= 0xE0 && c <= 0xEF) { n = 2; cp = c & 0x0F; }
        else if (c >= 0xF0 && c <= 0xF4) { n = 3; cp = c & 0x07; }
        else return 0;
        for (unsigned k = 1; k <= n; k++) {
            if ((u[k] & 0xC0) != 0x80) return 0;
            cp = (cp << 6) | (u[k] & 0x3F);
        }
        if ((n == 2 && (cp < 0x800 || (cp >= 0xD800 && cp <= 0xDFFF))) || (n == 3 && (cp < 0x10000 || cp > 0x10FFFF)))
            return 0;
        u += n + 1;
    }
    return 1;
}

/* the folder named by an FMI resource location (file:///p, file://localhost/p, file:/p or a plain
 * absolute path /p), percent-decoded: %XX with two hex digits is the byte XX, any other '%' stays
 * (a host that passes a raw path); 0 and `why` if it is not a usable folder of this FMU */
static int resource_folder(const char* uri, char* out, size_t outsz, char* why, size_t whysz) {
    const char* p;
    if (!uri) { snprintf(why, whysz, "no resource location given (NULL)"); return 0; }
    if (!strncmp(uri, "file://", 7)) {
        p = uri + 7;
        if (!strncmp(p, "localhost/", 10)) p += 9;
        else if (*p != '/') { snprintf(why, whysz, "resource location '%.400s' names a host, not a local folder", uri); return 0; }
    } else if (!strncmp(uri, "file:", 5)) {
        p = uri + 5;
    } else {
        p = uri;
    }
    if (*p != '/') { snprintf(why, whysz, "resource location '%.400s' is not a file URI of an absolute path", uri); return 0; }
    size_t n = 0;
    for (; *p; p++) {
        char c = *p;
        int hi, lo;
        if (c == '%' && (hi = hexval(p[1])) >= 0 && (lo = hexval(p[2])) >= 0) {
            c = (char)(hi * 16 + lo);
            p += 2;
            if (!c) { snprintf(why, whysz, "resource location '%.400s' encodes a NUL byte (%%00)", uri); return 0; }
        }
        if (n + 1 >= outsz) { snprintf(why, whysz, "resource location '%.400s' is longer than PATH_MAX", uri); return 0; }
        out[n++] = c;
    }
    while (n > 1 && out[n - 1] == '/') n--;
    out[n] = 0;
    if (!is_utf8(out)) { snprintf(why, whysz, "resource folder '%.400s' is not UTF-8 (Python cannot name it)", out); return 0; }
    if (strstr(out, "%20")) {
        snprintf(why, whysz, "resource folder '%.400s' contains \"%%20\", which pythonfmu 0.7.0 turns into a space; "
                 "extract the FMU into a folder without it", out);
        return 0;
    }
    /* what pythonfmu reads next; without it its findClass returns NULL and its constructor crashes */
    char file[PATH_MAX + 64], module[256] = "";
    snprintf(file, sizeof file, "%s/slavemodule.txt", out);
    FILE* f = fopen(file, "r");
    if (!f) { snprintf(why, whysz, "resource folder '%.400s' has no readable slavemodule.txt (is it this FMU's resources folder?)", out); return 0; }
    if (!fgets(module, sizeof module, f)) module[0] = 0;
    fclose(f);
    module[strcspn(module, "\r\n")] = 0;
    if (!module[0] || strchr(module, '/')) { snprintf(why, whysz, "'%.400s' names no slave module", file); return 0; }
    snprintf(file, sizeof file, "%s/%s.py", out, module);
    if (access(file, R_OK)) { snprintf(why, whysz, "slave script '%.400s' is missing", file); return 0; }
    return 1;
}

/* ---- the FMI 2.0 functions ---------------------------------------------------------------- */
EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                                     const fmi2CallbackFunctions* functions, fmi2Boolean visible,
                                     fmi2Boolean loggingOn) {
    char warning[2048] = "", why[1024], folder[PATH_MAX], uri[PATH_MAX + 16];
    if (!name || !is_utf8(name)) {
        host_log(functions, name && is_utf8(name) ? name : "", fmi2Error, NULL,
                 name ? "fmi2Instantiate: instanceName is not UTF-8" : "fmi2Instantiate: instanceName is NULL");
        return NULL;
    }
    if (!resource_folder(resources, folder, sizeof folder, why, sizeof why)) {
        for (char* p = why; *p; p++) if ((unsigned char)*p < 0x20) *p = ' ';   /* one line, whatever the path holds */
        host_logf(functions, name, fmi2Error, "fmi2Instantiate: %s", why);
        return NULL;
    }
    snprintf(uri, sizeof uri, "file://%s", folder);
    pthread_mutex_lock(&lock);
    int ok = set_up(warning, sizeof warning);
    int warn = ok && warning[0] && !warned;
    if (warn) warned = 1;
    pthread_mutex_unlock(&lock);
    if (!ok) {
        host_logf(functions, name, fmi2Error, "fmi2Instantiate: %s", failure);
        return NULL;
    }
    if (warn) host_log(functions, name, fmi2Warning, NULL, warning);
    Instance* x = calloc(1, sizeof *x);
    if (!x) { host_log(functions, name, fmi2Error, NULL, "fmi2Instantiate: out of memory"); return NULL; }
    if (functions) x->host = *functions;
    snprintf(x->name, sizeof x->name, "%s", name);
    x->mine = x->host;
    x->mine.logger = wrapped_logger;   /* never NULL for pythonfmu, which calls it unchecked */
    x->mine.stepFinished = NULL;   /* pythonfmu never steps asynchronously */
    x->mine.componentEnvironment = x;
    x->inner = ((fmi2Component (*)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions*,
                                   fmi2Boolean, fmi2Boolean))wrapped.fmi2Instantiate)(
        name, type, guid ? guid : "", uri, &x->mine, visible, loggingOn);
    if (!x->inner) { free(x); return NULL; }
    if (!set_add(&live_instances, x)) {
        ((void (*)(fmi2Component))wrapped.fmi2FreeInstance)(x->inner);
        free(x);
        host_log(functions, name, fmi2Error, NULL, "fmi2Instantiate: out of memory");
        return NULL;
    }
    return x;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Instance* x = c;
    if (!set_find(&live_instances, x, 1)) return;   /* NULL, unknown or already freed: nothing to do */
    ((void (*)(fmi2Component))wrapped.fmi2FreeInstance)(x->inner);
    memset(x, 0, sizeof *x);
    free(x);
}

/* the component, if it is a live instance of this library (else the call returns fmi2Error) */
#define LIVE(c) Instance* x = c; if (!set_find(&live_instances, x, 0)) return fmi2Error;

/* the other functions: unwrap the component, call pythonfmu's */
#define FWD(fn, params, args) \
    typedef fmi2Status (*fn##_f) params; \
    EXPORT fmi2Status fn params { \
        LIVE(c) \
        return ((fn##_f)wrapped.fn) args; \
    }

FWD(fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]), (x->inner, on, n, cats))
FWD(fmi2SetupExperiment, (fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef, fmi2Real t1),
    (x->inner, tolDef, tol, t0, stopDef, t1))
FWD(fmi2EnterInitializationMode, (fmi2Component c), (x->inner))
FWD(fmi2ExitInitializationMode, (fmi2Component c), (x->inner))
FWD(fmi2Terminate, (fmi2Component c), (x->inner))
FWD(fmi2Reset, (fmi2Component c), (x->inner))
FWD(fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]), (x->inner, vr, n, v))
FWD(fmi2GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]), (x->inner, vr, n, v))
FWD(fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]), (x->inner, vr, n, v))
FWD(fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]), (x->inner, vr, n, v))
FWD(fmi2SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]), (x->inner, vr, n, v))
FWD(fmi2SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]), (x->inner, vr, n, v))
FWD(fmi2SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]), (x->inner, vr, n, v))
FWD(fmi2SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]), (x->inner, vr, n, v))
FWD(fmi2GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[],
                                   size_t nz, const fmi2Real dv[], fmi2Real dz[]), (x->inner, u, nu, z, nz, dv, dz))
FWD(fmi2SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
                                  const fmi2Real v[]), (x->inner, vr, n, order, v))
FWD(fmi2GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
                                   fmi2Real v[]), (x->inner, vr, n, order, v))
FWD(fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior), (x->inner, t, h, noSetPrior))
FWD(fmi2CancelStep, (fmi2Component c), (x->inner))
FWD(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status* v), (x->inner, k, v))
FWD(fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Real* v), (x->inner, k, v))
FWD(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer* v), (x->inner, k, v))
FWD(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Boolean* v), (x->inner, k, v))
FWD(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String* v), (x->inner, k, v))

/* ---- FMU states ----------------------------------------------------------------------------- */
/* the fixed header of a serialized state (fmu_adapter.state, all little-endian):
 * magic[8] "SINSFMUS", u16 format version, u16 kind (0 a state, 1 a state that could not be
 * encoded: the body is the reason), u32 header length (the body's offset), u64 body length */
#define STATE_MAGIC "SINSFMUS"
#define STATE_VERSION 1
#define STATE_FIXED 24

static unsigned long long le(const unsigned char* b, int n) {
    unsigned long long v = 0;
    for (int i = n - 1; i >= 0; i--) v = (v << 8) | b[i];
    return v;
}

static int state_header_ok(const unsigned char* b, size_t n, char* why, size_t whysz) {
    if (!b) { snprintf(why, whysz, "the serialized state is NULL"); return 0; }
    if (n < STATE_FIXED) {
        snprintf(why, whysz, "%zu bytes: shorter than the %d-byte header of a sins-fmu FMU state", n, STATE_FIXED);
        return 0;
    }
    if (memcmp(b, STATE_MAGIC, 8)) { snprintf(why, whysz, "%zu bytes: not a sins-fmu FMU state (no " STATE_MAGIC " magic)", n); return 0; }
    unsigned version = (unsigned)le(b + 8, 2), kind = (unsigned)le(b + 10, 2);
    unsigned long long head = le(b + 12, 4), body = le(b + 16, 8);
    if (version != STATE_VERSION) {
        snprintf(why, whysz, "FMU state format version %u; this FMU reads version %d", version, STATE_VERSION);
        return 0;
    }
    if (kind > 1) { snprintf(why, whysz, "FMU state of unknown kind %u", kind); return 0; }
    if (head < STATE_FIXED || head > n || body != n - head) {
        snprintf(why, whysz, "%zu bytes, but the header declares %llu + %llu (truncated, or trailing bytes)", n, head, body);
        return 0;
    }
    return 1;
}

static int known_state(Instance* x, fmi2FMUstate s, const char* fn) {
    if (set_find(&live_states, s, 0)) return 1;
    host_logf(&x->host, x->name, fmi2Error, "%s: %s FMU state", fn,
              s ? "unknown (never handed out by this FMU, or already freed)" : "NULL");
    return 0;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s) {
    LIVE(c)
    if (!s) { host_log(&x->host, x->name, fmi2Error, NULL, "fmi2GetFMUstate: NULL FMUstate pointer"); return fmi2Error; }
    fmi2FMUstate old = *s;
    if (set_find(&live_states, old, 1))   /* FMI: a state handed in is updated; here it is replaced */
        ((fmi2Status (*)(fmi2Component, fmi2FMUstate*))wrapped.fmi2FreeFMUstate)(x->inner, &old);
    *s = NULL;   /* anything else handed in is no state of ours: never touched */
    fmi2Status st = ((fmi2Status (*)(fmi2Component, fmi2FMUstate*))wrapped.fmi2GetFMUstate)(x->inner, s);
    if (st <= fmi2Warning && *s && !set_add(&live_states, *s)) {
        host_log(&x->host, x->name, fmi2Error, NULL, "fmi2GetFMUstate: out of memory");
        ((fmi2Status (*)(fmi2Component, fmi2FMUstate*))wrapped.fmi2FreeFMUstate)(x->inner, s);
        *s = NULL;
        return fmi2Error;
    }
    return st;
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    LIVE(c)
    if (!known_state(x, s, "fmi2SetFMUstate")) return fmi2Error;
    return ((fmi2Status (*)(fmi2Component, fmi2FMUstate))wrapped.fmi2SetFMUstate)(x->inner, s);
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s) {
    LIVE(c)
    if (!s || !*s) return fmi2OK;   /* FMI: freeing a NULL state does nothing */
    if (!set_find(&live_states, *s, 1)) {
        host_log(&x->host, x->name, fmi2Error, NULL,
                 "fmi2FreeFMUstate: unknown FMU state (never handed out by this FMU, or already freed)");
        return fmi2Error;
    }
    fmi2Status st = ((fmi2Status (*)(fmi2Component, fmi2FMUstate*))wrapped.fmi2FreeFMUstate)(x->inner, s);
    *s = NULL;
    return st;
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* n) {
    LIVE(c)
    if (!known_state(x, s, "fmi2SerializedFMUstateSize")) return fmi2Error;
    if (!n) { host_log(&x->host, x->name, fmi2Error, NULL, "fmi2SerializedFMUstateSize: NULL size pointer"); return fmi2Error; }
    return ((fmi2Status (*)(fmi2Component, fmi2FMUstate, size_t*))wrapped.fmi2SerializedFMUstateSize)(x->inner, s, n);
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    LIVE(c)
    if (!known_state(x, s, "fmi2SerializeFMUstate")) return fmi2Error;
    size_t need = 0;
    fmi2Status st = ((fmi2Status (*)(fmi2Component, fmi2FMUstate, size_t*))wrapped.fmi2SerializedFMUstateSize)(
        x->inner, s, &need);
    if (st > fmi2Warning) return st;
    if (!b || n < need) {
        host_logf(&x->host, x->name, fmi2Error, "fmi2SerializeFMUstate: a buffer of %zu bytes%s; the state needs %zu",
                  n, b ? "" : " (NULL)", need);
        return fmi2Error;
    }
    st = ((fmi2Status (*)(fmi2Component, fmi2FMUstate, fmi2Byte*, size_t))wrapped.fmi2SerializeFMUstate)(
        x->inner, s, b, need);
    if (st > fmi2Warning) return st;
    const unsigned char* u = (const unsigned char*)b;
    char why[512];
    if (!state_header_ok(u, need, why, sizeof why)) {
        host_logf(&x->host, x->name, fmi2Error, "fmi2SerializeFMUstate: the state was encoded wrongly: %s", why);
        return fmi2Error;
    }
    if (le(u + 10, 2) == 1) {   /* the state could not be encoded: the body says why */
        size_t head = (size_t)le(u + 12, 4), m = need - head;
        host_logf(&x->host, x->name, fmi2Error, "fmi2SerializeFMUstate: %.*s", (int)(m < 4000 ? m : 4000), b + head);
        return fmi2Error;
    }
    return st;
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* s) {
    LIVE(c)
    char why[4096];
    if (!s) { host_log(&x->host, x->name, fmi2Error, NULL, "fmi2DeSerializeFMUstate: NULL FMUstate pointer"); return fmi2Error; }
    if (!state_header_ok((const unsigned char*)b, n, why, sizeof why)) {
        host_logf(&x->host, x->name, fmi2Error, "fmi2DeSerializeFMUstate: %s", why);
        return fmi2Error;
    }
    fmi2FMUstate got = NULL;
    fmi2Status st = ((fmi2Status (*)(fmi2Component, const fmi2Byte*, size_t, fmi2FMUstate*))wrapped.fmi2DeSerializeFMUstate)(
        x->inner, b, n, &got);
    if (st > fmi2Warning) return st;
    if (!got) { host_log(&x->host, x->name, fmi2Error, NULL, "fmi2DeSerializeFMUstate: no state returned"); return fmi2Error; }
    /* a refusal of the Python side is a str naming the problem (fmu_adapter.state) */
    PyGILState_STATE g = py.GILEnsure();
    PyObject* o = (PyObject*)got;
    int refused = PyUnicode_Check(o);
    if (refused) {
        const char* text = py.UnicodeAsUTF8(o);
        snprintf(why, sizeof why, "%s", text ? text : "the state was refused");
        py.DecRef(o);
    }
    py.GILRelease(g);
    if (refused) {
        host_log(&x->host, x->name, fmi2Error, NULL, why);
        return fmi2Error;
    }
    if (!set_add(&live_states, got)) {
        host_log(&x->host, x->name, fmi2Error, NULL, "fmi2DeSerializeFMUstate: out of memory");
        ((fmi2Status (*)(fmi2Component, fmi2FMUstate*))wrapped.fmi2FreeFMUstate)(x->inner, &got);
        return fmi2Error;
    }
    *s = got;
    return st;
}
