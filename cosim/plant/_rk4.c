/* The plain RK4 path of a model-exchange FMU in one call from Python (see rk4_kernel.py).

   A Kernel is made once per plant from the addresses of the FMU's functions and of the
   ctypes buffers the Python side uses (fmi_access.py), so each call passes only the sub-step's
   times. The calls to the FMU are those of the Python event path in me_rk4.py (_rk4), in the
   same order, and so is the arithmetic, term by term: compiled without contraction into fused
   multiply-adds (-ffp-contract=off, setup.py), it gives the same bits as the Python floats.

   Results: 0 when done; EVENT when completedIntegratorStep asked for event mode or to
   terminate (the FMU is at the sub-step's end; step() has not read the outputs); else an FMI
   call failed: (status << 3) | call, where CALLS[call - 1] names the call's role. */

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

enum {
    CALL_SET_INPUTS = 1,
    CALL_GET_DERIVATIVES = 2,
    CALL_SET_TIME = 3,
    CALL_SET_STATES = 4,
    CALL_COMPLETED_STEP = 5,
    CALL_GET_OUTPUTS = 6,
    KERNEL_EVENT = 7,
};

#define FMI_WARNING 1  /* statuses up to Warning go on (a Warning is in the FMU's log already) */
#define NO_SET_PRIOR 0 /* noSetFMUStatePriorToCurrentPoint (FMI 2, 3): false, as fmi_access.py passes */

/* The roles of the calls, as the module's CALLS names them (the codes are 1 + their index). */
static const char *const call_roles[] = {"set_inputs", "get_derivatives", "set_time", "set_states",
                                         "completed_step", "get_outputs"};

/* The FMI function types: every status is an int-sized enum; FMI 1.0 and 2.0 value
   references are unsigned int, FMI 3.0's uint32_t. */
typedef int (*SetRealFn)(void *, const unsigned int *, size_t, const double *);     /* FMI 1, 2 */
typedef int (*GetRealFn)(void *, const unsigned int *, size_t, double *);           /* FMI 1, 2 */
typedef int (*SetFloat64Fn)(void *, const uint32_t *, size_t, const double *, size_t); /* FMI 3 */
typedef int (*GetFloat64Fn)(void *, const uint32_t *, size_t, double *, size_t);       /* FMI 3 */
typedef int (*SetTimeFn)(void *, double);
typedef int (*SetStatesFn)(void *, const double *, size_t);
typedef int (*GetDerivativesFn)(void *, double *, size_t);
typedef int (*Completed1Fn)(void *, char *);                 /* fmiBoolean *callEventUpdate */
typedef int (*Completed2Fn)(void *, int, int *, int *);      /* fmi2Boolean = int */
typedef int (*Completed3Fn)(void *, bool, bool *, bool *);   /* fmi3Boolean = bool */

/* One batch of real variables: a RealBlock of fmi_access.py. */
typedef struct {
    void *function; /* setReal for the inputs, getReal for the outputs */
    const unsigned int *vrs;
    size_t n;
    double *values;
} Block;

typedef struct {
    PyObject_HEAD
    int version;                  /* FMI 1, 2 or 3: which signatures the functions have */
    void *instance;
    SetTimeFn set_time;
    SetStatesFn set_states;
    GetDerivativesFn get_derivatives;
    void *completed_step;         /* NULL where the FMU declares it does not need the call */
    void *enter;                  /* the flags completedIntegratorStep writes: char (FMI 1), */
    void *terminate;              /* int (FMI 2), bool (FMI 3) */
    double *states;               /* the states at the FMU's current time: x0, then x1 */
    double *x;                    /* the FMU's state buffer: what setContinuousStates passes */
    double *dx;                   /* the derivative buffer getDerivatives fills */
    double *time;                 /* the time last given to the FMU, named in error messages */
    size_t nx;
    Block inputs, outputs;
    double *k;                    /* k1, k2, k3: nx each */
    PyObject *owners;             /* keeps the buffers alive (a closed plant never steps) */
} Kernel;

#define CALL(expression, call)                                    \
    do {                                                          \
        int status_ = (expression);                               \
        if (status_ > FMI_WARNING)                                \
            return ((long long)status_ << 3) | (call);            \
    } while (0)

static long long completed_step(Kernel *self)
{
    void *c = self->instance;
    switch (self->version) {
    case 1:
        CALL(((Completed1Fn)self->completed_step)(c, (char *)self->enter), CALL_COMPLETED_STEP);
        return *(unsigned char *)self->enter || *(unsigned char *)self->terminate ? KERNEL_EVENT : 0;
    case 2:
        CALL(((Completed2Fn)self->completed_step)(c, NO_SET_PRIOR, (int *)self->enter, (int *)self->terminate),
             CALL_COMPLETED_STEP);
        return *(int *)self->enter || *(int *)self->terminate ? KERNEL_EVENT : 0;
    default:
        CALL(((Completed3Fn)self->completed_step)(c, NO_SET_PRIOR, (bool *)self->enter, (bool *)self->terminate),
             CALL_COMPLETED_STEP);
        return *(unsigned char *)self->enter || *(unsigned char *)self->terminate ? KERNEL_EVENT : 0;
    }
}

/* One RK4 step from (ta, states), where the FMU is, to tb, leaving the FMU and states there. */
static long long substep(Kernel *self, double ta, double tb)
{
    void *c = self->instance;
    const size_t nx = self->nx;
    const double *a = self->states;
    double *x = self->x, *d = self->dx;
    double *k1 = self->k, *k2 = k1 + nx, *k3 = k2 + nx;
    const double h = tb - ta;
    const double hh = 0.5 * h;
    size_t i;

    CALL(self->get_derivatives(c, d, nx), CALL_GET_DERIVATIVES);
    memcpy(k1, d, nx * sizeof(double));
    *self->time = ta + hh;
    CALL(self->set_time(c, *self->time), CALL_SET_TIME);
    for (i = 0; i < nx; i++)
        x[i] = a[i] + hh * k1[i];
    CALL(self->set_states(c, x, nx), CALL_SET_STATES);
    CALL(self->get_derivatives(c, d, nx), CALL_GET_DERIVATIVES);
    memcpy(k2, d, nx * sizeof(double));
    for (i = 0; i < nx; i++)
        x[i] = a[i] + hh * k2[i];
    CALL(self->set_states(c, x, nx), CALL_SET_STATES);
    CALL(self->get_derivatives(c, d, nx), CALL_GET_DERIVATIVES);
    memcpy(k3, d, nx * sizeof(double));
    *self->time = tb;
    CALL(self->set_time(c, *self->time), CALL_SET_TIME);
    for (i = 0; i < nx; i++)
        x[i] = a[i] + h * k3[i];
    CALL(self->set_states(c, x, nx), CALL_SET_STATES);
    CALL(self->get_derivatives(c, d, nx), CALL_GET_DERIVATIVES);
    const double h6 = h / 6.0;
    for (i = 0; i < nx; i++)
        x[i] = a[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + d[i]);
    CALL(self->set_states(c, x, nx), CALL_SET_STATES);
    memcpy(self->states, x, nx * sizeof(double));
    return self->completed_step ? completed_step(self) : 0;
}

static int set_inputs(Kernel *self)
{
    const Block *b = &self->inputs;
    if (self->version == 3)
        return ((SetFloat64Fn)b->function)(self->instance, b->vrs, b->n, b->values, b->n);
    return ((SetRealFn)b->function)(self->instance, b->vrs, b->n, b->values);
}

static int get_outputs(Kernel *self)
{
    const Block *b = &self->outputs;
    if (self->version == 3)
        return ((GetFloat64Fn)b->function)(self->instance, b->vrs, b->n, b->values, b->n);
    return ((GetRealFn)b->function)(self->instance, b->vrs, b->n, b->values);
}

static int two_times(PyObject *const *args, Py_ssize_t nargs, double *ta, double *tb)
{
    if (nargs != 2) {
        PyErr_Format(PyExc_TypeError, "expected 2 arguments (ta, tb), got %zd", nargs);
        return -1;
    }
    *ta = PyFloat_CheckExact(args[0]) ? PyFloat_AS_DOUBLE(args[0]) : PyFloat_AsDouble(args[0]);
    if (*ta == -1.0 && PyErr_Occurred())
        return -1;
    *tb = PyFloat_CheckExact(args[1]) ? PyFloat_AS_DOUBLE(args[1]) : PyFloat_AsDouble(args[1]);
    if (*tb == -1.0 && PyErr_Occurred())
        return -1;
    return 0;
}

static PyObject *Kernel_substep(Kernel *self, PyObject *const *args, Py_ssize_t nargs)
{
    double ta, tb;
    if (two_times(args, nargs, &ta, &tb))
        return NULL;
    return PyLong_FromLongLong(substep(self, ta, tb));
}

/* A macro step of one sub-step: the inputs, the sub-step, the outputs. */
static long long whole_step(Kernel *self, double ta, double tb)
{
    CALL(set_inputs(self), CALL_SET_INPUTS);
    long long result = substep(self, ta, tb);
    if (result)
        return result;
    CALL(get_outputs(self), CALL_GET_OUTPUTS);
    return 0;
}

static PyObject *Kernel_step(Kernel *self, PyObject *const *args, Py_ssize_t nargs)
{
    double ta, tb;
    if (two_times(args, nargs, &ta, &tb))
        return NULL;
    return PyLong_FromLongLong(whole_step(self, ta, tb));
}

static int address(PyObject *tuple, Py_ssize_t i, void **target)
{
    *target = PyLong_AsVoidPtr(PyTuple_GET_ITEM(tuple, i));
    return *target == NULL && PyErr_Occurred() ? -1 : 0;
}

static int block(PyObject *spec, Block *target, const char *what)
{
    if (!PyTuple_Check(spec) || PyTuple_GET_SIZE(spec) != 4) {
        PyErr_Format(PyExc_TypeError, "%s: expected (function, vrs, n, values)", what);
        return -1;
    }
    void *vrs, *values;
    if (address(spec, 0, &target->function) || address(spec, 1, &vrs) || address(spec, 3, &values))
        return -1;
    target->vrs = vrs;
    target->values = values;
    target->n = PyLong_AsSize_t(PyTuple_GET_ITEM(spec, 2));
    return target->n == (size_t)-1 && PyErr_Occurred() ? -1 : 0;
}

static PyObject *Kernel_new(PyTypeObject *type, PyObject *args, PyObject *kwargs)
{
    static char *keywords[] = {"version", "instance", "calls", "flags", "buffers", "nx", "inputs",
                               "outputs", "owners", NULL};
    int version;
    Py_ssize_t nx;
    PyObject *instance, *calls, *flags, *buffers, *inputs, *outputs, *owners;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "iOO!O!O!nOOO", keywords, &version, &instance,
                                     &PyTuple_Type, &calls, &PyTuple_Type, &flags, &PyTuple_Type,
                                     &buffers, &nx, &inputs, &outputs, &owners))
        return NULL;
    if (version < 1 || version > 3 || nx < 0 || PyTuple_GET_SIZE(calls) != 4 ||
        PyTuple_GET_SIZE(flags) != 2 || PyTuple_GET_SIZE(buffers) != 4) {
        PyErr_SetString(PyExc_ValueError, "expected FMI 1 to 3, nx >= 0, 4 calls, 2 flags, 4 buffers");
        return NULL;
    }
    Kernel *self = (Kernel *)type->tp_alloc(type, 0);
    if (self == NULL)
        return NULL;
    self->version = version;
    self->nx = (size_t)nx;
    void *set_time, *set_states, *get_derivatives, *states, *x, *dx, *time;
    self->instance = PyLong_AsVoidPtr(instance);
    if ((self->instance == NULL && PyErr_Occurred()) ||
        address(calls, 0, &set_time) || address(calls, 1, &set_states) ||
        address(calls, 2, &get_derivatives) || address(calls, 3, &self->completed_step) ||
        address(flags, 0, &self->enter) || address(flags, 1, &self->terminate) ||
        address(buffers, 0, &states) || address(buffers, 1, &x) || address(buffers, 2, &dx) ||
        address(buffers, 3, &time) || block(inputs, &self->inputs, "inputs") ||
        block(outputs, &self->outputs, "outputs")) {
        Py_DECREF(self);
        return NULL;
    }
    self->set_time = (SetTimeFn)set_time;
    self->set_states = (SetStatesFn)set_states;
    self->get_derivatives = (GetDerivativesFn)get_derivatives;
    self->states = states;
    self->x = x;
    self->dx = dx;
    self->time = time;
    self->k = PyMem_Calloc(3 * self->nx + 1, sizeof(double));
    if (self->k == NULL) {
        Py_DECREF(self);
        return PyErr_NoMemory();
    }
    Py_INCREF(owners);
    self->owners = owners;
    return (PyObject *)self;
}

static void Kernel_dealloc(Kernel *self)
{
    PyMem_Free(self->k);
    Py_XDECREF(self->owners);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyMethodDef Kernel_methods[] = {
    {"substep", (PyCFunction)(void (*)(void))Kernel_substep, METH_FASTCALL,
     "substep(ta, tb) -> result: one RK4 step from ta, where the FMU is, to tb."},
    {"step", (PyCFunction)(void (*)(void))Kernel_step, METH_FASTCALL,
     "step(ta, tb) -> result: set the inputs, one RK4 step from ta to tb, get the outputs."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject KernelType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "cosim.plant._rk4.Kernel",
    .tp_doc = PyDoc_STR("Kernel(version, instance, calls, flags, buffers, nx, inputs, outputs, owners)\n"
                        "The plain RK4 path of one model-exchange FMU instance (see rk4_kernel.py)."),
    .tp_basicsize = sizeof(Kernel),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = Kernel_new,
    .tp_dealloc = (destructor)Kernel_dealloc,
    .tp_methods = Kernel_methods,
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "cosim.plant._rk4",
    .m_doc = PyDoc_STR("The plain RK4 path of a model-exchange FMU in one call (see rk4_kernel.py)."),
    .m_size = -1,
};

PyMODINIT_FUNC PyInit__rk4(void)
{
    if (PyType_Ready(&KernelType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL)
        return NULL;
    PyObject *roles = Py_BuildValue("(ssssss)", call_roles[0], call_roles[1], call_roles[2],
                                    call_roles[3], call_roles[4], call_roles[5]);
    int failed = roles == NULL || PyModule_AddObjectRef(m, "CALLS", roles) < 0 ||
                 PyModule_AddObjectRef(m, "Kernel", (PyObject *)&KernelType) < 0 ||
                 PyModule_AddIntConstant(m, "EVENT", KERNEL_EVENT) < 0;
    Py_XDECREF(roles);
    if (failed) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
