/*
 * What comanip's FMI 2.0 shim (fmi2_shim.h) and FMI 3.0 shim (fmi3_shim.c) share: a Python for
 * pythonfmu's and pythonfmu3's wrappers in any host, and the process's exit.  Both wrappers expect
 * the Python C API in the process and keep their interpreter state in a file-scope
 * std::shared_ptr<PyState> released by finalizePythonInterpreter(); the same two files serve both:
 *
 *   load_libpython.c  libpython for native hosts, the embedded interpreter configured (PyConfig);
 *   process_exit.c    the wrapper's PyState released once at exit, and "Python gone" for late calls;
 *   wrapper_library.c the wrapper's own binary beside the FMU's, opened;
 *   folder_alias.c    a resources folder's path the wrappers can take (/proc/self/fd/<n> where not).
 */
#ifndef COMANIP_PYTHON_HOST_H
#define COMANIP_PYTHON_HOST_H

/* ---- load_libpython.c */
extern char shim_load_error[8192];
int ensure_python(void); /* 0 with shim_load_error set if libpython cannot be had */

/* ---- process_exit.c */
void release_python_state_at_exit_of(void *wrapper, const char *self_path);
int python_released(void); /* the shim's exit handler has run */
int python_gone(void);     /* ... or the interpreter is finalised or finalising: no call may reach Python */

/* ---- wrapper_library.c */
/* <dir>/<id>.so's <dir>/<id><suffix>, opened (NULL with shim_load_error set); *self_path: <dir>/<id>.so */
void *open_wrapper(const char *suffix, const char **self_path);
/* In a function returning int, with the wrapper's handle in `lib`: p_<f> = its function f, or return 0
 * with shim_load_error set.  Used with each API file's list of the wrapper's functions (INNER_FUNCTIONS). */
#define LOAD_WRAPPER_POINTER(f)                                                          \
    p_##f = (f##TYPE *)dlsym(lib, #f);                                                   \
    if (p_##f == NULL) {                                                                 \
        snprintf(shim_load_error, sizeof shim_load_error, "the wrapper lacks %s", #f);   \
        return 0;                                                                        \
    }

/* ---- folder_alias.c */
/* dir, or /proc/self/fd/<n> of it where the wrappers cannot take dir ("%20" in it, not UTF-8), into out;
 * 0 with the reason (naming call) in why. */
int path_for_wrapper(const char *dir, char *out, size_t size, const char *call, char *why, size_t why_size);

#endif
