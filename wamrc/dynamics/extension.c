/* extension.c -- the CPython extension around the C functions of one generated folder.
 *
 * Not compiled on its own: wamrc.dynamics.compiled.module_source() writes, per generated
 * folder, a small source that includes this file and NAME_dynamics.h, defines one trampoline
 * per generated function (so every call has the exact prototype of the generated header) and
 * the table of FunctionSpec, and calls create_module() from PyInit_. It is built with the
 * folder's sources (the manifest's `sources`) by build_library under the strict flags (-std=c99 -Wall -Wextra -Werror -pedantic); Python's and
 * numpy's headers come in through -isystem.
 *
 * Each generated function becomes a Kernel object, called from Python as
 *
 *     kernel(*inputs, out=None, threads=1)
 *
 * with the inputs in the order of the C prototype (q, qd, qdd, then p), by position or name.
 * An input has its core shape (q: (ndof,)) or a batch of them ((N, ndof)); batched inputs share
 * N, unbatched ones are used for every state (e.g. one p for all states). The result has the
 * output's core shape (tau: (ndof,), M: (ndof, ndof)), with N in front when any input is
 * batched; it is a new array, or `out`, which must then be exactly that: float64, C-contiguous,
 * aligned, writable, that shape, sharing no memory with an input. Inputs are taken as they are
 * when they are C-contiguous native float64 arrays, and converted otherwise (numpy's safe
 * casting: integers and float32 are accepted, complex is not); every input value must be finite.
 * A batch runs in C without the GIL, over `threads` threads (contiguous blocks of states; every
 * state is computed by the same code whatever the split, so the results are bit-identical). Its
 * inputs are checked for finiteness CHECKED_STATES states at a time, just before those states
 * are computed (one pass over memory instead of two); a non-finite value raises for the first
 * such state, and `out` then holds the states computed before it.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <pthread.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#define MAX_PARAMETERS 8
#define MAX_CORE_DIMS 3
#define MAX_THREADS 256
#define SHAPE_TEXT 64
#define NAMES_TEXT 256
#define CHECKED_STATES 64 /* states of a batch checked, then computed, at a time */
#ifndef WAMRC_CHECK_FINITE
#define WAMRC_CHECK_FINITE 1 /* gen.bench builds a variant with 0 to measure what the check costs */
#endif

/* Calls one generated function with its C arguments in prototype order. */
typedef void (*Trampoline)(double *const *arguments);

typedef struct {
    const char *name;              /* the C parameter's name: q, qd, qdd, p, M, tau, ... */
    int output;                    /* 1: written by the function; 0: read */
    int ndim;                      /* 1 (vector), 2 (row-major matrix) or 3 (stacked matrices) */
    npy_intp shape[MAX_CORE_DIMS];
} Parameter;

typedef struct {
    const char *quantity;          /* the Python name: mass_matrix, inverse_dynamics, ... */
    const char *symbol;            /* the C name: NAME_mass_matrix, ... */
    Trampoline call;
    void (*address)(void);         /* the generated function itself, for C callers */
    int nparameters;
    Parameter parameters[MAX_PARAMETERS];
} FunctionSpec;

typedef struct {
    PyObject_HEAD
    vectorcallfunc vectorcall;
    const FunctionSpec *spec;
    int ninputs, noutputs;
    int inputs[MAX_PARAMETERS];    /* parameter index of the k-th input, the k-th output */
    int outputs[MAX_PARAMETERS];
    npy_intp sizes[MAX_PARAMETERS]; /* doubles of one state, per parameter */
} Kernel;

/* One argument of a call: the array used (a new reference) and how it is walked. */
typedef struct {
    PyArrayObject *array;
    double *data;
    npy_intp stride;               /* doubles from one state to the next: 0 if not batched */
} Operand;

/* One block of a batched call, and the first non-finite input value found in it. */
typedef struct {
    const FunctionSpec *spec;
    const Operand *operands;
    npy_intp begin, end;
    npy_intp fault_state;          /* -1: none */
    int fault_parameter;
    npy_intp fault_element;
} Block;

static PyObject *OUT_KEYWORD, *THREADS_KEYWORD;

/* "(7,)", "(N, 7)", "(7, 7)": `prefix` ("" or "N, ") and then the dimensions. */
static void format_shape(char *text, const char *prefix, int ndim, const npy_intp *shape)
{
    int k, used = snprintf(text, SHAPE_TEXT, "(%s", prefix);
    for (k = 0; k < ndim && used < SHAPE_TEXT; k++) {
        used += snprintf(text + used, (size_t)(SHAPE_TEXT - used), k ? ", %ld" : "%ld", (long)shape[k]);
    }
    if (used < SHAPE_TEXT) {
        snprintf(text + used, (size_t)(SHAPE_TEXT - used), ndim == 1 && !*prefix ? ",)" : ")");
    }
}

/* Index of the first NaN or infinity in x[0 .. n-1], or -1. A double is not finite iff its 11
 * exponent bits are all ones, i.e. iff adding 1 to the exponent field carries into the sign
 * bit: OR-ing those sums over the array takes three integer operations per value and no
 * branch, in four independent chains. */
static npy_intp first_non_finite(const double *x, npy_intp n)
{
    const uint64_t exponent = UINT64_C(0x7ff0000000000000), exponent_one = UINT64_C(1) << 52;
    uint64_t carries[4] = {0, 0, 0, 0}, bits;
    npy_intp i;
    int k;
    for (i = 0; i + 4 <= n; i += 4) {
        for (k = 0; k < 4; k++) {
            memcpy(&bits, x + i + k, sizeof bits);
            carries[k] |= (bits & exponent) + exponent_one;
        }
    }
    for (; i < n; i++) {
        memcpy(&bits, x + i, sizeof bits);
        carries[0] |= (bits & exponent) + exponent_one;
    }
    if (!((carries[0] | carries[1] | carries[2] | carries[3]) >> 63)) {
        return -1;
    }
    for (i = 0; i < n; i++) {
        memcpy(&bits, x + i, sizeof bits);
        if ((bits & exponent) == exponent) {
            return i;
        }
    }
    return -1;
}

static int is_native_double(PyArrayObject *array)
{
    return PyArray_TYPE(array) == NPY_DOUBLE && PyArray_ISNOTSWAPPED(array);
}

/* Replaces numpy's conversion error by one naming the function and the argument. */
static void raise_conversion_error(const FunctionSpec *spec, const Parameter *parameter)
{
#if PY_VERSION_HEX >= 0x030C0000
    PyObject *reason = PyErr_GetRaisedException();
#else
    PyObject *type, *reason, *traceback;
    PyErr_Fetch(&type, &reason, &traceback);
    Py_XDECREF(type);
    Py_XDECREF(traceback);
#endif
    PyErr_Format(PyExc_TypeError, "%s: %s must be float64 or safely castable to it (%S)",
                 spec->symbol, parameter->name, reason ? reason : Py_None);
    Py_XDECREF(reason);
}

/* "q[3] is nan" (state < 0: one state) or "q[12, 3] is nan" (state 12 of a batch). */
static void raise_non_finite(const FunctionSpec *spec, const Parameter *parameter, npy_intp state,
                             npy_intp element, double value)
{
    PyObject *number = PyFloat_FromDouble(value);
    if (number == NULL) {
        return;
    }
    if (state < 0) {
        PyErr_Format(PyExc_ValueError, "%s: %s[%zd] is %R; inputs must be finite", spec->symbol,
                     parameter->name, (Py_ssize_t)element, number);
    } else {
        PyErr_Format(PyExc_ValueError, "%s: %s[%zd, %zd] is %R; inputs must be finite", spec->symbol,
                     parameter->name, (Py_ssize_t)state, (Py_ssize_t)element, number);
    }
    Py_DECREF(number);
}

/* The k-th input as a C-contiguous float64 array (a new reference), batch size in *count
 * (-1 if not batched); NULL with an exception set if it has no float64 reading of the
 * accepted shapes, or is one state holding a non-finite value (a batch is checked piece by
 * piece in run_block, while its states are in cache). */
static PyArrayObject *input_array(const Kernel *self, int k, PyObject *value, npy_intp *count)
{
    const FunctionSpec *spec = self->spec;
    const Parameter *parameter = &spec->parameters[self->inputs[k]];
    PyArrayObject *array;
    char core[SHAPE_TEXT], batch[SHAPE_TEXT], got[SHAPE_TEXT];
    int ndim, batched, accepted, d;
    npy_intp bad;

    if (PyArray_Check(value) && is_native_double((PyArrayObject *)value)
        && PyArray_ISCARRAY_RO((PyArrayObject *)value)) {
        Py_INCREF(value);
        array = (PyArrayObject *)value;
    } else {
        array = (PyArrayObject *)PyArray_FromAny(value, PyArray_DescrFromType(NPY_DOUBLE), 0, 0,
                                                 NPY_ARRAY_CARRAY_RO, NULL);
        if (array == NULL) {
            raise_conversion_error(spec, parameter);
            return NULL;
        }
    }
    ndim = PyArray_NDIM(array);
    batched = ndim == parameter->ndim + 1;
    accepted = ndim == parameter->ndim || batched;
    for (d = 0; accepted && d < parameter->ndim; d++) {
        accepted = PyArray_DIM(array, batched + d) == parameter->shape[d];
    }
    if (!accepted) {
        format_shape(core, "", parameter->ndim, parameter->shape);
        format_shape(batch, "N, ", parameter->ndim, parameter->shape);
        format_shape(got, "", ndim, PyArray_DIMS(array));
        PyErr_Format(PyExc_ValueError, "%s: %s must have shape %s or %s, got %s",
                     spec->symbol, parameter->name, core, batch, got);
        Py_DECREF(array);
        return NULL;
    }
    *count = batched ? PyArray_DIM(array, 0) : -1;
    bad = WAMRC_CHECK_FINITE && !batched ? first_non_finite((const double *)PyArray_DATA(array), PyArray_SIZE(array)) : -1;
    if (bad >= 0) {
        raise_non_finite(spec, parameter, -1, bad, ((const double *)PyArray_DATA(array))[bad]);
        Py_DECREF(array);
        return NULL;
    }
    return array;
}

static int overlaps(PyArrayObject *a, PyArrayObject *b)
{
    const char *a0 = PyArray_BYTES(a), *b0 = PyArray_BYTES(b);
    return a0 < b0 + PyArray_NBYTES(b) && b0 < a0 + PyArray_NBYTES(a);
}

/* The array the k-th output is written to (a new reference): `given` after checking it, or a
 * new one. */
static PyArrayObject *output_array(const Kernel *self, int k, PyObject *given, npy_intp count,
                                   const Operand *operands)
{
    const FunctionSpec *spec = self->spec;
    const Parameter *parameter = &spec->parameters[self->outputs[k]];
    npy_intp shape[MAX_CORE_DIMS + 1];
    int batched = count >= 0, ndim = parameter->ndim + batched, same, d, j;
    PyArrayObject *array;
    char wanted[SHAPE_TEXT], got[SHAPE_TEXT];

    shape[0] = count;
    memcpy(shape + batched, parameter->shape, sizeof(npy_intp) * (size_t)parameter->ndim);
    if (given == NULL || given == Py_None) {
        return (PyArrayObject *)PyArray_SimpleNew(ndim, shape, NPY_DOUBLE);
    }
    if (!PyArray_Check(given)) {
        format_shape(wanted, "", ndim, shape);
        PyErr_Format(PyExc_TypeError, "%s: out (%s) must be a numpy array of shape %s, got %s",
                     spec->symbol, parameter->name, wanted, Py_TYPE(given)->tp_name);
        return NULL;
    }
    array = (PyArrayObject *)given;
    if (!is_native_double(array) || !PyArray_ISCARRAY(array)) {
        PyErr_Format(PyExc_TypeError,
                     "%s: out (%s) must be a writable, C-contiguous, aligned float64 array, got dtype %S%s%s",
                     spec->symbol, parameter->name, (PyObject *)PyArray_DESCR(array),
                     PyArray_ISCONTIGUOUS(array) ? "" : ", not C-contiguous",
                     PyArray_ISWRITEABLE(array) ? "" : ", read-only");
        return NULL;
    }
    same = PyArray_NDIM(array) == ndim;
    for (d = 0; same && d < ndim; d++) {
        same = PyArray_DIM(array, d) == shape[d];
    }
    if (!same) {
        format_shape(wanted, "", ndim, shape);
        format_shape(got, "", PyArray_NDIM(array), PyArray_DIMS(array));
        PyErr_Format(PyExc_ValueError, "%s: out (%s) must have shape %s, got %s",
                     spec->symbol, parameter->name, wanted, got);
        return NULL;
    }
    for (j = 0; j < spec->nparameters; j++) {
        if (operands[j].array != NULL && overlaps(array, operands[j].array)) {
            PyErr_Format(PyExc_ValueError, "%s: out (%s) shares memory with %s",
                         spec->symbol, parameter->name, spec->parameters[j].name);
            return NULL;
        }
    }
    Py_INCREF(array);
    return array;
}

/* Records in `block` the first non-finite value of a batched input in states start .. stop-1
 * (the smallest state, then the first input); returns whether there is one. */
static int find_fault(Block *block, npy_intp start, npy_intp stop)
{
    const FunctionSpec *spec = block->spec;
    npy_intp bad, state;
    int j;
    for (j = 0; j < spec->nparameters; j++) {
        const Operand *operand = &block->operands[j];
        if (spec->parameters[j].output || operand->stride == 0) {
            continue;
        }
        bad = first_non_finite(operand->data + start * operand->stride, (stop - start) * operand->stride);
        if (bad >= 0) {
            state = start + bad / operand->stride;
            block->fault_state = state;
            block->fault_parameter = j;
            block->fault_element = bad % operand->stride;
            stop = state; /* later inputs only matter if they fail at an earlier state */
        }
    }
    return block->fault_state >= 0;
}

/* The states of one block, CHECKED_STATES at a time: their batched inputs checked (while they
 * are in cache for the calls), then the calls; stops at a fault. */
static void run_block(Block *block)
{
    const FunctionSpec *spec = block->spec;
    double *arguments[MAX_PARAMETERS];
    npy_intp start, stop, i;
    int k;
    for (start = block->begin; start < block->end; start = stop) {
        stop = block->end - start > CHECKED_STATES ? start + CHECKED_STATES : block->end;
        if (WAMRC_CHECK_FINITE && find_fault(block, start, stop)) {
            return;
        }
        for (i = start; i < stop; i++) {
            for (k = 0; k < spec->nparameters; k++) {
                arguments[k] = block->operands[k].data + i * block->operands[k].stride;
            }
            spec->call(arguments);
        }
    }
}

static void *run_block_thread(void *block)
{
    run_block((Block *)block);
    return NULL;
}

/* States 0 .. count-1 in `threads` contiguous blocks, the first on the calling thread (and
 * any block whose thread cannot be started, too). Copies into *fault the first block's fault
 * (the smallest state), if any; returns whether there is one. */
static int run_batch(const FunctionSpec *spec, const Operand *operands, npy_intp count, int threads,
                     Block *fault)
{
    Block blocks[MAX_THREADS];
    pthread_t ids[MAX_THREADS];
    int started[MAX_THREADS], t;
    if (threads > count) {
        threads = (int)count;
    }
    for (t = 0; t < threads; t++) {
        blocks[t].spec = spec;
        blocks[t].operands = operands;
        blocks[t].begin = count * t / threads;
        blocks[t].end = count * (t + 1) / threads;
        blocks[t].fault_state = -1;
    }
    for (t = 1; t < threads; t++) {
        started[t] = pthread_create(&ids[t], NULL, run_block_thread, &blocks[t]) == 0;
    }
    run_block(&blocks[0]);
    for (t = 1; t < threads; t++) {
        if (started[t]) {
            pthread_join(ids[t], NULL);
        } else {
            run_block(&blocks[t]);
        }
    }
    for (t = 0; t < threads; t++) {
        if (blocks[t].fault_state >= 0) {
            *fault = blocks[t];
            return 1;
        }
    }
    return 0;
}

/* "q, qd, qdd": the names of the inputs (output = 0) or outputs (1). */
static void join_names(char *text, const Kernel *self, int output)
{
    int count = output ? self->noutputs : self->ninputs, used = 0, k;
    const int *indices = output ? self->outputs : self->inputs;
    text[0] = '\0';
    for (k = 0; k < count && used < NAMES_TEXT; k++) {
        used += snprintf(text + used, (size_t)(NAMES_TEXT - used), k ? ", %s" : "%s",
                         self->spec->parameters[indices[k]].name);
    }
}

static int keyword_index(const Kernel *self, PyObject *keyword)
{
    int k;
    for (k = 0; k < self->ninputs; k++) {
        if (PyUnicode_CompareWithASCIIString(keyword, self->spec->parameters[self->inputs[k]].name) == 0) {
            return k;
        }
    }
    return -1;
}

/* Sorts the call's arguments into values[] (by input), *out and *threads. */
static int parse_arguments(const Kernel *self, PyObject *const *args, Py_ssize_t npositional,
                           PyObject *kwnames, PyObject **values, PyObject **out, int *threads)
{
    const FunctionSpec *spec = self->spec;
    Py_ssize_t k, nkeywords = kwnames ? PyTuple_GET_SIZE(kwnames) : 0;
    if (npositional > self->ninputs) {
        char names[NAMES_TEXT];
        join_names(names, self, 0);
        PyErr_Format(PyExc_TypeError, "%s takes %d input%s (%s), got %zd", spec->symbol, self->ninputs,
                     self->ninputs == 1 ? "" : "s", names, npositional);
        return -1;
    }
    for (k = 0; k < npositional; k++) {
        values[k] = args[k];
    }
    for (k = 0; k < nkeywords; k++) {
        PyObject *keyword = PyTuple_GET_ITEM(kwnames, k), *value = args[npositional + k];
        int index;
        if (PyUnicode_Compare(keyword, OUT_KEYWORD) == 0) {
            *out = value;
        } else if (PyUnicode_Compare(keyword, THREADS_KEYWORD) == 0) {
            long number = PyLong_AsLong(value);
            if (number == -1 && PyErr_Occurred()) {
                return -1;
            }
            if (number < 1 || number > MAX_THREADS) {
                PyErr_Format(PyExc_ValueError, "%s: threads must be 1 .. %d, got %ld", spec->symbol, MAX_THREADS, number);
                return -1;
            }
            *threads = (int)number;
        } else if ((index = keyword_index(self, keyword)) < 0) {
            PyErr_Format(PyExc_TypeError, "%s got an unexpected keyword argument %R", spec->symbol, keyword);
            return -1;
        } else if (values[index] != NULL) {
            PyErr_Format(PyExc_TypeError, "%s got input %R twice", spec->symbol, keyword);
            return -1;
        } else {
            values[index] = value;
        }
    }
    for (k = 0; k < self->ninputs; k++) {
        if (values[k] == NULL) {
            PyErr_Format(PyExc_TypeError, "%s: missing input %s", spec->symbol,
                         spec->parameters[self->inputs[k]].name);
            return -1;
        }
    }
    return 0;
}

static PyObject *kernel_vectorcall(PyObject *object, PyObject *const *args, size_t nargsf, PyObject *kwnames)
{
    const Kernel *self = (const Kernel *)object;
    const FunctionSpec *spec = self->spec;
    PyObject *values[MAX_PARAMETERS] = {NULL}, *out = NULL, *result = NULL;
    Operand operands[MAX_PARAMETERS];
    double *arguments[MAX_PARAMETERS];
    npy_intp count = -1, n;
    int threads = 1, k, j;

    memset(operands, 0, sizeof operands);
    if (parse_arguments(self, args, PyVectorcall_NARGS(nargsf), kwnames, values, &out, &threads) < 0) {
        return NULL;
    }
    for (k = 0; k < self->ninputs; k++) {
        j = self->inputs[k];
        operands[j].array = input_array(self, k, values[k], &n);
        if (operands[j].array == NULL) {
            goto done;
        }
        if (n >= 0) {
            if (count >= 0 && n != count) {
                PyErr_Format(PyExc_ValueError, "%s: %s holds %zd states but an earlier input holds %zd",
                             spec->symbol, spec->parameters[j].name, (Py_ssize_t)n, (Py_ssize_t)count);
                goto done;
            }
            count = n;
            operands[j].stride = self->sizes[j];
        }
    }
    if (self->noutputs > 1 && out != NULL && out != Py_None
        && !(PyTuple_Check(out) && PyTuple_GET_SIZE(out) == self->noutputs)) {
        PyErr_Format(PyExc_TypeError, "%s: out must be a tuple of %d arrays", spec->symbol, self->noutputs);
        goto done;
    }
    for (k = 0; k < self->noutputs; k++) {
        PyObject *given = self->noutputs > 1 && out != NULL && out != Py_None ? PyTuple_GET_ITEM(out, k) : out;
        j = self->outputs[k];
        operands[j].array = output_array(self, k, given, count, operands);
        if (operands[j].array == NULL) {
            goto done;
        }
        operands[j].stride = count >= 0 ? self->sizes[j] : 0;
    }
    for (j = 0; j < spec->nparameters; j++) {
        operands[j].data = (double *)PyArray_DATA(operands[j].array);
    }
    if (count < 0) {
        for (j = 0; j < spec->nparameters; j++) {
            arguments[j] = operands[j].data;
        }
        spec->call(arguments);
    } else if (count > 0) {
        Block fault;
        int failed;
        Py_BEGIN_ALLOW_THREADS
        failed = run_batch(spec, operands, count, threads, &fault);
        Py_END_ALLOW_THREADS
        if (failed) {
            const Operand *operand = &operands[fault.fault_parameter];
            raise_non_finite(spec, &spec->parameters[fault.fault_parameter], fault.fault_state, fault.fault_element,
                             operand->data[fault.fault_state * operand->stride + fault.fault_element]);
            goto done;
        }
    }
    if (self->noutputs == 1) {
        result = (PyObject *)operands[self->outputs[0]].array;
        Py_INCREF(result);
    } else if ((result = PyTuple_New(self->noutputs)) != NULL) {
        for (k = 0; k < self->noutputs; k++) {
            PyObject *array = (PyObject *)operands[self->outputs[k]].array;
            Py_INCREF(array);
            PyTuple_SET_ITEM(result, k, array);
        }
    }
done:
    for (j = 0; j < spec->nparameters; j++) {
        Py_XDECREF(operands[j].array);
    }
    return result;
}

static PyObject *names_of(const Kernel *self, int output)
{
    int count = output ? self->noutputs : self->ninputs, k;
    const int *indices = output ? self->outputs : self->inputs;
    PyObject *names = PyTuple_New(count);
    for (k = 0; names != NULL && k < count; k++) {
        PyObject *name = PyUnicode_FromString(self->spec->parameters[indices[k]].name);
        if (name == NULL) {
            Py_CLEAR(names);
        } else {
            PyTuple_SET_ITEM(names, k, name);
        }
    }
    return names;
}

static PyObject *shapes_of(const Kernel *self)
{
    const FunctionSpec *spec = self->spec;
    PyObject *shapes = PyDict_New();
    int j, d;
    for (j = 0; shapes != NULL && j < spec->nparameters; j++) {
        PyObject *shape = PyTuple_New(spec->parameters[j].ndim);
        for (d = 0; shape != NULL && d < spec->parameters[j].ndim; d++) {
            PyTuple_SET_ITEM(shape, d, PyLong_FromSsize_t((Py_ssize_t)spec->parameters[j].shape[d]));
        }
        if (shape == NULL || PyDict_SetItemString(shapes, spec->parameters[j].name, shape) < 0) {
            Py_CLEAR(shapes);
        }
        Py_XDECREF(shape);
    }
    return shapes;
}

/* "wam7_inverse_dynamics(q, qd, qdd) -> tau" */
static PyObject *signature_of(const Kernel *self)
{
    char inputs[NAMES_TEXT], outputs[NAMES_TEXT];
    join_names(inputs, self, 0);
    join_names(outputs, self, 1);
    return PyUnicode_FromFormat("%s(%s) -> %s", self->spec->symbol, inputs, outputs);
}

static PyObject *kernel_name(PyObject *self, void *closure)
{
    (void)closure;
    return PyUnicode_FromString(((Kernel *)self)->spec->quantity);
}

static PyObject *kernel_symbol(PyObject *self, void *closure)
{
    (void)closure;
    return PyUnicode_FromString(((Kernel *)self)->spec->symbol);
}

static PyObject *kernel_inputs(PyObject *self, void *closure)
{
    (void)closure;
    return names_of((Kernel *)self, 0);
}

static PyObject *kernel_outputs(PyObject *self, void *closure)
{
    (void)closure;
    return names_of((Kernel *)self, 1);
}

static PyObject *kernel_shapes(PyObject *self, void *closure)
{
    (void)closure;
    return shapes_of((Kernel *)self);
}

static PyObject *kernel_address(PyObject *self, void *closure)
{
    (void)closure;
    return PyLong_FromSize_t((size_t)(uintptr_t)((Kernel *)self)->spec->address);
}

static PyObject *kernel_doc(PyObject *self, void *closure)
{
    PyObject *signature = signature_of((Kernel *)self), *doc;
    (void)closure;
    if (signature == NULL) {
        return NULL;
    }
    doc = PyUnicode_FromFormat(
        "%U\n\nThe generated C function %s (see its header). Inputs by position or name, each of its "
        "shape in .shapes or a batch (N, ...) of them; returns a new array, or writes out=; "
        "threads=T splits a batch over T threads (bit-identical results).", signature, ((Kernel *)self)->spec->symbol);
    Py_DECREF(signature);
    return doc;
}

static PyObject *kernel_repr(PyObject *self)
{
    PyObject *signature = signature_of((Kernel *)self), *text;
    if (signature == NULL) {
        return NULL;
    }
    text = PyUnicode_FromFormat("<compiled %U>", signature);
    Py_DECREF(signature);
    return text;
}

static PyGetSetDef kernel_getset[] = {
    {"__name__", kernel_name, NULL, "the quantity (the attribute name)", NULL},
    {"__doc__", kernel_doc, NULL, NULL, NULL},
    {"symbol", kernel_symbol, NULL, "the generated C function's name", NULL},
    {"inputs", kernel_inputs, NULL, "input names, in call order", NULL},
    {"outputs", kernel_outputs, NULL, "output names", NULL},
    {"shapes", kernel_shapes, NULL, "shape of one state of every C argument, by name", NULL},
    {"address", kernel_address, NULL, "the generated C function's address (for C callers)", NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

static PyTypeObject KernelType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "wamrc.dynamics.Kernel",
    .tp_basicsize = sizeof(Kernel),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_VECTORCALL,
    .tp_vectorcall_offset = offsetof(Kernel, vectorcall),
    .tp_call = PyVectorcall_Call,
    .tp_repr = kernel_repr,
    .tp_getset = kernel_getset,
};

static PyObject *new_kernel(const FunctionSpec *spec)
{
    Kernel *self;
    int j, d;
    if (spec->nparameters > MAX_PARAMETERS) {
        PyErr_Format(PyExc_ValueError, "%s: more than %d parameters", spec->symbol, MAX_PARAMETERS);
        return NULL;
    }
    self = PyObject_New(Kernel, &KernelType);
    if (self == NULL) {
        return NULL;
    }
    self->vectorcall = kernel_vectorcall;
    self->spec = spec;
    self->ninputs = self->noutputs = 0;
    for (j = 0; j < spec->nparameters; j++) {
        if (spec->parameters[j].output) {
            self->outputs[self->noutputs++] = j;
        } else {
            self->inputs[self->ninputs++] = j;
        }
        self->sizes[j] = 1;
        for (d = 0; d < spec->parameters[j].ndim; d++) {
            self->sizes[j] *= spec->parameters[j].shape[d];
        }
    }
    return (PyObject *)self;
}

static struct PyModuleDef module_definition = {
    PyModuleDef_HEAD_INIT,
    .m_doc = "The generated dynamics of one folder as Kernel objects (module attribute `functions`).",
    .m_size = -1,
};

/* The module: `functions`, a dict quantity -> Kernel, in table order. */
static PyObject *create_module(const char *name, const FunctionSpec *specs, int count)
{
    PyObject *module, *functions;
    int k;
    import_array();
    if (PyType_Ready(&KernelType) < 0) {
        return NULL;
    }
    if (OUT_KEYWORD == NULL) {
        OUT_KEYWORD = PyUnicode_InternFromString("out");
        THREADS_KEYWORD = PyUnicode_InternFromString("threads");
        if (OUT_KEYWORD == NULL || THREADS_KEYWORD == NULL) {
            return NULL;
        }
    }
    module_definition.m_name = name;
    module = PyModule_Create(&module_definition);
    functions = module ? PyDict_New() : NULL;
    if (functions == NULL || PyModule_AddObject(module, "functions", functions) < 0) {
        Py_XDECREF(functions);
        Py_XDECREF(module);
        return NULL;
    }
    for (k = 0; k < count; k++) {
        PyObject *kernel = new_kernel(&specs[k]);
        if (kernel == NULL || PyDict_SetItemString(functions, specs[k].quantity, kernel) < 0) {
            Py_XDECREF(kernel);
            Py_DECREF(module);
            return NULL;
        }
        Py_DECREF(kernel);
    }
    return module;
}
