#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include <dlfcn.h>
#include <pthread.h>
#include <stdlib.h>

#include "python_host.h"

/*
 * Process exit.
 *
 * pythonfmu 0.7.0 (PySlaveInstance.cpp, since PR #213; upstream master still
 * has it) keeps the interpreter state in a file-scope std::shared_ptr<PyState>
 * pyState, made by the first fmi2Instantiate, and releases it in two places:
 *   (a) the shared_ptr's static destructor, registered with __cxa_atexit when the
 *       wrapper is loaded; exit() runs it with the other atexit handlers;
 *   (b) onLibraryUnload(), an __attribute__((destructor)) that calls the exported
 *       finalizePythonInterpreter() { pyState = nullptr; }; _dl_fini runs it after
 *       all atexit handlers.
 * At exit, (a) frees the 128-byte block of make_shared (control block first) but
 * leaves the dangling pointer in pyState; (b) then takes that pointer and
 * atomically decrements the use count at offset 8 of the freed block.  If glibc
 * made the block the head of a free chunk, offset 8 is the chunk's bk link, now
 * off by one: a later malloc or free that unlinks a chunk next to it in that
 * list aborts with "corrupted double-linked list" (seen in libgfortran's
 * destructor, which runs after (b)).  Every process that instantiated one of
 * our FMUs does the stray write; whether it aborts depends on the heap layout
 * (environment size, paths, hash seed, number of FMUs).
 *
 * Fix: the shim calls finalizePythonInterpreter() itself from an atexit handler
 * registered after the wrapper is loaded, so it runs before (a) (atexit handlers
 * run in reverse order of registration).  The PyState is released once, while
 * valid; (a) and (b) then find an empty pointer and do nothing.  The release
 * only joins the PyState's finished helper thread: the interpreter is the host's
 * (a Python host) or the shim's (a native host, load_libpython.c), never
 * pythonfmu's, so pythonfmu finalises nothing.
 *
 * The handler must run only at exit, never when a host dlcloses the FMU: dlclose
 * runs a library's atexit handlers (__cxa_finalize), and finalising Python then
 * would pull the interpreter from under the host's other FMUs (native hosts) and
 * make a reload re-initialise it.  So the shim first pins itself (RTLD_NODELETE,
 * like the wrapper it forwards to): once it has loaded a wrapper, both stay
 * mapped until the process ends, and a host that dlcloses and reloads the FMU
 * from the same path gets the same shim and wrapper again (so a changed FMU
 * binary needs a new path or a new process, as the wrapper always did).  Each
 * FMU copy in a process has its own shim and wrapper, hence its own handler for
 * its own pyState.
 *
 * Python gone.  After the handler, or once the interpreter is finalised or finalising (a
 * Python host runs Py_FinalizeEx before exit() runs the C handlers), hosts still call:
 * OMSimulator calls fmi2Terminate from a C++ static destructor after exit() began, a Python
 * host that skipped fmi2Terminate and fmi2FreeInstance after an error frees its instances
 * while it shuts down.  Any such call would take the GIL of a dead interpreter (SIGSEGV in
 * PyGILState_Ensure, from pythonfmu's py_safe_run or the direct path).  So python_gone() is
 * true from the handler on (its flag), and whenever Py_IsInitialized() is 0 or
 * Py_IsFinalizing() (_Py_IsFinalizing() before Python 3.13) is true; every FMI call checks it
 * first (fmi2_api.c) and then returns without touching Python, pythonfmu or the host's
 * logger (which may be gone too): fmi2FreeInstance frees only the shim's own memory,
 * fmi2Terminate and fmi2SetDebugLogging return fmi2OK (there is nothing left to terminate),
 * every call that needs the model fmi2Error, fmi2Instantiate NULL. */

typedef void FinalizePythonInterpreterTYPE(void);
static FinalizePythonInterpreterTYPE *p_finalizePythonInterpreter = NULL;

static volatile int after_exit = 0; /* set once the exit handler has run */

static void release_python_state_at_exit(void)
{
    after_exit = 1; /* from here on no FMI call reaches Python (python_gone) */
    p_finalizePythonInterpreter();
}

int python_released(void) { return after_exit; }

typedef int PyFlagTYPE(void);

static PyFlagTYPE *is_initialized = NULL, *is_finalizing = NULL;

/* Python's two flags, looked up once (pthread_once: no thread sees one pointer set and the other not yet).
 * An instance exists only once ensure_python has loaded Python, so by the first call on one they are there. */
static void find_python_flags(void)
{
    is_initialized = (PyFlagTYPE *)dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    is_finalizing = (PyFlagTYPE *)dlsym(RTLD_DEFAULT, "Py_IsFinalizing"); /* Python >= 3.13 */
    if (is_finalizing == NULL) {
        is_finalizing = (PyFlagTYPE *)dlsym(RTLD_DEFAULT, "_Py_IsFinalizing");
    }
}

static pthread_once_t python_flags_once = PTHREAD_ONCE_INIT;

int python_gone(void)
{
    if (after_exit) {
        return 1;
    }
    if (pthread_once(&python_flags_once, find_python_flags) != 0 || is_initialized == NULL) {
        return 1; /* no Python in the process: nothing an instance could be served with */
    }
    return !is_initialized() || (is_finalizing != NULL && is_finalizing());
}

/* Right after the wrapper is loaded (so after its static destructors were
 * registered): pin this library, self_path, and register the exit handler.  A
 * wrapper without finalizePythonInterpreter (another pythonfmu version) is left
 * alone. */
void release_python_state_at_exit_of(void *wrapper, const char *self_path)
{
    p_finalizePythonInterpreter = (FinalizePythonInterpreterTYPE *)dlsym(wrapper, "finalizePythonInterpreter");
    if (p_finalizePythonInterpreter == NULL) {
        return;
    }
    /* RTLD_NOLOAD: only add RTLD_NODELETE to this already loaded library */
    if (dlopen(self_path, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE) == NULL) {
        return; /* cannot happen for a loaded library; without the pin the handler could run at dlclose */
    }
    atexit(release_python_state_at_exit);
}
