/* The bytes of one logged step, made in one call each from the step's flat float64 values
   (see writer.py): every vessel's record, and every vessel's frame as one
   foxglove.FrameTransforms message.

   Why in C: building the transforms from the SDK's typed classes takes three native objects
   per vessel per step (the translation, the rotation, the transform), which cost more than
   all the rest of the step's log together, and numpy's per-call overhead dominated the
   records of a small fleet. A norm is the square root of the sum of the squares, summed in
   order; the rotation about z by psi is (sin(psi/2), cos(psi/2)) from the C library that
   Python's math module calls, the bits the SDK's classes were given before.

   The protobuf encoding is the one the SDK's own encoder writes (FrameTransforms.encode(),
   tests/test_log_step_bytes.py checks it byte for byte): fields in number order, a double
   or integer equal to zero and an empty string left out (proto3's defaults), nested messages
   always present. A vessel whose pose is not finite is left out of the step. */

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <string.h>

#if PY_BIG_ENDIAN
#error "the log's records are little-endian float64, copied as they are in memory"
#endif

/* Protobuf tags: (field number << 3) | wire type (0 varint, 1 fixed64, 2 length-delimited). */
enum {
    TAG_TRANSFORMS = 0x0A, /* FrameTransforms.transforms = 1 */
    TAG_TIMESTAMP = 0x0A,  /* FrameTransform.timestamp = 1 */
    TAG_PARENT = 0x12,     /* FrameTransform.parent_frame_id = 2 */
    TAG_CHILD = 0x1A,      /* FrameTransform.child_frame_id = 3 */
    TAG_TRANSLATION = 0x22, /* FrameTransform.translation = 4 */
    TAG_ROTATION = 0x2A,   /* FrameTransform.rotation = 5 */
    TAG_SECONDS = 0x08,    /* google.protobuf.Timestamp.seconds = 1 */
    TAG_NANOS = 0x10,      /* google.protobuf.Timestamp.nanos = 2 */
    TAG_X = 0x09,          /* Vector3.x = 1 */
    TAG_Y = 0x11,          /* Vector3.y = 2 */
    TAG_QZ = 0x19,         /* Quaternion.z = 3 */
    TAG_QW = 0x21,         /* Quaternion.w = 4 */
};

#define NANOS_PER_SECOND 1000000000ULL

typedef struct {
    double x, y, qz, qw;
    size_t translation, rotation, body; /* encoded sizes, from the first pass to the second */
    bool drawn;                         /* its pose is finite */
} Frame;

typedef struct {
    PyObject_HEAD
    Py_ssize_t vessels;
    Py_ssize_t record_length; /* float64 values per vessel */
    Py_ssize_t norms;         /* norms appended to each record */
    Py_ssize_t *norm_at;      /* (offset, length) of each norm's vector within a record */
    Py_ssize_t pose[3];       /* offsets of x, y, psi within a record */
    PyObject *parent;         /* bytes: the frame every vessel's frame is given in */
    PyObject *children;       /* tuple of bytes: each vessel's frame */
    Frame *frames;            /* one per vessel, filled by each transforms() call */
} StepBytes;

static size_t varint_size(uint64_t value)
{
    size_t size = 1;
    while (value >= 0x80) {
        value >>= 7;
        size++;
    }
    return size;
}

static char *put_varint(char *out, uint64_t value)
{
    while (value >= 0x80) {
        *out++ = (char)((value & 0x7F) | 0x80);
        value >>= 7;
    }
    *out++ = (char)value;
    return out;
}

static char *put_double(char *out, int tag, double value)
{
    *out++ = (char)tag;
    memcpy(out, &value, sizeof value);
    return out + sizeof value;
}

static char *put_string(char *out, int tag, PyObject *bytes)
{
    Py_ssize_t size = PyBytes_GET_SIZE(bytes);
    if (size == 0)
        return out;
    *out++ = (char)tag;
    out = put_varint(out, (uint64_t)size);
    memcpy(out, PyBytes_AS_STRING(bytes), (size_t)size);
    return out + size;
}

static size_t string_field_size(PyObject *bytes)
{
    size_t size = (size_t)PyBytes_GET_SIZE(bytes);
    return size == 0 ? 0 : 1 + varint_size(size) + size;
}

static size_t doubles_size(double a, double b)
{
    return (a != 0.0 ? 9 : 0) + (b != 0.0 ? 9 : 0);
}

/* The step's values as `vessels * record_length` float64 in one C-contiguous buffer. */
static const double *get_values(StepBytes *self, PyObject *values, Py_buffer *view)
{
    if (PyObject_GetBuffer(values, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return NULL;
    const char *format = view->format == NULL ? "B" : view->format;
    if (format[0] == '<' || format[0] == '=' || format[0] == '@')
        format++;
    Py_ssize_t expected = self->vessels * self->record_length;
    if (view->itemsize != 8 || strcmp(format, "d") != 0 || view->len != expected * 8) {
        PyErr_Format(PyExc_ValueError, "values: expected %zd contiguous float64 (%zd vessels of %zd), got %zd bytes of format %s",
                     expected, self->vessels, self->record_length, view->len, view->format == NULL ? "B" : view->format);
        PyBuffer_Release(view);
        return NULL;
    }
    return (const double *)view->buf;
}

static PyObject *StepBytes_records(StepBytes *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2 || !PyBytes_Check(args[0])) {
        PyErr_SetString(PyExc_TypeError, "records(head: bytes, values) takes two arguments");
        return NULL;
    }
    Py_buffer view;
    const double *values = get_values(self, args[1], &view);
    if (values == NULL)
        return NULL;
    PyObject *head = args[0];
    Py_ssize_t head_size = PyBytes_GET_SIZE(head);
    Py_ssize_t values_size = 8 * self->record_length;
    PyObject *records = PyList_New(self->vessels);
    for (Py_ssize_t v = 0; records != NULL && v < self->vessels; v++) {
        PyObject *record = PyBytes_FromStringAndSize(NULL, head_size + values_size + 8 * self->norms);
        if (record == NULL) {
            Py_CLEAR(records);
            break;
        }
        const double *own = values + v * self->record_length;
        char *out = PyBytes_AS_STRING(record);
        memcpy(out, PyBytes_AS_STRING(head), (size_t)head_size);
        memcpy(out + head_size, own, (size_t)values_size);
        out += head_size + values_size;
        for (Py_ssize_t k = 0; k < self->norms; k++) {
            const double *vector = own + self->norm_at[2 * k];
            double squares = vector[0] * vector[0];
            for (Py_ssize_t i = 1; i < self->norm_at[2 * k + 1]; i++)
                squares += vector[i] * vector[i];
            double norm = sqrt(squares);
            memcpy(out + 8 * k, &norm, sizeof norm);
        }
        PyList_SET_ITEM(records, v, record);
    }
    PyBuffer_Release(&view);
    return records;
}

static PyObject *StepBytes_transforms(StepBytes *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "transforms(sec: int, nsec: int, values) takes three arguments");
        return NULL;
    }
    unsigned long long sec = PyLong_AsUnsignedLongLong(args[0]);
    if (sec == (unsigned long long)-1 && PyErr_Occurred())
        return NULL;
    unsigned long long nsec = PyLong_AsUnsignedLongLong(args[1]);
    if (nsec == (unsigned long long)-1 && PyErr_Occurred())
        return NULL;
    if (sec > UINT32_MAX || nsec >= NANOS_PER_SECOND) {
        PyErr_Format(PyExc_ValueError, "transforms: time %llu s %llu ns is not a Foxglove timestamp "
                     "(seconds below 2**32, nanoseconds below 10**9)", sec, nsec);
        return NULL;
    }
    Py_buffer view;
    const double *values = get_values(self, args[2], &view);
    if (values == NULL)
        return NULL;

    size_t stamp = (sec ? 1 + varint_size(sec) : 0) + (nsec ? 1 + varint_size(nsec) : 0);
    size_t names = string_field_size(self->parent);
    size_t total = 0;
    for (Py_ssize_t v = 0; v < self->vessels; v++) {
        const double *own = values + v * self->record_length;
        Frame *frame = &self->frames[v];
        double x = own[self->pose[0]], y = own[self->pose[1]], psi = own[self->pose[2]];
        frame->drawn = isfinite(x) && isfinite(y) && isfinite(psi);
        if (!frame->drawn)
            continue;
        double half = 0.5 * psi;
        frame->x = x;
        frame->y = y;
        frame->qz = sin(half);
        frame->qw = cos(half);
        frame->translation = doubles_size(x, y);
        frame->rotation = doubles_size(frame->qz, frame->qw);
        frame->body = 1 + varint_size(stamp) + stamp + names + string_field_size(PyTuple_GET_ITEM(self->children, v)) +
                      1 + varint_size(frame->translation) + frame->translation + 1 + varint_size(frame->rotation) +
                      frame->rotation;
        total += 1 + varint_size(frame->body) + frame->body;
    }
    PyBuffer_Release(&view);

    PyObject *message = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)total);
    if (message == NULL)
        return NULL;
    char *out = PyBytes_AS_STRING(message);
    for (Py_ssize_t v = 0; v < self->vessels; v++) {
        const Frame *frame = &self->frames[v];
        if (!frame->drawn)
            continue;
        PyObject *child = PyTuple_GET_ITEM(self->children, v);
        *out++ = TAG_TRANSFORMS;
        out = put_varint(out, frame->body);
        *out++ = TAG_TIMESTAMP;
        out = put_varint(out, stamp);
        if (sec) {
            *out++ = TAG_SECONDS;
            out = put_varint(out, sec);
        }
        if (nsec) {
            *out++ = TAG_NANOS;
            out = put_varint(out, nsec);
        }
        out = put_string(out, TAG_PARENT, self->parent);
        out = put_string(out, TAG_CHILD, child);
        *out++ = TAG_TRANSLATION;
        out = put_varint(out, frame->translation);
        if (frame->x != 0.0)
            out = put_double(out, TAG_X, frame->x);
        if (frame->y != 0.0)
            out = put_double(out, TAG_Y, frame->y);
        *out++ = TAG_ROTATION;
        out = put_varint(out, frame->rotation);
        if (frame->qz != 0.0)
            out = put_double(out, TAG_QZ, frame->qz);
        if (frame->qw != 0.0)
            out = put_double(out, TAG_QW, frame->qw);
    }
    return message;
}

/* An offset within a record: an int in [0, record_length - span]. */
static int offset_in_record(PyObject *item, Py_ssize_t record_length, Py_ssize_t span, Py_ssize_t *offset, const char *what)
{
    *offset = PyLong_AsSsize_t(item);
    if (*offset == -1 && PyErr_Occurred())
        return -1;
    if (*offset < 0 || *offset + span > record_length) {
        PyErr_Format(PyExc_ValueError, "%s at %zd (length %zd) is outside a record of %zd values", what, *offset, span, record_length);
        return -1;
    }
    return 0;
}

static PyObject *StepBytes_new(PyTypeObject *type, PyObject *args, PyObject *kwargs)
{
    static char *keywords[] = {"vessels", "record_length", "norms", "pose", "parent", "children", NULL};
    Py_ssize_t vessels, record_length;
    PyObject *norms, *pose, *parent, *children;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "nnO!O!SO!", keywords, &vessels, &record_length, &PyTuple_Type, &norms,
                                     &PyTuple_Type, &pose, &parent, &PyTuple_Type, &children))
        return NULL;
    if (vessels < 1 || record_length < 1 || PyTuple_GET_SIZE(pose) != 3 || PyTuple_GET_SIZE(children) != vessels) {
        PyErr_SetString(PyExc_ValueError, "StepBytes: needs vessels >= 1, record_length >= 1, a pose (x, y, psi) and a child frame per vessel");
        return NULL;
    }
    for (Py_ssize_t v = 0; v < vessels; v++) {
        if (!PyBytes_Check(PyTuple_GET_ITEM(children, v))) {
            PyErr_SetString(PyExc_TypeError, "StepBytes: child frames are bytes");
            return NULL;
        }
    }
    StepBytes *self = (StepBytes *)type->tp_alloc(type, 0);
    if (self == NULL)
        return NULL;
    self->vessels = vessels;
    self->record_length = record_length;
    self->norms = PyTuple_GET_SIZE(norms);
    self->norm_at = PyMem_Calloc((size_t)self->norms * 2 + 1, sizeof(Py_ssize_t));
    self->frames = PyMem_Calloc((size_t)vessels, sizeof(Frame));
    Py_INCREF(parent);
    self->parent = parent;
    Py_INCREF(children);
    self->children = children;
    if (self->norm_at == NULL || self->frames == NULL) {
        Py_DECREF(self);
        return PyErr_NoMemory();
    }
    for (Py_ssize_t k = 0; k < 3; k++) {
        if (offset_in_record(PyTuple_GET_ITEM(pose, k), record_length, 1, &self->pose[k], "a pose value") < 0) {
            Py_DECREF(self);
            return NULL;
        }
    }
    for (Py_ssize_t k = 0; k < self->norms; k++) {
        PyObject *place = PyTuple_GET_ITEM(norms, k);
        Py_ssize_t length = -1;
        if (!PyTuple_Check(place) || PyTuple_GET_SIZE(place) != 2 ||
            (length = PyLong_AsSsize_t(PyTuple_GET_ITEM(place, 1))) < 1) {
            if (!PyErr_Occurred())
                PyErr_SetString(PyExc_ValueError, "StepBytes: each norm is (offset, length >= 1)");
            Py_DECREF(self);
            return NULL;
        }
        self->norm_at[2 * k + 1] = length;
        if (offset_in_record(PyTuple_GET_ITEM(place, 0), record_length, length, &self->norm_at[2 * k], "a norm's vector") < 0) {
            Py_DECREF(self);
            return NULL;
        }
    }
    return (PyObject *)self;
}

static void StepBytes_dealloc(StepBytes *self)
{
    PyMem_Free(self->norm_at);
    PyMem_Free(self->frames);
    Py_XDECREF(self->parent);
    Py_XDECREF(self->children);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyMethodDef StepBytes_methods[] = {
    {"records", (PyCFunction)(void (*)(void))StepBytes_records, METH_FASTCALL,
     "records(head, values) -> list of bytes: per vessel the head, its values, then its norms."},
    {"transforms", (PyCFunction)(void (*)(void))StepBytes_transforms, METH_FASTCALL,
     "transforms(sec, nsec, values) -> bytes: every vessel's frame at that time, one FrameTransforms message."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject StepBytesType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "cosim.log._step.StepBytes",
    .tp_doc = PyDoc_STR("StepBytes(vessels, record_length, norms, pose, parent, children)\n"
                        "The bytes of one logged step from its flat float64 values (see writer.py)."),
    .tp_basicsize = sizeof(StepBytes),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = StepBytes_new,
    .tp_dealloc = (destructor)StepBytes_dealloc,
    .tp_methods = StepBytes_methods,
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "cosim.log._step",
    .m_doc = PyDoc_STR("The bytes of one logged step in one call each: the vessel records and the /tf message."),
    .m_size = -1,
};

PyMODINIT_FUNC PyInit__step(void)
{
    if (PyType_Ready(&StepBytesType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL)
        return NULL;
    if (PyModule_AddObjectRef(m, "StepBytes", (PyObject *)&StepBytesType) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
