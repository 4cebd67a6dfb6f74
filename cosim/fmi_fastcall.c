/*
 * The hot FMI calls of cosim.fmu_slave as CPython callables (cosim/fmi_fastcall.py builds and
 * loads this module; without it FmuSlave calls the same C functions through ctypes).
 *
 * Why: through fmpy's ctypes functions a call cost about 10,000 instructions (argtypes checks,
 * argument packing, libffi), several times what most of these calls cost inside the FMUs; a
 * call of a builtin function bound here costs a few hundred (docs/component_set.md, "Speed of
 * the all-FMU loop"). Each callable holds the C function pointer and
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
} fast_call;

static PyTypeObject *fast_call_type;

static PyObject *call_values(PyObject *self, PyObject *unused)
{
    const fast_call *f = (const fast_call *)self;
    int status;
    (void)unused;
    status = f->fmi_version == 2 ? ((values2_fn)f->fn)(f->instance, f->vr, f->n_vr, f->values)
                                 : ((values3_fn)f->fn)(f->instance, f->vr, f->n_vr, f->values, f->n_values);
    return PyLong_FromLong(status);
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
    return PyLong_FromLong(status);
}

static PyMethodDef values_def = { "fmi_values_call", call_values, METH_NOARGS, "one get/set call: the FMI status" };
static PyMethodDef step_def = { "fmi_do_step", (PyCFunction)(void (*)(void))call_step, METH_FASTCALL,
                                "doStep(t, h): the FMI status" };

static fast_call *new_call(int fmi_version, PyObject *fn)
{
    fast_call *f;
    if (fmi_version != 2 && fmi_version != 3) {
        PyErr_SetString(PyExc_ValueError, "fmi_version must be 2 or 3");
        return NULL;
    }
    f = PyObject_New(fast_call, fast_call_type);
    if (!f) return NULL;
    f->fmi_version = fmi_version;
    f->fn = PyLong_AsVoidPtr(fn);
    f->instance = f->values = NULL;
    f->vr = NULL;
    f->n_vr = f->n_values = 0;
    f->flags[0] = f->flags[1] = f->flags[2] = NULL;
    f->last_time = NULL;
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

/* values_call(fmi_version, function, instance, vr_array, n_vr, values, n_values) */
static PyObject *values_call(PyObject *module, PyObject *args)
{
    int v;
    PyObject *fn, *instance, *vr, *values;
    Py_ssize_t n_vr, n_values;
    fast_call *f;
    (void)module;
    if (!PyArg_ParseTuple(args, "iOOOnOn", &v, &fn, &instance, &vr, &n_vr, &values, &n_values)) return NULL;
    if (n_vr < 0 || n_values < 0) {
        PyErr_SetString(PyExc_ValueError, "negative count");
        return NULL;
    }
    if (!(f = new_call(v, fn))) return NULL;
    f->instance = PyLong_AsVoidPtr(instance);
    f->vr = (const unsigned int *)PyLong_AsVoidPtr(vr);
    f->values = PyLong_AsVoidPtr(values);
    f->n_vr = (size_t)n_vr;
    f->n_values = (size_t)n_values;
    return bound(f, &values_def);
}

/* step_call(fmi_version, function, instance[, flag0, flag1, flag2, last_time]) */
static PyObject *step_call(PyObject *module, PyObject *args)
{
    int v;
    PyObject *fn, *instance, *a = NULL, *b = NULL, *c = NULL, *d = NULL;
    fast_call *f;
    (void)module;
    if (!PyArg_ParseTuple(args, "iOO|OOOO", &v, &fn, &instance, &a, &b, &c, &d)) return NULL;
    if (v == 3 && !(a && b && c && d)) {
        PyErr_SetString(PyExc_TypeError, "an FMI 3 doStep needs the addresses of its three flags and last time");
        return NULL;
    }
    if (!(f = new_call(v, fn))) return NULL;
    f->instance = PyLong_AsVoidPtr(instance);
    if (v == 3 && !PyErr_Occurred()) {
        f->flags[0] = (bool *)PyLong_AsVoidPtr(a);
        f->flags[1] = (bool *)PyLong_AsVoidPtr(b);
        f->flags[2] = (bool *)PyLong_AsVoidPtr(c);
        f->last_time = (double *)PyLong_AsVoidPtr(d);
    }
    return bound(f, &step_def);
}

static PyMethodDef module_methods[] = {
    { "values_call", values_call, METH_VARARGS, "a callable for one fmiNGetX/fmiNSetX call with fixed arguments" },
    { "step_call", step_call, METH_VARARGS, "a callable (t, h) for fmiNDoStep" },
    { NULL, NULL, 0, NULL },
};

static PyType_Slot fast_call_slots[] = { { 0, NULL } };
static PyType_Spec fast_call_spec = { "_uvcosim_fmi_fastcall.FastCall", sizeof(fast_call), 0, Py_TPFLAGS_DEFAULT,
                                      fast_call_slots };

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, "_uvcosim_fmi_fastcall", NULL, -1, module_methods, NULL, NULL, NULL, NULL
};

PyMODINIT_FUNC PyInit__uvcosim_fmi_fastcall(void)
{
    PyObject *m = PyModule_Create(&module_def);
    if (!m) return NULL;
    fast_call_type = (PyTypeObject *)PyType_FromSpec(&fast_call_spec);
    if (!fast_call_type) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
