/*
 * libsins_pyembed.so: start the embedded Python interpreter once per process, never finalize it.
 *
 * Preload it (LD_PRELOAD=.../libsins_pyembed.so) into any non-Python host of pythonfmu FMUs
 * (a C/C++ master, OMSimulator, Simulink on Linux). It links libpython, so it also supplies the
 * Python C-API symbols that pythonfmu's libpythonfmu-export.so leaves undefined, and its
 * constructor initialises the interpreter before main() and releases the GIL. pythonfmu's
 * per-library PyState then finds Py_IsInitialized() true and never calls Py_Initialize or
 * Py_Finalize itself, so no FMU library finalizes the interpreter under the other FMUs and under
 * the extension modules (numpy, scipy's OpenBLAS, numba/llvmlite) that stay loaded until exit.
 * The interpreter is reclaimed by the OS at process exit, like in every Python program that
 * exits with running extension threads. See host/README.md for the root cause.
 *
 * SINS_PYEMBED_INIT=0 keeps only the finalizePythonInterpreter fix (pythonfmu then starts and
 * finalizes the interpreter itself); in a process named python* (a Python host preloading this
 * library for that fix) the interpreter is never started here either.
 *
 * Environment: PYTHONHOME (the interpreter's prefix) and PYTHONPATH (site-packages holding the
 * FMUs' dependencies) as for any embedded interpreter. SINS_PYEMBED_QUIET=1 silences the
 * one-line note on stderr when an interpreter was already running.
 */
#define _GNU_SOURCE
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <errno.h>

static PyThreadState* main_state = NULL;

__attribute__((constructor)) static void sins_pyembed_init(void)
{
    const char* init = getenv("SINS_PYEMBED_INIT");
    if (init && init[0] == '0') {  /* only the finalizePythonInterpreter fix below */
        return;
    }
    /* a Python program (python, fmpy, ...) starts its own interpreter after this constructor */
    if (!strncmp(program_invocation_short_name, "python", 6) || Py_IsInitialized()) {
        return;
    }
    PyConfig config;
    PyConfig_InitPythonConfig(&config);
    config.install_signal_handlers = 0; /* leave SIGINT etc. to the host */
    config.parse_argv = 0;
    PyStatus st = Py_InitializeFromConfig(&config);
    PyConfig_Clear(&config);
    if (PyStatus_Exception(st)) {
        fprintf(stderr, "libsins_pyembed: cannot initialise Python: %s (check PYTHONHOME)\n",
                st.err_msg ? st.err_msg : "unknown error");
        return; /* the FMUs' fmi2Instantiate will then fail with a message */
    }
    /* release the GIL: every pythonfmu entry point takes it with PyGILState_Ensure */
    main_state = PyEval_SaveThread();
}

/* Deliberately no destructor calling Py_Finalize (see the header comment). */

/*
 * Interposes pythonfmu 0.7.0's exported finalizePythonInterpreter(). Its library calls it from an
 * ELF destructor (onLibraryUnload, .fini_array, through the PLT) to reset its static
 * std::shared_ptr<PyState>; but at exit (and at unload) the C++ static destructor of that
 * shared_ptr has already run (__cxa_atexit handlers run before _dl_fini), so the reset releases
 * a freed control block: a write into freed heap memory, once per FMU library, which corrupts
 * malloc's free lists ("corrupted double-linked list" at exit). The static destructor already
 * did the real work, so this definition - found first because this library is preloaded - does
 * nothing.
 */
void finalizePythonInterpreter(void) {}

/* for hosts that want to check the preload worked: returns 1 if this library started Python */
int sins_pyembed_started(void) { return main_state != NULL; }
