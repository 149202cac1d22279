/* The fleet's cooperation measures of one tick (see fleet.py): theta = G^T xi and
   V_c = sum w_i V3_i + 1/2 theta'theta + 1/2 sum zeta_i^2 / e_i, with w_i = d_i / e_i.

   Why in C: the orchestrator evaluates them every tick on the clock's critical path, and theta
   is a dense (n - 1) x n product. numpy's per-call overhead dominated a small fleet, and plain
   Python floats (even compiled) a large one. Every sum runs term by term in index order from
   0.0, compiled without fused multiply-adds (setup.py): the one arithmetic every caller gets,
   on every machine. */

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <string.h>

typedef struct {
    PyObject_HEAD
    Py_ssize_t n;      /* vessels */
    double *G_T;       /* (n - 1) x n, row by row */
    double *weights;   /* n: d_i / e_i */
    double *e;         /* n */
    Py_ssize_t *at;    /* 3 n: where xi, zeta and V3 of each vessel lie in a tick's values */
    Py_ssize_t reach;  /* 1 + the largest position: the fewest values a tick may have */
} Measures;

/* Whether a buffer holds float64 (native byte order, any of its spellings). */
static int holds_float64(const Py_buffer *view)
{
    const char *format = view->format == NULL ? "B" : view->format;
    if (format[0] == '<' || format[0] == '=' || format[0] == '@')
        format++;
    return view->itemsize == 8 && strcmp(format, "d") == 0;
}

/* `count` float64 from a buffer of exactly that many, into `out`. */
static int copy_doubles(PyObject *source, Py_ssize_t count, double *out, const char *what)
{
    Py_buffer view;
    if (PyObject_GetBuffer(source, &view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return -1;
    int ok = holds_float64(&view) && view.len == count * 8;
    if (ok)
        memcpy(out, view.buf, (size_t)count * sizeof(double));
    else
        PyErr_Format(PyExc_ValueError, "CooperationMeasures: %s must be %zd float64, got %zd bytes", what, count, view.len);
    PyBuffer_Release(&view);
    return ok ? 0 : -1;
}

static PyObject *Measures_new(PyTypeObject *type, PyObject *args, PyObject *kwargs)
{
    static char *keywords[] = {"n", "G_T", "weights", "e", "positions", NULL};
    Py_ssize_t n;
    PyObject *G_T, *weights, *e, *positions;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "nOOOO!", keywords, &n, &G_T, &weights, &e, &PyTuple_Type, &positions))
        return NULL;
    if (n < 1 || PyTuple_GET_SIZE(positions) != 3 * n) {
        PyErr_Format(PyExc_ValueError, "CooperationMeasures: needs n >= 1 and 3 n positions (xi, zeta, V3), got n = %zd and %zd",
                     n, PyTuple_GET_SIZE(positions));
        return NULL;
    }
    Measures *self = (Measures *)type->tp_alloc(type, 0);
    if (self == NULL)
        return NULL;
    self->n = n;
    self->G_T = PyMem_Calloc((size_t)((n - 1) * n + 1), sizeof(double));
    self->weights = PyMem_Calloc((size_t)n, sizeof(double));
    self->e = PyMem_Calloc((size_t)n, sizeof(double));
    self->at = PyMem_Calloc((size_t)(3 * n), sizeof(Py_ssize_t));
    if (self->G_T == NULL || self->weights == NULL || self->e == NULL || self->at == NULL) {
        Py_DECREF(self);
        return PyErr_NoMemory();
    }
    if (copy_doubles(G_T, (n - 1) * n, self->G_T, "G_T") < 0 || copy_doubles(weights, n, self->weights, "weights") < 0 ||
        copy_doubles(e, n, self->e, "e") < 0) {
        Py_DECREF(self);
        return NULL;
    }
    for (Py_ssize_t k = 0; k < 3 * n; k++) {
        Py_ssize_t position = PyLong_AsSsize_t(PyTuple_GET_ITEM(positions, k));
        if (position < 0) {
            if (!PyErr_Occurred())
                PyErr_Format(PyExc_ValueError, "CooperationMeasures: position %zd is negative", position);
            Py_DECREF(self);
            return NULL;
        }
        self->at[k] = position;
        if (position + 1 > self->reach)
            self->reach = position + 1;
    }
    return (PyObject *)self;
}

static PyObject *Measures_call(Measures *self, PyObject *args, PyObject *kwargs)
{
    PyObject *source;
    if (!PyArg_ParseTuple(args, "O:CooperationMeasures", &source))
        return NULL;
    Py_buffer view;
    if (PyObject_GetBuffer(source, &view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return NULL;
    if (!holds_float64(&view) || view.len < self->reach * 8) {
        PyErr_Format(PyExc_ValueError, "CooperationMeasures: a tick's values must be at least %zd float64, got %zd bytes of format %s",
                     self->reach, view.len, view.format == NULL ? "B" : view.format);
        PyBuffer_Release(&view);
        return NULL;
    }
    const double *values = (const double *)view.buf;
    const Py_ssize_t n = self->n, *xi_at = self->at, *zeta_at = self->at + n, *V3_at = self->at + 2 * n;
    PyObject *out = PyList_New(n);
    if (out == NULL) {
        PyBuffer_Release(&view);
        return NULL;
    }
    double square_sum = 0.0;
    for (Py_ssize_t k = 0; k < n - 1; k++) {
        const double *row = self->G_T + k * n;
        double theta_k = 0.0;
        for (Py_ssize_t j = 0; j < n; j++)
            theta_k += row[j] * values[xi_at[j]];
        square_sum += theta_k * theta_k;
        PyObject *item = PyFloat_FromDouble(theta_k);
        if (item == NULL) {
            Py_DECREF(out);
            PyBuffer_Release(&view);
            return NULL;
        }
        PyList_SET_ITEM(out, k, item);
    }
    double path_following = 0.0, speed = 0.0;
    for (Py_ssize_t i = 0; i < n; i++) {
        const double zeta = values[zeta_at[i]];
        path_following += self->weights[i] * values[V3_at[i]];
        speed += zeta * zeta / self->e[i];
    }
    PyBuffer_Release(&view);
    PyObject *V_c = PyFloat_FromDouble(path_following + 0.5 * square_sum + 0.5 * speed);
    if (V_c == NULL) {
        Py_DECREF(out);
        return NULL;
    }
    PyList_SET_ITEM(out, n - 1, V_c);
    return out;
}

static void Measures_dealloc(Measures *self)
{
    PyMem_Free(self->G_T);
    PyMem_Free(self->weights);
    PyMem_Free(self->e);
    PyMem_Free(self->at);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyTypeObject MeasuresType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "agents.cpf._measures.CooperationMeasures",
    .tp_doc = PyDoc_STR("CooperationMeasures(n, G_T, weights, e, positions)\n"
                        "Called with a tick's float64 values: [*theta, V_c] (see fleet.py)."),
    .tp_basicsize = sizeof(Measures),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = Measures_new,
    .tp_dealloc = (destructor)Measures_dealloc,
    .tp_call = (ternaryfunc)Measures_call,
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "agents.cpf._measures",
    .m_doc = PyDoc_STR("The fleet's cooperation measures of one tick in one call."),
    .m_size = -1,
};

PyMODINIT_FUNC PyInit__measures(void)
{
    if (PyType_Ready(&MeasuresType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL)
        return NULL;
    if (PyModule_AddObjectRef(m, "CooperationMeasures", (PyObject *)&MeasuresType) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
