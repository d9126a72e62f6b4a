#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>

#include "fmi2_shim.h"

/*
 * The direct path for the hot calls.  pythonfmu's wrapper costs ~2.5 us per call
 * before any model code runs (a std::function, Python strings for an empty log
 * buffer, a method lookup by name, fresh argument lists).  For a comanip slave (one
 * that offers ``fmi_fast_path``) the shim serves the hot calls itself.
 *
 * A comanip slave leaves itself in the registry module `_comanip_fmi_shim_registry`
 * (its `slaves` dict, keyed by thread id) when pythonfmu creates it; right after
 * pythonfmu's fmi2Instantiate (and fmi2Reset, which creates a new one) the shim takes
 * it from there, in the same thread, and asks it for `fmi_fast_path()`: the value
 * references of its Real inputs and outputs, four bound methods and its log queue.
 * The shim keeps the inputs' and outputs' values in arrays of its own.  Then
 *
 *   fmi2SetReal of inputs only   writes the input array           (no Python call);
 *   fmi2GetReal of outputs only  reads the output array (or the input array);
 *   fmi2DoStep                   step(t, h, *inputs) -> the outputs, or None if the step
 *                                failed; log messages waiting in the queue go to the
 *                                host's logger (messages()); the slave need not copy the
 *                                inputs and outputs into its attributes on this path;
 *   any other call               goes through pythonfmu; before it, flush(*inputs) brings
 *                                the slave's attributes up to date (the inputs set here,
 *                                the outputs of its direct steps); after it, the arrays
 *                                are marked stale and refresh() -> (inputs, outputs)
 *                                reloads them before the next direct call.
 *
 * Statuses and messages are the same as through pythonfmu (an error logged makes the
 * call fmi2Error; a Python exception in a step is an fmi2Error with its text).  The
 * Python C API is reached through dlsym, as the shim is built without libpython; a
 * slave that offers no direct path (another pythonfmu FMU) keeps pythonfmu for every
 * call.  COMANIP_SHIM_DIRECT=0 in the environment turns the direct path off (the
 * benchmark compares). */

typedef void *PyObj; /* PyObject *: opaque here */
typedef int GILState; /* PyGILState_STATE, an enum */

static struct {
    int ok; /* every function found (python_api, once per process) */
    GILState (*gil_ensure)(void);
    void (*gil_release)(GILState);
    PyObj (*import_module)(const char *);
    PyObj (*get_attr)(PyObj, const char *);
    PyObj (*call_object)(PyObj, PyObj);
    PyObj (*vectorcall)(PyObj, PyObj const *, size_t, PyObj);
    PyObj (*float_from_double)(double);
    double (*float_as_double)(PyObj);
    long (*long_as_long)(PyObj);
    PyObj (*long_from_unsigned_long)(unsigned long);
    PyObj (*tuple_get_item)(PyObj, ssize_t);
    ssize_t (*tuple_size)(PyObj);
    PyObj (*list_get_item)(PyObj, ssize_t);
    ssize_t (*list_size)(PyObj);
    PyObj (*dict_get_item)(PyObj, PyObj);
    int (*dict_del_item)(PyObj, PyObj);
    const char *(*unicode_as_utf8)(PyObj);
    PyObj (*err_occurred)(void);
    void (*err_fetch)(PyObj *, PyObj *, PyObj *);
    void (*err_clear)(void);
    PyObj (*object_str)(PyObj);
    void (*incref)(PyObj);
    void (*decref)(PyObj);
    PyObj none; /* Py_None */
} py;

/* Fill the table `py` (pthread_once: two threads instantiating at once never see it half filled, and it is
 * filled once); py.ok only once every function was found. */
static void load_python_api(void)
{
#define PY_FUNCTION(field, name)                                  \
    *(void **)(&py.field) = dlsym(RTLD_DEFAULT, name);            \
    if (py.field == NULL) {                                       \
        return;                                                   \
    }
    PY_FUNCTION(gil_ensure, "PyGILState_Ensure")
    PY_FUNCTION(gil_release, "PyGILState_Release")
    PY_FUNCTION(import_module, "PyImport_ImportModule")
    PY_FUNCTION(get_attr, "PyObject_GetAttrString")
    PY_FUNCTION(call_object, "PyObject_CallObject")
    PY_FUNCTION(vectorcall, "PyObject_Vectorcall") /* Python >= 3.9 */
    PY_FUNCTION(float_from_double, "PyFloat_FromDouble")
    PY_FUNCTION(float_as_double, "PyFloat_AsDouble")
    PY_FUNCTION(long_as_long, "PyLong_AsLong")
    PY_FUNCTION(long_from_unsigned_long, "PyLong_FromUnsignedLong")
    PY_FUNCTION(tuple_get_item, "PyTuple_GetItem")
    PY_FUNCTION(tuple_size, "PyTuple_Size")
    PY_FUNCTION(list_get_item, "PyList_GetItem")
    PY_FUNCTION(list_size, "PyList_Size")
    PY_FUNCTION(dict_get_item, "PyDict_GetItem")
    PY_FUNCTION(dict_del_item, "PyDict_DelItem")
    PY_FUNCTION(unicode_as_utf8, "PyUnicode_AsUTF8")
    PY_FUNCTION(err_occurred, "PyErr_Occurred")
    PY_FUNCTION(err_fetch, "PyErr_Fetch")
    PY_FUNCTION(err_clear, "PyErr_Clear")
    PY_FUNCTION(object_str, "PyObject_Str")
    PY_FUNCTION(incref, "Py_IncRef")
    PY_FUNCTION(decref, "Py_DecRef")
    PY_FUNCTION(none, "_Py_NoneStruct")
#undef PY_FUNCTION
    py.ok = 1;
}

static pthread_once_t python_api_once = PTHREAD_ONCE_INIT;

static int python_api(void)
{
    return pthread_once(&python_api_once, load_python_api) == 0 && py.ok;
}

#define FAST_MAX 64 /* inputs, outputs */

struct Fast {
    PyObj slave, step, messages, flush, refresh, log_queue; /* strong references */
    size_t n_in, n_out;
    fmi2ValueReference in_vr[FAST_MAX], out_vr[FAST_MAX];
    double in_buf[FAST_MAX], out_buf[FAST_MAX];
    int lagging;  /* the slave's attributes lag: inputs set here, or outputs of direct steps, it has not had */
    int stale;    /* a call through pythonfmu may have changed the slave: refresh before using the arrays */
};

/* Item i of `tuple` (borrowed), or NULL with the error cleared: `tuple` NULL, not a tuple, too short
 * (PyTuple_GetItem(NULL, i) would dereference NULL). */
static PyObj tuple_item(PyObj tuple, ssize_t i)
{
    PyObj item = tuple != NULL ? py.tuple_get_item(tuple, i) : NULL;
    if (item == NULL) {
        py.err_clear();
    }
    return item;
}

/* The UTF-8 text of a str `o`, or NULL with the error cleared (`o` NULL or not a str). */
static const char *utf8_of(PyObj o)
{
    const char *text = o != NULL ? py.unicode_as_utf8(o) : NULL;
    if (text == NULL) {
        py.err_clear();
    }
    return text;
}

static void decref_if(PyObj o)
{
    if (o != NULL) {
        py.decref(o);
    }
}

/* The text of the pending Python exception (cleared), into buf. */
static void exception_text(char *buf, size_t size)
{
    PyObj type = NULL, value = NULL, tb = NULL;
    py.err_fetch(&type, &value, &tb);
    PyObj what = value != NULL ? value : type;
    PyObj str = what != NULL ? py.object_str(what) : NULL;
    const char *text = utf8_of(str);
    snprintf(buf, size, "%s", text != NULL ? text : "unknown error");
    py.err_clear();
    decref_if(str);
    decref_if(type);
    decref_if(value);
    decref_if(tb);
}

static void log_exception(Shim *s, const char *what)
{
    char text[1024];
    exception_text(text, sizeof text);
    shim_refuse(s, FAULT_FAILED, "%s: Python exception: %s", what, text);
}

/* Hand the slave's waiting log messages to the host's logger (GIL held). */
static void fast_forward_messages(Shim *s)
{
    PyObj list = py.call_object(s->fast->messages, NULL);
    if (list == NULL) {
        log_exception(s, "comanip shim: reading the log messages");
        return;
    }
    ssize_t n = py.list_size(list); /* -1 (an error) if it is not a list */
    if (n < 0) {
        py.err_clear();
    }
    for (ssize_t i = 0; i < n; ++i) {
        PyObj item = py.list_get_item(list, i); /* (status, category, text), borrowed; each checked */
        PyObj first = item != NULL ? tuple_item(item, 0) : NULL;
        long status = first != NULL ? py.long_as_long(first) : -1;
        const char *category = item != NULL ? utf8_of(tuple_item(item, 1)) : NULL;
        const char *text = item != NULL ? utf8_of(tuple_item(item, 2)) : NULL;
        if (py.err_occurred() != NULL) {
            py.err_clear();
        }
        if (category == NULL || text == NULL) {
            continue;
        }
        if (status < (long)fmi2OK || status > (long)fmi2Pending) { /* a status FMI 2.0 has not: said as an error */
            status = fmi2Error;
        }
        shim_logger(s, s->name, (fmi2Status)status, category, "%s", text);
    }
    py.decref(list);
}

/* Copy a tuple of numbers into values[0..n) (GIL held); 0 if it is not n numbers. */
static int copy_numbers(PyObj tuple, double *values, size_t n)
{
    if (tuple == NULL || py.tuple_size(tuple) != (ssize_t)n) {
        py.err_clear();
        return 0;
    }
    for (size_t i = 0; i < n; ++i) {
        PyObj item = tuple_item(tuple, (ssize_t)i);
        if (item == NULL) {
            return 0;
        }
        values[i] = py.float_as_double(item);
    }
    if (py.err_occurred() != NULL) {
        py.err_clear();
        return 0;
    }
    return 1;
}

/* refresh() -> (inputs, outputs) into the arrays (GIL held). */
static void fast_refresh_locked(Shim *s)
{
    Fast *f = s->fast;
    PyObj r = py.call_object(f->refresh, NULL);
    if (r == NULL) {
        log_exception(s, "comanip shim: reading the slave's inputs and outputs");
        return;
    }
    if (!copy_numbers(tuple_item(r, 0), f->in_buf, f->n_in) ||
        !copy_numbers(tuple_item(r, 1), f->out_buf, f->n_out)) {
        shim_refuse(s, FAULT_FAILED, "comanip shim: the slave's inputs or outputs are not numbers");
    }
    py.decref(r);
    f->stale = 0;
}

/* Call `method(*values[0..n))` (GIL held); returns its result (a new reference) or NULL with an error logged. */
static PyObj call_with_values(Shim *s, PyObj method, const double *head, size_t n_head, const double *values,
                              size_t n, const char *what)
{
    PyObj args[FAST_MAX + 2] = {0};
    size_t k = 0, ok = 1;
    for (size_t i = 0; i < n_head; ++i) {
        if ((args[k++] = py.float_from_double(head[i])) == NULL) {
            ok = 0;
        }
    }
    for (size_t i = 0; i < n; ++i) {
        if ((args[k++] = py.float_from_double(values[i])) == NULL) {
            ok = 0;
        }
    }
    PyObj r = ok ? py.vectorcall(method, args, k, NULL) : NULL;
    for (size_t i = 0; i < k; ++i) {
        decref_if(args[i]);
    }
    if (r == NULL) {
        log_exception(s, what);
    }
    return r;
}

void fast_detach(Shim *s)
{
    Fast *f = s->fast;
    if (f == NULL) {
        return;
    }
    s->fast = NULL;
    GILState g = py.gil_ensure();
    PyObj refs[6] = {f->slave, f->step, f->messages, f->flush, f->refresh, f->log_queue};
    for (int i = 0; i < 6; ++i) {
        decref_if(refs[i]);
    }
    py.gil_release(g);
    free(f);
}

/* Copy a tuple of value references into refs (GIL held); its length, or -1 (also for an item that is not an
 * integer in [0, 2^32 - 1], fmi2ValueReference's range: checked before it is narrowed). */
static ssize_t copy_refs(PyObj tuple, fmi2ValueReference *refs)
{
    ssize_t n = tuple != NULL ? py.tuple_size(tuple) : -1;
    if (n < 0 || n > FAST_MAX) {
        py.err_clear();
        return -1;
    }
    for (ssize_t i = 0; i < n; ++i) {
        PyObj item = tuple_item(tuple, i);
        long vr = item != NULL ? py.long_as_long(item) : -1;
        if (item == NULL || vr < 0 || (unsigned long)vr > 0xFFFFFFFFul) {
            py.err_clear();
            return -1;
        }
        refs[i] = (fmi2ValueReference)vr;
    }
    if (py.err_occurred() != NULL) {
        py.err_clear();
        return -1;
    }
    return n;
}

/* Take the slave pythonfmu just created in this thread from the registry and set up its
 * direct path; without one (another pythonfmu FMU, an older comanip) nothing changes. */
void fast_attach(Shim *s)
{
    const char *off = getenv("COMANIP_SHIM_DIRECT");
    if ((off != NULL && strcmp(off, "0") == 0) || !python_api()) {
        return;
    }
    GILState g = py.gil_ensure();
    PyObj registry = NULL, slaves = NULL, key = NULL, method = NULL, spec = NULL, slave = NULL;
    Fast *f = NULL;
    registry = py.import_module("_comanip_fmi_shim_registry");
    if (registry == NULL) {
        py.err_clear(); /* no comanip slave in this process */
        goto done;
    }
    slaves = py.get_attr(registry, "slaves");
    key = slaves != NULL ? py.long_from_unsigned_long((unsigned long)pthread_self()) : NULL;
    slave = (slaves != NULL && key != NULL) ? py.dict_get_item(slaves, key) : NULL; /* borrowed */
    if (slave == NULL) {
        py.err_clear();
        goto done;
    }
    py.incref(slave);
    if (py.dict_del_item(slaves, key) != 0) {
        py.err_clear();
    }
    method = py.get_attr(slave, "fmi_fast_path");
    spec = method != NULL ? py.call_object(method, NULL) : NULL;
    f = (Fast *)calloc(1, sizeof(Fast));
    ssize_t n_in = -1, n_out = -1;
    PyObj methods[5] = {NULL};
    int have_methods = 0;
    if (spec != NULL && py.tuple_size(spec) == 7 && f != NULL) {
        n_in = copy_refs(tuple_item(spec, 0), f->in_vr);
        n_out = copy_refs(tuple_item(spec, 1), f->out_vr);
        have_methods = 1;
        for (int i = 0; i < 5; ++i) { /* each checked: a NULL item would be increfed below */
            methods[i] = tuple_item(spec, 2 + i);
            have_methods = have_methods && methods[i] != NULL;
        }
    }
    if (n_in < 0 || n_out < 0 || !have_methods) {
        if (py.err_occurred() != NULL) {
            py.err_clear();
        }
        shim_logger(s, s->name, fmi2Warning, "logStatusWarning",
                    "comanip shim: no direct path for this instance; pythonfmu serves every call");
        py.decref(slave);
        free(f);
        goto done;
    }
    f->slave = slave;
    f->n_in = (size_t)n_in;
    f->n_out = (size_t)n_out;
    PyObj *refs[5] = {&f->step, &f->messages, &f->flush, &f->refresh, &f->log_queue};
    for (int i = 0; i < 5; ++i) {
        *refs[i] = methods[i];
        py.incref(*refs[i]);
    }
    f->stale = 1; /* read the values at the first direct call */
    s->fast = f;
done:
    decref_if(spec);
    decref_if(method);
    decref_if(key);
    decref_if(slaves);
    decref_if(registry);
    py.gil_release(g);
}

/* Before a call that pythonfmu serves: the slave's attributes brought up to date (flush). */
void fast_before_slow(Shim *s)
{
    Fast *f = s->fast;
    if (f == NULL || !f->lagging) {
        return;
    }
    GILState g = py.gil_ensure();
    decref_if(call_with_values(s, f->flush, NULL, 0, f->in_buf, f->n_in, "comanip shim: handing the inputs over"));
    py.gil_release(g);
    f->lagging = 0;
}

/* After it: the arrays may no longer mirror the slave. */
void fast_after_slow(Shim *s)
{
    if (s->fast != NULL) {
        s->fast->stale = 1;
    }
}

static void fast_fresh(Shim *s)
{
    if (s->fast->stale) {
        GILState g = py.gil_ensure();
        fast_refresh_locked(s);
        py.gil_release(g);
    }
}

/* The positions of vr[0..n) in refs[0..m), or 0 if one is not there. */
static int fast_positions(const fmi2ValueReference *refs, size_t m, const fmi2ValueReference vr[], size_t n,
                          size_t *pos)
{
    if (n == 0 || n > m) {
        return 0;
    }
    for (size_t i = 0; i < n; ++i) {
        size_t j = 0;
        while (j < m && refs[j] != vr[i]) {
            ++j;
        }
        if (j == m) {
            return 0;
        }
        pos[i] = j;
    }
    return 1;
}

int fast_set_real(Shim *s, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
{
    Fast *f = s->fast;
    size_t pos[FAST_MAX];
    if (f == NULL || vr == NULL || v == NULL || !fast_positions(f->in_vr, f->n_in, vr, n, pos)) {
        return 0;
    }
    fast_fresh(s);
    for (size_t i = 0; i < n; ++i) {
        f->in_buf[pos[i]] = v[i];
    }
    f->lagging = 1;
    return 1;
}

int fast_get_real(Shim *s, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    Fast *f = s->fast;
    size_t pos[FAST_MAX];
    if (f == NULL || vr == NULL || v == NULL) {
        return 0;
    }
    const double *from = f->out_buf;
    if (!fast_positions(f->out_vr, f->n_out, vr, n, pos)) {
        if (!fast_positions(f->in_vr, f->n_in, vr, n, pos)) {
            return 0;
        }
        from = f->in_buf;
    }
    fast_fresh(s);
    for (size_t i = 0; i < n; ++i) {
        v[i] = from[pos[i]];
    }
    return 1;
}

fmi2Status fast_do_step(Shim *s, fmi2Real t, fmi2Real h)
{
    Fast *f = s->fast;
    GILState g = py.gil_ensure();
    if (f->stale) {
        fast_refresh_locked(s);
    }
    fmi2Status status = fmi2OK;
    double head[2] = {t, h};
    PyObj r = call_with_values(s, f->step, head, 2, f->in_buf, f->n_in, "fmi2DoStep");
    f->lagging = 1; /* the slave keeps the inputs and outputs of a direct step aside until flush() */
    if (r == NULL) {
        status = fmi2Error;
        f->stale = 1;
    } else if (r == py.none) {
        status = fmi2Error; /* the step failed: its message is in the log queue */
        f->stale = 1;       /* and the outputs changed (NaN) */
    } else if (!copy_numbers(r, f->out_buf, f->n_out)) {
        shim_refuse(s, FAULT_FAILED, "fmi2DoStep: the slave's outputs are not numbers");
        status = fmi2Error;
        f->stale = 1;
    }
    decref_if(r);
    if (py.list_size(f->log_queue) > 0) {
        fast_forward_messages(s);
    }
    py.gil_release(g);
    return status;
}
