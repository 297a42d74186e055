/*
 * libsins_fmufix.so: only the fix of pythonfmu 0.7.0's exit-time use-after-free, for *Python*
 * hosts of pythonfmu FMUs (python + fmpy, pytest, libcosimpy), which have their own interpreter:
 *   LD_PRELOAD=host/build/libsins_fmufix.so python ...
 * Non-Python hosts use libsins_pyembed.so instead (it contains the same definition). Why this
 * works: host/README.md ("Heap corruption at exit").
 */
void finalizePythonInterpreter(void) {}
