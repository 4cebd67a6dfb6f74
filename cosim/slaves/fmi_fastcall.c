/*
 * The hot FMI calls of uvcosim.cosim.slaves.fmu as CPython callables (cosim/slaves/fastcall.py builds and
 * loads this module; without it FmuSlave calls the same C functions through ctypes).
 *
 * Why: through fmpy's ctypes functions a call cost about 10,000 instructions (argtypes checks,
 * argument packing, libffi), several times what most of these calls cost inside the FMUs; a
 * call of a builtin function bound here costs a few hundred (docs/component_set.md, "Speed side
 * by side"). Each callable holds the C function pointer and
 * its fixed arguments (instance, value-reference array, counts, value buffer), all of them
 * addresses of memory the Python side keeps alive for as long as the callable; it returns the
 * FMI status as an int, which the caller checks (error messages stay in fmu_slave.py). The GIL
 * is released around doStep, which may take long, as ctypes does; not around a get or set
 * (releasing and taking it back costs about 300 instructions, more than most of these calls).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

typedef int (*values2_fn)(void *, const unsigned int *, size_t, void *);
typedef int (*values3_fn)(void *, const unsigned int *, size_t, void *, size_t);
typedef int (*step2_fn)(void *, double, double, int);
typedef int (*step3_fn)(void *, double, double, bool, bool *, bool *, bool *, double *);

typedef struct {
    PyObject_HEAD void *fn, *instance, *values;
    const unsigned int *vr;
    size_t n_vr, n_values;
    int fmi_version;
    bool *flags[3];
    double *last_time;
    PyObject *on_error; /* NULL: the callable returns the status; else it returns None on ok or
                           warning and on_error(status[, t]) on discard, error or fatal */
} fast_call;

static PyTypeObject *fast_call_type;

static int fast_call_traverse(PyObject *self, visitproc visit, void *arg)
{
    Py_VISIT(((fast_call *)self)->on_error);
    return 0;
}

static int fast_call_clear(PyObject *self)
{
    Py_CLEAR(((fast_call *)self)->on_error);
    return 0;
}

static void fast_call_dealloc(PyObject *self)
{
    PyTypeObject *type = Py_TYPE(self);
    PyObject_GC_UnTrack(self);
    fast_call_clear(self);
    PyObject_GC_Del(self);
    Py_DECREF(type);
}

/* The status, or None / on_error(status[, t]) where an on_error was given. */
static PyObject *result(const fast_call *f, int status, PyObject *t)
{
    PyObject *code;
    if (!f->on_error) return PyLong_FromLong(status);
    if (status <= 1) Py_RETURN_NONE;
    code = PyLong_FromLong(status);
    if (!code) return NULL;
    {
        PyObject *out = t ? PyObject_CallFunctionObjArgs(f->on_error, code, t, NULL)
                          : PyObject_CallFunctionObjArgs(f->on_error, code, NULL);
        Py_DECREF(code);
        return out;
    }
}

/* Any arguments are ignored (update_outputs(t) passes the time). */
static PyObject *call_values(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    const fast_call *f = (const fast_call *)self;
    int status;
    (void)args;
    (void)nargs;
    status = f->fmi_version == 2 ? ((values2_fn)f->fn)(f->instance, f->vr, f->n_vr, f->values)
                                 : ((values3_fn)f->fn)(f->instance, f->vr, f->n_vr, f->values, f->n_values);
    return result(f, status, NULL);
}

static PyObject *call_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    const fast_call *f = (const fast_call *)self;
    double t, h;
    int status;
    if (nargs != 2) {
        PyErr_Format(PyExc_TypeError, "do_step takes t and h (2 arguments), %zd given", nargs);
        return NULL;
    }
    t = PyFloat_AsDouble(args[0]);
    if (t == -1.0 && PyErr_Occurred()) return NULL;
    h = PyFloat_AsDouble(args[1]);
    if (h == -1.0 && PyErr_Occurred()) return NULL;
    Py_BEGIN_ALLOW_THREADS;
    status = f->fmi_version == 2
                 ? ((step2_fn)f->fn)(f->instance, t, h, 1)
                 : ((step3_fn)f->fn)(f->instance, t, h, true, f->flags[0], f->flags[1], f->flags[2], f->last_time);
    Py_END_ALLOW_THREADS;
    return result(f, status, args[0]);
}

static PyMethodDef values_def = { "fmi_values_call", (PyCFunction)(void (*)(void))call_values, METH_FASTCALL,
                                  "one get/set call: the FMI status (or None, see on_error)" };
static PyMethodDef step_def = { "fmi_do_step", (PyCFunction)(void (*)(void))call_step, METH_FASTCALL,
                                "doStep(t, h): the FMI status (or None, see on_error)" };

static fast_call *new_call(int fmi_version, PyObject *fn, PyObject *on_error)
{
    fast_call *f;
    if (fmi_version != 2 && fmi_version != 3) {
        PyErr_SetString(PyExc_ValueError, "fmi_version must be 2 or 3");
        return NULL;
    }
    if (on_error == Py_None) on_error = NULL;
    if (on_error && !PyCallable_Check(on_error)) {
        PyErr_SetString(PyExc_TypeError, "on_error must be callable or None");
        return NULL;
    }
    f = PyObject_GC_New(fast_call, fast_call_type);
    if (!f) return NULL;
    f->fmi_version = fmi_version;
    f->fn = PyLong_AsVoidPtr(fn);
    f->instance = f->values = NULL;
    f->vr = NULL;
    f->n_vr = f->n_values = 0;
    f->flags[0] = f->flags[1] = f->flags[2] = NULL;
    f->last_time = NULL;
    Py_XINCREF(on_error);
    f->on_error = on_error;
    PyObject_GC_Track((PyObject *)f);
    if (!f->fn) {
        Py_DECREF(f);
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "null function pointer");
        return NULL;
    }
    return f;
}

static PyObject *bound(fast_call *f, PyMethodDef *def)
{
    PyObject *fn;
    if (PyErr_Occurred()) {
        Py_DECREF(f);
        return NULL;
    }
    fn = PyCFunction_New(def, (PyObject *)f);
    Py_DECREF(f);
    return fn;
}

/* values_call(fmi_version, function, instance, vr_array, n_vr, values, n_values[, on_error]) */
static PyObject *values_call(PyObject *module, PyObject *args)
{
    int v;
    PyObject *fn, *instance, *vr, *values, *on_error = NULL;
    Py_ssize_t n_vr, n_values;
    fast_call *f;
    (void)module;
    if (!PyArg_ParseTuple(args, "iOOOnOn|O", &v, &fn, &instance, &vr, &n_vr, &values, &n_values, &on_error))
        return NULL;
    if (n_vr < 0 || n_values < 0) {
        PyErr_SetString(PyExc_ValueError, "negative count");
        return NULL;
    }
    if (!(f = new_call(v, fn, on_error))) return NULL;
    f->instance = PyLong_AsVoidPtr(instance);
    f->vr = (const unsigned int *)PyLong_AsVoidPtr(vr);
    f->values = PyLong_AsVoidPtr(values);
    f->n_vr = (size_t)n_vr;
    f->n_values = (size_t)n_values;
    return bound(f, &values_def);
}

/* step_call(fmi_version, function, instance, on_error[, flag0, flag1, flag2, last_time]) */
static PyObject *step_call(PyObject *module, PyObject *args)
{
    int v;
    PyObject *fn, *instance, *on_error, *a = NULL, *b = NULL, *c = NULL, *d = NULL;
    fast_call *f;
    (void)module;
    if (!PyArg_ParseTuple(args, "iOOO|OOOO", &v, &fn, &instance, &on_error, &a, &b, &c, &d)) return NULL;
    if (v == 3 && !(a && b && c && d)) {
        PyErr_SetString(PyExc_TypeError, "an FMI 3 doStep needs the addresses of its three flags and last time");
        return NULL;
    }
    if (!(f = new_call(v, fn, on_error))) return NULL;
    f->instance = PyLong_AsVoidPtr(instance);
    if (v == 3 && !PyErr_Occurred()) {
        f->flags[0] = (bool *)PyLong_AsVoidPtr(a);
        f->flags[1] = (bool *)PyLong_AsVoidPtr(b);
        f->flags[2] = (bool *)PyLong_AsVoidPtr(c);
        f->last_time = (double *)PyLong_AsVoidPtr(d);
    }
    return bound(f, &step_def);
}

/*
 * The master's inner loop in C (uvcosim.cosim.algorithm.fixed_step, "the native loop"): the steps k0 .. k1-1
 * of a run whose every slave offers its exchange as C calls (FMUs through this module, the run monitor's C
 * kernel), with the same calls in the same order as the Python loop makes them, so that the results are the
 * same bit for bit. One step k: every slave's doStep(t_k, h) (GIL released), then the evaluation of t_{k+1}
 * (the operations below, in the plan the Python side prepared once), then the observers at point k+1. It
 * returns to Python where Python must act: an FMI status above warning, an FMU asking to end the run, a
 * Python callback that raised, a signal (Ctrl-C); `report` (int64[4]) says where: the step k, the code
 * (LOOP_*), the operation, slave or observer index, the FMI status.
 */
enum { OP_GET = 1, OP_SET = 2, OP_COPY = 3, OP_KERNEL = 4, OP_CALL = 5 };
enum { OB_RECORD = 1, OB_CALL = 2 };
enum {
    LOOP_DONE = 0,
    LOOP_EVAL_STATUS = 1,
    LOOP_STEP_STATUS = 2,
    LOOP_STEP_ENDED = 3,
    LOOP_EVAL_RAISED = 4,
    LOOP_OBSERVER_RAISED = 5,
    LOOP_SIGNAL = 6
};

typedef int (*kernel_fn)(const double *, double *, const double *, double *, double);

typedef struct {
    int kind, version;
    void *fn, *instance;
    const unsigned int *vr;
    size_t n_vr, n_values;
    void *values;                    /* GET: the output buffer; SET and COPY: the source values */
    double *dst;                     /* COPY: the input array */
    void *params, *state, *in, *out; /* KERNEL */
    long long *unseen;               /* KERNEL: the kinds whose first occurrence Python describes */
    PyObject *callback;              /* KERNEL: callback(mask, t) when mask & *unseen */
} loop_op;

typedef struct {
    int kind;
    long long decimation;
    long long *cursor; /* RECORD: [row block address, rows filled, rows per block] */
    size_t width, n_copies;
    const long long *copies; /* RECORD: n_copies x (source address, first column, values) */
    PyObject *callback;      /* RECORD: called when the block is full; CALL: observe(k, t) */
} loop_observer;

typedef struct {
    int version;
    void *fn, *instance;
    bool *flags[3];
    double *last_time;
} loop_step;

typedef struct {
    PyObject_HEAD loop_op *ops;
    Py_ssize_t n_ops;
    loop_observer *obs;
    Py_ssize_t n_obs;
    loop_step *steps;
    Py_ssize_t n_steps;
    double t0, h;
    long long *report;
    PyObject *keep; /* the plan's tuples: the callbacks stay alive with the loop */
} loop_object;

static PyTypeObject *loop_type;

static int loop_traverse(PyObject *self, visitproc visit, void *arg)
{
    Py_VISIT(((loop_object *)self)->keep);
    return 0;
}

static int loop_clear(PyObject *self)
{
    Py_CLEAR(((loop_object *)self)->keep);
    return 0;
}

static void loop_dealloc(PyObject *self)
{
    loop_object *l = (loop_object *)self;
    PyTypeObject *type = Py_TYPE(self);
    PyObject_GC_UnTrack(self);
    loop_clear(self);
    PyMem_Free(l->ops);
    PyMem_Free(l->obs);
    PyMem_Free(l->steps);
    PyObject_GC_Del(self);
    Py_DECREF(type);
}

static int call_fmi_values(const loop_op *o)
{
    return o->version == 2 ? ((values2_fn)o->fn)(o->instance, o->vr, o->n_vr, o->values)
                           : ((values3_fn)o->fn)(o->instance, o->vr, o->n_vr, o->values, o->n_values);
}

static void report_at(long long *report, long long k, int code, Py_ssize_t index, int status)
{
    report[0] = k;
    report[1] = code;
    report[2] = index;
    report[3] = status;
}

/* run(k0, k1): the steps k0 .. k1-1 (module comment above); None, or NULL with the Python exception. */
static PyObject *loop_run(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    loop_object *l = (loop_object *)self;
    long long k0, k1, k;
    if (nargs != 2) {
        PyErr_Format(PyExc_TypeError, "run takes k0 and k1 (2 arguments), %zd given", nargs);
        return NULL;
    }
    k0 = PyLong_AsLongLong(args[0]);
    if (k0 == -1 && PyErr_Occurred()) return NULL;
    k1 = PyLong_AsLongLong(args[1]);
    if (k1 == -1 && PyErr_Occurred()) return NULL;
    for (k = k0; k < k1; k++) {
        const double t = l->t0 + (double)k * l->h, t1 = l->t0 + (double)(k + 1) * l->h;
        const long long point = k + 1;
        Py_ssize_t i, failed = -1, ended = -1;
        int status = 0;
        report_at(l->report, k, LOOP_DONE, -1, 0);
        Py_BEGIN_ALLOW_THREADS;
        for (i = 0; i < l->n_steps; i++) {
            const loop_step *s = &l->steps[i];
            if (!s->fn) continue;
            status = s->version == 2 ? ((step2_fn)s->fn)(s->instance, t, l->h, 1)
                                     : ((step3_fn)s->fn)(s->instance, t, l->h, true, s->flags[0], s->flags[1],
                                                         s->flags[2], s->last_time);
            if (status > 1) {
                failed = i;
                break;
            }
            if (s->version == 3 && *s->flags[1]) {
                ended = i;
                break;
            }
        }
        Py_END_ALLOW_THREADS;
        if (failed >= 0) {
            report_at(l->report, k, LOOP_STEP_STATUS, failed, status);
            Py_RETURN_NONE;
        }
        if (ended >= 0) {
            report_at(l->report, k, LOOP_STEP_ENDED, ended, status);
            Py_RETURN_NONE;
        }
        for (i = 0; i < l->n_ops; i++) {
            const loop_op *o = &l->ops[i];
            if (o->kind == OP_COPY) {
                memcpy(o->dst, o->values, o->n_values * sizeof(double));
            } else if (o->kind == OP_KERNEL) {
                const long long mask = ((kernel_fn)o->fn)(o->params, o->state, o->in, o->out, t1);
                if (mask & *o->unseen) {
                    PyObject *r;
                    *o->unseen &= ~mask;
                    r = PyObject_CallFunction(o->callback, "Ld", mask, t1);
                    if (!r) {
                        report_at(l->report, k, LOOP_EVAL_RAISED, i, 0);
                        return NULL;
                    }
                    Py_DECREF(r);
                }
            } else if (o->kind == OP_CALL) {
                PyObject *r = PyObject_CallNoArgs(o->callback);
                if (!r) {
                    report_at(l->report, k, LOOP_EVAL_RAISED, i, 0);
                    return NULL;
                }
                Py_DECREF(r);
            } else if ((status = call_fmi_values(o)) > 1) {
                report_at(l->report, k, LOOP_EVAL_STATUS, i, status);
                Py_RETURN_NONE;
            }
        }
        for (i = 0; i < l->n_obs; i++) {
            const loop_observer *b = &l->obs[i];
            PyObject *r = NULL;
            if (b->kind == OB_RECORD) {
                long long *cursor = b->cursor;
                double *row;
                size_t c;
                if (point % b->decimation) continue;
                row = (double *)(intptr_t)cursor[0] + (size_t)cursor[1] * b->width;
                row[0] = t1;
                for (c = 0; c < b->n_copies; c++) {
                    const long long *copy = b->copies + 3 * c;
                    memcpy(row + copy[1], (const double *)(intptr_t)copy[0], (size_t)copy[2] * sizeof(double));
                }
                if (++cursor[1] < cursor[2]) continue;
                r = PyObject_CallNoArgs(b->callback);
            } else {
                r = PyObject_CallFunction(b->callback, "Ld", point, t1);
            }
            if (!r) {
                report_at(l->report, k, LOOP_OBSERVER_RAISED, i, 0);
                return NULL;
            }
            Py_DECREF(r);
        }
        if (PyErr_CheckSignals() < 0) {
            report_at(l->report, k, LOOP_SIGNAL, -1, 0);
            return NULL;
        }
    }
    report_at(l->report, k1, LOOP_DONE, -1, 0);
    Py_RETURN_NONE;
}

static void *as_address(PyObject *value) { return value == Py_None ? NULL : PyLong_AsVoidPtr(value); }

/* Loop(t0, h, report, ops, observers, steps); addresses are ints (None: NULL), the Python side keeps the memory alive.
 *   op:       (kind, fmi_version, fn, instance, vr, n_vr, values, n_values, dst, params, state, in, out, unseen,
 *              callback): OP_GET/OP_SET fn(instance, vr, n_vr, values[, n_values]); OP_COPY n_values doubles from
 *              values to dst; OP_KERNEL mask = fn(params, state, in, out, t), callback(mask, t) for unseen kinds;
 *              OP_CALL callback() (String outputs read in Python)
 *   observer: (kind, decimation, cursor, width, copies, n_copies, callback): OB_RECORD rows into the block of
 *              cursor, callback() when it is full; OB_CALL callback(k, t)
 *   step:     (fmi_version, fn, instance, flag0, flag1, flag2, last_time); fn None: no doStep for that slave */
static PyObject *loop_new(PyTypeObject *type, PyObject *args, PyObject *kwargs)
{
    double t0, h;
    PyObject *report, *ops, *obs, *steps;
    loop_object *l;
    Py_ssize_t i;
    (void)kwargs;
    if (!PyArg_ParseTuple(args, "ddOO!O!O!", &t0, &h, &report, &PyTuple_Type, &ops, &PyTuple_Type, &obs, &PyTuple_Type,
                          &steps))
        return NULL;
    l = PyObject_GC_New(loop_object, type);
    if (!l) return NULL;
    l->ops = NULL;
    l->obs = NULL;
    l->steps = NULL;
    l->t0 = t0;
    l->h = h;
    l->n_ops = PyTuple_GET_SIZE(ops);
    l->n_obs = PyTuple_GET_SIZE(obs);
    l->n_steps = PyTuple_GET_SIZE(steps);
    l->keep = PyTuple_Pack(3, ops, obs, steps);
    PyObject_GC_Track((PyObject *)l);
    l->report = (long long *)as_address(report);
    l->ops = PyMem_Calloc((size_t)l->n_ops + 1, sizeof(loop_op));
    l->obs = PyMem_Calloc((size_t)l->n_obs + 1, sizeof(loop_observer));
    l->steps = PyMem_Calloc((size_t)l->n_steps + 1, sizeof(loop_step));
    if (!l->keep || !l->ops || !l->obs || !l->steps || !l->report) {
        if (!PyErr_Occurred()) PyErr_NoMemory();
        Py_DECREF(l);
        return NULL;
    }
    for (i = 0; i < l->n_ops; i++) {
        loop_op *o = &l->ops[i];
        PyObject *fn, *inst, *vr, *values, *dst, *params, *state, *in, *out, *unseen, *cb;
        Py_ssize_t n_vr, n_values;
        if (!PyArg_ParseTuple(PyTuple_GET_ITEM(ops, i), "iiOOOnOnOOOOOOO", &o->kind, &o->version, &fn, &inst, &vr,
                              &n_vr, &values, &n_values, &dst, &params, &state, &in, &out, &unseen, &cb))
            break;
        o->fn = as_address(fn);
        o->instance = as_address(inst);
        o->vr = as_address(vr);
        o->n_vr = (size_t)n_vr;
        o->values = as_address(values);
        o->n_values = (size_t)n_values;
        o->dst = as_address(dst);
        o->params = as_address(params);
        o->state = as_address(state);
        o->in = as_address(in);
        o->out = as_address(out);
        o->unseen = as_address(unseen);
        o->callback = cb == Py_None ? NULL : cb;
        if (PyErr_Occurred()) break;
        if (o->kind < OP_GET || o->kind > OP_CALL || !o->fn != (o->kind == OP_COPY || o->kind == OP_CALL) || n_vr < 0 ||
            n_values < 0 || (o->kind == OP_CALL && !(o->callback && PyCallable_Check(o->callback))) ||
            (o->kind == OP_COPY && !(o->dst && o->values)) ||
            ((o->kind == OP_GET || o->kind == OP_SET) && (!o->values || (o->version != 2 && o->version != 3))) ||
            (o->kind == OP_KERNEL && !(o->unseen && o->callback && PyCallable_Check(o->callback)))) {
            PyErr_Format(PyExc_ValueError, "loop operation %zd: inconsistent fields", i);
            break;
        }
    }
    for (i = 0; !PyErr_Occurred() && i < l->n_obs; i++) {
        loop_observer *b = &l->obs[i];
        PyObject *cursor, *copies;
        Py_ssize_t width, n_copies;
        if (!PyArg_ParseTuple(PyTuple_GET_ITEM(obs, i), "iLOnOnO", &b->kind, &b->decimation, &cursor, &width, &copies,
                              &n_copies, &b->callback))
            break;
        b->cursor = as_address(cursor);
        b->copies = as_address(copies);
        b->width = (size_t)width;
        b->n_copies = (size_t)n_copies;
        if (PyErr_Occurred()) break;
        if ((b->kind != OB_RECORD && b->kind != OB_CALL) || !PyCallable_Check(b->callback) ||
            (b->kind == OB_RECORD &&
             (b->decimation < 1 || !b->cursor || width < 1 || n_copies < 0 || (n_copies && !b->copies)))) {
            PyErr_Format(PyExc_ValueError, "loop observer %zd: inconsistent fields", i);
            break;
        }
    }
    for (i = 0; !PyErr_Occurred() && i < l->n_steps; i++) {
        loop_step *s = &l->steps[i];
        PyObject *fn, *inst, *a, *b, *c, *d;
        if (!PyArg_ParseTuple(PyTuple_GET_ITEM(steps, i), "iOOOOOO", &s->version, &fn, &inst, &a, &b, &c, &d)) break;
        s->fn = as_address(fn);
        s->instance = as_address(inst);
        s->flags[0] = as_address(a);
        s->flags[1] = as_address(b);
        s->flags[2] = as_address(c);
        s->last_time = as_address(d);
        if (PyErr_Occurred()) break;
        if (s->fn && (s->version != 2 && s->version != 3)) {
            PyErr_Format(PyExc_ValueError, "loop step %zd: fmi_version must be 2 or 3", i);
            break;
        }
        if (s->fn && s->version == 3 && !(s->flags[0] && s->flags[1] && s->flags[2] && s->last_time)) {
            PyErr_Format(PyExc_ValueError, "loop step %zd: an FMI 3 doStep needs its three flags and last time", i);
            break;
        }
    }
    if (PyErr_Occurred()) {
        Py_DECREF(l);
        return NULL;
    }
    return (PyObject *)l;
}

static PyMethodDef loop_methods[] = {
    { "run", (PyCFunction)(void (*)(void))loop_run, METH_FASTCALL,
      "run(k0, k1): the steps k0 .. k1-1 and the points k0+1 .. k1; see report" },
    { NULL, NULL, 0, NULL },
};

static PyType_Slot loop_slots[] = {
    { Py_tp_new, (void *)loop_new },           { Py_tp_methods, loop_methods },
    { Py_tp_traverse, (void *)loop_traverse }, { Py_tp_clear, (void *)loop_clear },
    { Py_tp_dealloc, (void *)loop_dealloc },   { 0, NULL },
};
static PyType_Spec loop_spec = { "_uvcosim_fmi_fastcall.Loop", sizeof(loop_object), 0,
                                 Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC, loop_slots };

static PyMethodDef module_methods[] = {
    { "values_call", values_call, METH_VARARGS, "a callable for one fmiNGetX/fmiNSetX call with fixed arguments" },
    { "step_call", step_call, METH_VARARGS, "a callable (t, h) for fmiNDoStep" },
    { NULL, NULL, 0, NULL },
};

static PyType_Slot fast_call_slots[] = {
    { Py_tp_traverse, (void *)fast_call_traverse },
    { Py_tp_clear, (void *)fast_call_clear },
    { Py_tp_dealloc, (void *)fast_call_dealloc },
    { 0, NULL },
};
static PyType_Spec fast_call_spec = { "_uvcosim_fmi_fastcall.FastCall", sizeof(fast_call), 0,
                                      Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC, fast_call_slots };

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, "_uvcosim_fmi_fastcall", NULL, -1, module_methods, NULL, NULL, NULL, NULL
};

PyMODINIT_FUNC PyInit__uvcosim_fmi_fastcall(void)
{
    PyObject *m = PyModule_Create(&module_def);
    if (!m) return NULL;
    fast_call_type = (PyTypeObject *)PyType_FromSpec(&fast_call_spec);
    loop_type = (PyTypeObject *)PyType_FromSpec(&loop_spec);
    if (!fast_call_type || !loop_type || PyModule_AddObjectRef(m, "Loop", (PyObject *)loop_type) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
