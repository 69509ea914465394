/*
 * module.c — the CPython extension `_sat`; with module_options.c (the option schema's parsing and
 * export) the only files of the project that include Python.h.
 *
 * Wraps the public C API of csrc/include/sat.h (sat_transfer_*, sat_contour_*) for the bpy-free
 * Python layer (addon/sketch_transfer/engine.py is its only importer). Built against the limited
 * API of Python 3.10 (Py_LIMITED_API=0x030A0000), so one `_sat.abi3.so` serves every CPython >= 3.10,
 * Blender's included (official builds of Blender 3.1-4.0 bundle 3.10).
 *
 * Design, after CPython's own Modules/xxlimited.c and Modules/_bz2module.c:
 *  - multi-phase initialization; the exception and the Transfer type live in the module state, no
 *    globals;
 *  - one exception type, `_sat.Error` (a ValueError), with attributes `status`, `stage`, `index`;
 *    `raise_status` is the ONE place that turns a sat_status into a Python exception;
 *  - arrays cross the boundary as array.array / memoryview / bytes objects (typecode 'd' for
 *    positions, 'i' for int32 indices), checked for type, item size and length with the argument
 *    named; not through the buffer protocol, which the 3.10 limited API lacks (see buffer_get);
 *  - the GIL is released only around calls into the C core, which touch no Python object; every
 *    buffer, pointer array and scratch block they use is acquired before and released after. The
 *    progress callback takes the GIL back with PyGILState_Ensure to call the Python callable.
 *
 * Ownership: sat_transfer_create copies every input, so the buffers given to Transfer() are held
 * only for the duration of that call; frame() and inbetween() hold theirs only while they run.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "sat.h"
#include "module_options.h"

/* ------------------------------------------------------------------------------------------------
 * Module state
 * --------------------------------------------------------------------------------------------- */

typedef struct module_state {
  PyObject *error_type;    /* _sat.Error */
  PyObject *transfer_type; /* _sat.Transfer */
} module_state;

static module_state *state_of_module(PyObject *module) { return (module_state *)PyModule_GetState(module); }

/* ------------------------------------------------------------------------------------------------
 * Status -> exception (the one mapper)
 * --------------------------------------------------------------------------------------------- */

/* Stable short names for `Error.status`; the sentence itself comes from the core. */
static const char *status_token(sat_status status) {
  switch (status) {
    case SAT_OK: return "ok";
    case SAT_ERROR_ARGUMENT: return "argument";
    case SAT_ERROR_OUT_OF_MEMORY: return "out-of-memory";
    case SAT_ERROR_GEOMETRY: return "geometry";
    case SAT_ERROR_SOLVER: return "solver";
    case SAT_ERROR_NUMERIC: return "numeric";
    case SAT_ERROR_CANCELLED: return "cancelled";
  }
  return "unknown";
}

/* The Python side of a progress callback: the callable and what it raised, if anything. Embedded
 * in the Transfer object (whose address never changes) because the core keeps the pointer given
 * as options.progress_user for every later frame() and inbetween(). */
typedef struct progress_ctx {
  PyObject *callable;   /* NULL: no callback */
  PyObject *exc_type;   /* exception raised by the callable, fetched while the core runs */
  PyObject *exc_value;
  PyObject *exc_tb;
  int stop;             /* the callable asked to stop (False or an exception) */
} progress_ctx;

static void progress_reset(progress_ctx *ctx) {
  Py_CLEAR(ctx->exc_type);
  Py_CLEAR(ctx->exc_value);
  Py_CLEAR(ctx->exc_tb);
  ctx->stop = 0;
}

static void sat_error_init(sat_error *err) {
  err->status = SAT_OK;
  err->stage = NULL;
  err->index = -1;
  err->message[0] = '\0';
}

/* Sets a Python exception for a failed core call and returns NULL. An exception raised by the
 * progress callable (which is what made the core stop) takes precedence over the core's generic
 * "cancelled" error. Out of memory becomes MemoryError; everything else _sat.Error. Both carry the
 * core's stage, index and status. */
static PyObject *raise_status(module_state *st, sat_status status, const sat_error *err, progress_ctx *ctx) {
  if (ctx && ctx->exc_type) {
    PyErr_Restore(ctx->exc_type, ctx->exc_value, ctx->exc_tb);
    ctx->exc_type = ctx->exc_value = ctx->exc_tb = NULL;
    return NULL;
  }
  const char *message = (err && err->message[0]) ? err->message : sat_status_string(status);
  const char *stage = (err && err->stage) ? err->stage : "";
  long index = err ? err->index : -1;
  PyObject *type = status == SAT_ERROR_OUT_OF_MEMORY ? PyExc_MemoryError : st->error_type;
  PyObject *exc = PyObject_CallFunction(type, "s", message);
  if (!exc) return NULL;
  PyObject *v_status = PyUnicode_FromString(status_token(status));
  PyObject *v_stage = PyUnicode_FromString(stage);
  PyObject *v_index = PyLong_FromLong(index);
  PyObject *v_message = PyUnicode_FromString(message);
  if (!v_status || !v_stage || !v_index || !v_message || PyObject_SetAttrString(exc, "status", v_status) < 0 ||
      PyObject_SetAttrString(exc, "stage", v_stage) < 0 || PyObject_SetAttrString(exc, "index", v_index) < 0 ||
      PyObject_SetAttrString(exc, "message", v_message) < 0) {
    Py_XDECREF(v_status);
    Py_XDECREF(v_stage);
    Py_XDECREF(v_index);
    Py_XDECREF(v_message);
    Py_DECREF(exc);
    return NULL;
  }
  Py_DECREF(v_status);
  Py_DECREF(v_stage);
  Py_DECREF(v_index);
  Py_DECREF(v_message);
  PyErr_SetObject(type, exc);
  Py_DECREF(exc);
  return NULL;
}

/* Runs with the GIL released, from the thread that called into the core. */
static int progress_trampoline(void *user, const char *stage, double fraction) {
  progress_ctx *ctx = (progress_ctx *)user;
  if (!ctx || !ctx->callable) return 0;
  if (ctx->stop) return 1;
  PyGILState_STATE gil = PyGILState_Ensure();
  PyObject *result = PyObject_CallFunction(ctx->callable, "sd", stage ? stage : "", fraction);
  if (!result) {
    PyErr_Fetch(&ctx->exc_type, &ctx->exc_value, &ctx->exc_tb);
    ctx->stop = 1;
  } else {
    if (result == Py_False) ctx->stop = 1; /* only an explicit False stops; None continues */
    Py_DECREF(result);
  }
  int stop = ctx->stop;
  PyGILState_Release(gil);
  return stop;
}

/* ------------------------------------------------------------------------------------------------
 * Argument helpers: every error names the argument (`what`) and the numbers involved
 * --------------------------------------------------------------------------------------------- */

/* snprintf for argument names: a name cut short at the buffer's end is still a usable name. */
static void name_format(char *dst, size_t size, const char *fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(dst, size, fmt, ap);
  va_end(ap);
}

/* The type's __name__: PyType_GetName is not in the 3.10 limited API. */
static PyObject *type_name_of(PyObject *obj) {
  return PyObject_GetAttrString((PyObject *)Py_TYPE(obj), "__name__");
}

static void raise_type(const char *what, const char *expected, PyObject *got) {
  PyObject *name = type_name_of(got);
  if (name) {
    PyErr_Format(PyExc_TypeError, "%s: expected %s, got %U", what, expected, name);
    Py_DECREF(name);
  }
}

typedef enum buffer_kind { KIND_DOUBLE, KIND_INT32, KIND_BYTE, KIND_FLOAT } buffer_kind;

static int host_is_little_endian(void) {
  const uint16_t one = 1;
  return *(const uint8_t *)&one == 1;
}

/* Accepts the struct-module codes that denote a native float64, int32 or byte: an optional '@'
 * or '=' (or the host's own byte-order character) followed by one code character. */
static int format_matches(const char *format, Py_ssize_t itemsize, buffer_kind kind) {
  if (!format) return kind == KIND_BYTE && itemsize == 1; /* NULL format means 'B' */
  if (*format == '@' || *format == '=' || (*format == '<' && host_is_little_endian()) ||
      ((*format == '>' || *format == '!') && !host_is_little_endian()))
    format++;
  if (format[0] == '\0' || format[1] != '\0') return 0;
  switch (kind) {
    case KIND_DOUBLE: return format[0] == 'd' && itemsize == 8;
    case KIND_INT32: return (format[0] == 'i' || format[0] == 'l') && itemsize == 4;
    case KIND_BYTE: return (format[0] == 'B' || format[0] == 'b' || format[0] == 'c') && itemsize == 1;
    case KIND_FLOAT: return format[0] == 'f' && itemsize == 4;
  }
  return 0;
}

static Py_ssize_t kind_itemsize(buffer_kind kind) {
  return kind == KIND_DOUBLE ? 8 : kind == KIND_BYTE ? 1 : 4;
}

static const char *kind_description(buffer_kind kind) {
  switch (kind) {
    case KIND_DOUBLE: return "an array('d') or a memoryview of format 'd' (float64)";
    case KIND_INT32: return "an array('i') or a memoryview of format 'i' (int32)";
    case KIND_BYTE: return "bytes, bytearray, array('B') or a memoryview of bytes";
    case KIND_FLOAT: return "an array('f') or a memoryview of format 'f' (float32)";
  }
  return "an array";
}

static const char *writable_description(buffer_kind kind) {
  switch (kind) {
    case KIND_DOUBLE: return "a writable array('d') (float64)";
    case KIND_FLOAT: return "a writable array('f') (float32)";
    default: return "a writable array";
  }
}

/* Arrays cross the boundary WITHOUT the buffer protocol, which the 3.10 limited API lacks
 * (PyObject_GetBuffer joined it in 3.11); see docs/packaging.md, "One binary for Python 3.10+".
 *  - An input is read as a bytes object: a bytes argument as it is (immutable, so safe to read
 *    with the GIL released), anything else through its own tobytes() — one copy, after its
 *    typecode (array.array) or format (memoryview) and itemsize were checked. The copy is what
 *    the buffer protocol's export lock gave for free: nothing a progress callback does to the
 *    caller's array while the GIL is released can move or free what the core reads.
 *  - An output must be an array.array: the core writes into a private block, and
 *    buffer_set_commit copies it into the array with the GIL held, at the address its
 *    buffer_info() reports right then (documented as valid while the array's length does not
 *    change — and nothing runs between that call and the copy). */
typedef struct held_array {
  PyObject *bytes;    /* input: the bytes object read (a new or borrowed-and-increfed reference) */
  PyObject *target;   /* output: the array written at commit (new reference), else NULL */
  void *block;        /* output: the private block the core writes */
  Py_ssize_t items;   /* output: item count checked at acquisition */
  Py_ssize_t itemsize;
} held_array;

/* The arrays one call holds: a fixed capacity computed up front. */
typedef struct buffer_set {
  held_array *views;
  Py_ssize_t count;
  Py_ssize_t capacity;
} buffer_set;

static int buffer_set_init(buffer_set *set, Py_ssize_t capacity) {
  set->count = 0;
  set->capacity = capacity;
  set->views = (held_array *)PyMem_Calloc((size_t)(capacity > 0 ? capacity : 1), sizeof(held_array));
  if (!set->views) {
    PyErr_NoMemory();
    return -1;
  }
  return 0;
}

static void buffer_set_release(buffer_set *set) {
  for (Py_ssize_t i = 0; i < set->count; i++) {
    Py_XDECREF(set->views[i].bytes);
    Py_XDECREF(set->views[i].target);
    PyMem_Free(set->views[i].block);
  }
  PyMem_Free(set->views);
  set->views = NULL;
  set->count = set->capacity = 0;
}

/* The element code of an array.array (typecode) or a memoryview (format), and its item size.
 * Returns 1 if found, 0 if `obj` has neither attribute (no error set), -1 on error. */
static int element_code(PyObject *obj, char *code, size_t code_size, Py_ssize_t *r_itemsize) {
  PyObject *c = PyObject_HasAttrString(obj, "typecode") ? PyObject_GetAttrString(obj, "typecode")
                : PyObject_HasAttrString(obj, "format") ? PyObject_GetAttrString(obj, "format")
                                                         : NULL;
  if (!c) return PyErr_Occurred() ? -1 : 0;
  PyObject *size = PyObject_GetAttrString(obj, "itemsize");
  const char *text = PyUnicode_Check(c) ? PyUnicode_AsUTF8AndSize(c, NULL) : NULL;
  int rc = 0;
  if (text && size && PyLong_Check(size)) {
    name_format(code, code_size, "%s", text);
    *r_itemsize = PyLong_AsSsize_t(size);
    rc = (*r_itemsize == -1 && PyErr_Occurred()) ? -1 : 1;
  }
  PyErr_Clear();
  Py_DECREF(c);
  Py_XDECREF(size);
  return rc < 0 ? 0 : rc;
}

static int check_count(const char *what, Py_ssize_t items, Py_ssize_t multiple, Py_ssize_t exact) {
  if (multiple > 0 && items % multiple != 0) {
    PyErr_Format(PyExc_ValueError, "%s: %zd values is not a multiple of %zd", what, items, multiple);
    return -1;
  }
  if (exact >= 0 && items != exact) {
    PyErr_Format(PyExc_ValueError, "%s: expected %zd values, got %zd", what, exact, items);
    return -1;
  }
  return 0;
}

/* (address, item count) of an array.array, from its buffer_info(). */
static int array_address(PyObject *obj, void **r_address, Py_ssize_t *r_items) {
  PyObject *info = PyObject_CallMethod(obj, "buffer_info", NULL);
  if (!info) return -1;
  int rc = -1;
  if (PyTuple_Check(info) && PyTuple_Size(info) == 2) {
    *r_address = PyLong_AsVoidPtr(PyTuple_GetItem(info, 0));
    *r_items = PyLong_AsSsize_t(PyTuple_GetItem(info, 1));
    rc = PyErr_Occurred() ? -1 : 0;
  } else {
    PyErr_SetString(PyExc_TypeError, "buffer_info() did not return (address, length)");
  }
  Py_DECREF(info);
  return rc;
}

/* Acquires `obj` as an array of `kind`; *r_data / *r_items receive its data and item count. With
 * `multiple` > 0 the item count must be a multiple of it; with `exact` >= 0 it must equal it.
 * For `writable`, *r_data is a private block that buffer_set_commit copies into `obj`. */
static int buffer_get(buffer_set *set, PyObject *obj, buffer_kind kind, int writable, const char *what,
                      Py_ssize_t multiple, Py_ssize_t exact, void **r_data, Py_ssize_t *r_items) {
  if (set->count >= set->capacity) {
    PyErr_Format(PyExc_SystemError, "%s: internal buffer capacity %zd exceeded", what, set->capacity);
    return -1;
  }
  held_array *held = &set->views[set->count];
  const Py_ssize_t itemsize = kind_itemsize(kind);
  char code[16] = "";
  Py_ssize_t got_itemsize = 0;
  int typed = 0;
  if (!PyBytes_Check(obj) && !PyByteArray_Check(obj)) {
    typed = element_code(obj, code, sizeof code, &got_itemsize);
    if (typed < 0) return -1;
    if (typed == 0 || (writable && !PyObject_HasAttrString(obj, "buffer_info"))) {
      raise_type(what, writable ? writable_description(kind) : kind_description(kind), obj);
      return -1;
    }
    if (!format_matches(code, got_itemsize, kind)) {
      PyErr_Format(PyExc_TypeError, "%s: expected %s, got format '%s' with %zd-byte items", what,
                   writable ? writable_description(kind) : kind_description(kind), code, got_itemsize);
      return -1;
    }
  } else if (writable || kind != KIND_BYTE) {
    raise_type(what, writable ? writable_description(kind) : kind_description(kind), obj);
    return -1;
  }
  if (writable) {
    void *address;
    Py_ssize_t items;
    if (array_address(obj, &address, &items) < 0 || check_count(what, items, multiple, exact) < 0) return -1;
    held->block = PyMem_Calloc((size_t)(items > 0 ? items : 1), (size_t)itemsize);
    if (!held->block) {
      PyErr_NoMemory();
      return -1;
    }
    Py_INCREF(obj);
    held->target = obj;
    held->items = items;
    held->itemsize = itemsize;
    set->count++;
    *r_data = held->block;
    *r_items = items;
    return 0;
  }
  PyObject *bytes;
  if (PyBytes_Check(obj)) {
    Py_INCREF(obj);
    bytes = obj;
  } else if (PyByteArray_Check(obj)) {
    bytes = PyBytes_FromStringAndSize(PyByteArray_AsString(obj), PyByteArray_Size(obj));
  } else {
    bytes = PyObject_CallMethod(obj, "tobytes", NULL);
    if (bytes && !PyBytes_Check(bytes)) {
      Py_DECREF(bytes);
      raise_type(what, kind_description(kind), obj);
      return -1;
    }
  }
  if (!bytes) return -1;
  held->bytes = bytes;
  set->count++;
  const Py_ssize_t items = PyBytes_Size(bytes) / itemsize;
  if (check_count(what, items, multiple, exact) < 0) return -1;
  *r_data = PyBytes_AsString(bytes);
  *r_items = items;
  return 0;
}

/* Copies every output block into its array, with the GIL held. An array whose length changed
 * while the core ran (only a progress callback could do that) is refused, not overrun. */
static int buffer_set_commit(buffer_set *set, const char *what) {
  for (Py_ssize_t i = 0; i < set->count; i++) {
    held_array *held = &set->views[i];
    if (!held->target) continue;
    void *address;
    Py_ssize_t items;
    if (array_address(held->target, &address, &items) < 0) return -1;
    if (items != held->items) {
      PyErr_Format(PyExc_ValueError, "%s: the output array changed length during the call (%zd -> %zd values)",
                   what, held->items, items);
      return -1;
    }
    if (items > 0) memcpy(address, held->block, (size_t)(items * held->itemsize));
  }
  return 0;
}

static int get_double(PyObject *obj, const char *what, double *r) {
  if (!PyFloat_Check(obj) && !PyLong_Check(obj)) {
    raise_type(what, "a number", obj);
    return -1;
  }
  double v = PyFloat_AsDouble(obj);
  if (v == -1.0 && PyErr_Occurred()) return -1;
  if (!isfinite(v)) {
    PyErr_Format(PyExc_ValueError, "%s: expected a finite number, got %R", what, obj);
    return -1;
  }
  *r = v;
  return 0;
}

static int get_long(PyObject *obj, const char *what, long lo, long hi, long *r) {
  if (!PyLong_Check(obj)) {
    raise_type(what, "an integer", obj);
    return -1;
  }
  long v = PyLong_AsLong(obj);
  if (v == -1 && PyErr_Occurred()) return -1;
  if (v < lo || v > hi) {
    PyErr_Format(PyExc_ValueError, "%s: expected an integer in [%ld, %ld], got %ld", what, lo, hi, v);
    return -1;
  }
  *r = v;
  return 0;
}

/* A list or tuple of exactly `count` numbers. */
static int get_doubles(PyObject *obj, const char *what, Py_ssize_t count, double *r) {
  if (!PyList_Check(obj) && !PyTuple_Check(obj)) {
    raise_type(what, "a list or tuple of numbers", obj);
    return -1;
  }
  Py_ssize_t n = PySequence_Size(obj);
  if (n < 0) return -1;
  if (n != count) {
    PyErr_Format(PyExc_ValueError, "%s: expected %zd numbers, got %zd", what, count, n);
    return -1;
  }
  for (Py_ssize_t i = 0; i < n; i++) {
    PyObject *item = PySequence_GetItem(obj, i);
    if (!item) return -1;
    char item_what[160];
    name_format(item_what, sizeof item_what, "%s[%zd]", what, i);
    int rc = get_double(item, item_what, &r[i]);
    Py_DECREF(item);
    if (rc < 0) return -1;
  }
  return 0;
}

static int require_dict(PyObject *obj, const char *what) {
  if (!PyDict_Check(obj)) {
    raise_type(what, "a dict", obj);
    return -1;
  }
  return 0;
}

static int require_sequence(PyObject *obj, const char *what, Py_ssize_t *r_count) {
  if (!PyList_Check(obj) && !PyTuple_Check(obj)) {
    raise_type(what, "a list or tuple", obj);
    return -1;
  }
  *r_count = PySequence_Size(obj);
  return *r_count < 0 ? -1 : 0;
}

/* Fails on any key of `dict` not in the NULL-terminated `allowed`, naming it. */
static int check_keys(PyObject *dict, const char *what, const char *const *allowed) {
  Py_ssize_t pos = 0;
  PyObject *key, *value;
  while (PyDict_Next(dict, &pos, &key, &value)) {
    int known = 0;
    if (PyUnicode_Check(key)) {
      for (const char *const *a = allowed; *a && !known; a++) known = PyUnicode_CompareWithASCIIString(key, *a) == 0;
    }
    if (!known) {
      if (PyUnicode_Check(key))
        PyErr_Format(PyExc_ValueError, "%s.%U: unknown key", what, key);
      else
        PyErr_Format(PyExc_ValueError, "%s: unknown key %R (keys are strings)", what, key);
      return -1;
    }
  }
  return 0;
}

typedef struct enum_entry {
  const char *name;
  int value;
} enum_entry;

static int get_enum(PyObject *obj, const char *what, const enum_entry *table, int *r) {
  if (PyUnicode_Check(obj)) {
    for (const enum_entry *e = table; e->name; e++) {
      if (PyUnicode_CompareWithASCIIString(obj, e->name) == 0) {
        *r = e->value;
        return 0;
      }
    }
  }
  char choices[256];
  size_t used = 0;
  choices[0] = '\0';
  for (const enum_entry *e = table; e->name && used + 8 < sizeof choices; e++) {
    int n = snprintf(choices + used, sizeof choices - used, "%s'%s'", e == table ? "" : ", ", e->name);
    if (n < 0) break;
    used += (size_t)n;
    if (used >= sizeof choices) used = sizeof choices - 1;
  }
  PyErr_Format(PyExc_ValueError, "%s: expected one of %s, got %R", what, choices, obj);
  return -1;
}

static const enum_entry MODE_NAMES[] = {
    {"as-is", SAT_SKETCH_AS_IS}, {"surface", SAT_SKETCH_SURFACE}, {"inside", SAT_SKETCH_INSIDE}, {NULL, 0}};
/* ------------------------------------------------------------------------------------------------
 * Scratch blocks for one call (PyMem, allocated and freed with the GIL held)
 * --------------------------------------------------------------------------------------------- */

typedef struct scratch {
  void **blocks;
  Py_ssize_t count;
  Py_ssize_t capacity;
} scratch;

static void *scratch_calloc(scratch *s, size_t count, size_t size) {
  if (s->count == s->capacity) {
    Py_ssize_t cap = s->capacity ? 2 * s->capacity : 16;
    void **grown = (void **)PyMem_Realloc(s->blocks, (size_t)cap * sizeof(void *));
    if (!grown) {
      PyErr_NoMemory();
      return NULL;
    }
    s->blocks = grown;
    s->capacity = cap;
  }
  void *p = PyMem_Calloc(count ? count : 1, size ? size : 1);
  if (!p) {
    PyErr_NoMemory();
    return NULL;
  }
  s->blocks[s->count++] = p;
  return p;
}

static void scratch_free(scratch *s) {
  for (Py_ssize_t i = 0; i < s->count; i++) PyMem_Free(s->blocks[i]);
  PyMem_Free(s->blocks);
  s->blocks = NULL;
  s->count = s->capacity = 0;
}

/* ------------------------------------------------------------------------------------------------
 * Dict -> C struct conversions (engine.py has normalized the values; these checks are the last line)
 * --------------------------------------------------------------------------------------------- */

static const char *const SMOOTHING_KEYS[] = {"smooth", "rigid", "length", "data", NULL};

/* Missing components stay at their current value (negative = "global" / "built-in default"). */
static int parse_smoothing(PyObject *obj, const char *what, sat_smoothing *r) {
  if (require_dict(obj, what) < 0 || check_keys(obj, what, SMOOTHING_KEYS) < 0) return -1;
  double *fields[4] = {&r->smooth, &r->rigid, &r->length, &r->data};
  for (int i = 0; i < 4; i++) {
    PyObject *v = PyDict_GetItemString(obj, SMOOTHING_KEYS[i]);
    if (!v || v == Py_None) continue;
    char item_what[160];
    name_format(item_what, sizeof item_what, "%s.%s", what, SMOOTHING_KEYS[i]);
    if (get_double(v, item_what, fields[i]) < 0) return -1;
  }
  return 0;
}

static const char *const SKETCH_KEYS[] = {"points", "mode", "view", "origins", NULL};

static int parse_sketch(PyObject *obj, const char *what, buffer_set *buffers, sat_sketch *r) {
  char item_what[160];
  if (require_dict(obj, what) < 0 || check_keys(obj, what, SKETCH_KEYS) < 0) return -1;
  PyObject *points = PyDict_GetItemString(obj, "points");
  if (!points) {
    PyErr_Format(PyExc_ValueError, "%s: missing key 'points'", what);
    return -1;
  }
  void *data;
  Py_ssize_t items;
  name_format(item_what, sizeof item_what, "%s.points", what);
  if (buffer_get(buffers, points, KIND_DOUBLE, 0, item_what, 3, -1, &data, &items) < 0) return -1;
  r->points = (const double *)data;
  r->point_count = (size_t)(items / 3);
  r->mode = SAT_SKETCH_AS_IS;
  PyObject *v = PyDict_GetItemString(obj, "mode");
  if (v && v != Py_None) {
    int e;
    name_format(item_what, sizeof item_what, "%s.mode", what);
    if (get_enum(v, item_what, MODE_NAMES, &e) < 0) return -1;
    r->mode = (sat_sketch_mode)e;
  }
  r->view[0] = r->view[1] = r->view[2] = 0.0;
  v = PyDict_GetItemString(obj, "view");
  if (v && v != Py_None) {
    name_format(item_what, sizeof item_what, "%s.view", what);
    if (get_doubles(v, item_what, 3, r->view) < 0) return -1;
  }
  r->origins = NULL;
  v = PyDict_GetItemString(obj, "origins");
  if (v && v != Py_None) {
    name_format(item_what, sizeof item_what, "%s.origins", what);
    if (buffer_get(buffers, v, KIND_DOUBLE, 0, item_what, 3, (Py_ssize_t)(3 * r->point_count), &data, &items) < 0)
      return -1;
    r->origins = (const double *)data;
  }
  return 0;
}

static const char *const PLANE_KEYS[] = {"point", "normal", NULL};

static int parse_planes(PyObject *obj, const char *what, scratch *s, const sat_plane **r_planes, size_t *r_count) {
  Py_ssize_t n;
  *r_planes = NULL;
  *r_count = 0;
  if (obj == Py_None) return 0;
  if (require_sequence(obj, what, &n) < 0) return -1;
  if (n == 0) return 0;
  sat_plane *planes = (sat_plane *)scratch_calloc(s, (size_t)n, sizeof(sat_plane));
  if (!planes) return -1;
  for (Py_ssize_t i = 0; i < n; i++) {
    char item_what[160], field_what[176];
    name_format(item_what, sizeof item_what, "%s[%zd]", what, i);
    PyObject *plane = PySequence_GetItem(obj, i);
    if (!plane) return -1;
    int rc = -1;
    if (require_dict(plane, item_what) < 0 || check_keys(plane, item_what, PLANE_KEYS) < 0) goto done;
    PyObject *point = PyDict_GetItemString(plane, "point"), *normal = PyDict_GetItemString(plane, "normal");
    if (!point || !normal) {
      PyErr_Format(PyExc_ValueError, "%s: missing key '%s'", item_what, point ? "normal" : "point");
      goto done;
    }
    name_format(field_what, sizeof field_what, "%s.point", item_what);
    if (get_doubles(point, field_what, 3, planes[i].point) < 0) goto done;
    name_format(field_what, sizeof field_what, "%s.normal", item_what);
    if (get_doubles(normal, field_what, 3, planes[i].normal) < 0) goto done;
    rc = 0;
  done:
    Py_DECREF(plane);
    if (rc < 0) return -1;
  }
  *r_planes = planes;
  *r_count = (size_t)n;
  return 0;
}

static const char *const KEY_KEYS[] = {"at", "weight", "scale", NULL};

static int parse_keys(PyObject *obj, const char *what, scratch *s, const sat_key **r_keys, size_t *r_count) {
  Py_ssize_t n;
  *r_keys = NULL;
  *r_count = 0;
  if (obj == Py_None) return 0;
  if (require_sequence(obj, what, &n) < 0) return -1;
  if (n == 0) return 0;
  sat_key *keys = (sat_key *)scratch_calloc(s, (size_t)n, sizeof(sat_key));
  if (!keys) return -1;
  for (Py_ssize_t i = 0; i < n; i++) {
    char item_what[160], field_what[176];
    name_format(item_what, sizeof item_what, "%s[%zd]", what, i);
    PyObject *key = PySequence_GetItem(obj, i);
    if (!key) return -1;
    int rc = -1;
    keys[i].weight = 1.0;
    keys[i].scale = 1.0;
    if (require_dict(key, item_what) < 0 || check_keys(key, item_what, KEY_KEYS) < 0) goto done;
    double *fields[3] = {&keys[i].at, &keys[i].weight, &keys[i].scale};
    for (int f = 0; f < 3; f++) {
      PyObject *v = PyDict_GetItemString(key, KEY_KEYS[f]);
      if (!v || v == Py_None) {
        if (f == 0) {
          PyErr_Format(PyExc_ValueError, "%s: missing key 'at'", item_what);
          goto done;
        }
        continue;
      }
      name_format(field_what, sizeof field_what, "%s.%s", item_what, KEY_KEYS[f]);
      if (get_double(v, field_what, fields[f]) < 0) goto done;
    }
    rc = 0;
  done:
    Py_DECREF(key);
    if (rc < 0) return -1;
  }
  *r_keys = keys;
  *r_count = (size_t)n;
  return 0;
}

static const char *const PAIR_KEYS[] = {"source", "source_sketch", "target_sketch", "source_radius",
                                        "target_radius", "source_planes", "target_planes", "weight", "scale",
                                        "rotation", "keys", "smoothing", "blend", NULL};

/* Missing optional keys keep the values of sat_pair_defaults; None means "automatic" for the radii
 * and the scale. */
static int parse_pair(PyObject *obj, Py_ssize_t k, size_t source_count, buffer_set *buffers, scratch *s,
                      sat_pair *r) {
  char what[64], field_what[160];
  name_format(what, sizeof what, "pairs[%zd]", k);
  sat_pair_defaults(r);
  if (require_dict(obj, what) < 0 || check_keys(obj, what, PAIR_KEYS) < 0) return -1;
  PyObject *v;
#define FIELD(name) (name_format(field_what, sizeof field_what, "%s.%s", what, name), \
                     (v = PyDict_GetItemString(obj, name)) != NULL && v != Py_None)
  if (FIELD("source")) {
    long src;
    if (get_long(v, field_what, 0, (long)source_count - 1, &src) < 0) return -1;
    r->source = (size_t)src;
  }
  if (!FIELD("source_sketch")) {
    PyErr_Format(PyExc_ValueError, "%s: missing key 'source_sketch'", what);
    return -1;
  }
  if (parse_sketch(v, field_what, buffers, &r->source_sketch) < 0) return -1;
  if (!FIELD("target_sketch")) {
    PyErr_Format(PyExc_ValueError, "%s: missing key 'target_sketch'", what);
    return -1;
  }
  if (parse_sketch(v, field_what, buffers, &r->target_sketch) < 0) return -1;
  if (FIELD("source_radius") && get_double(v, field_what, &r->source_radius) < 0) return -1;
  if (FIELD("target_radius") && get_double(v, field_what, &r->target_radius) < 0) return -1;
  if (FIELD("source_planes") && parse_planes(v, field_what, s, &r->source_planes, &r->source_plane_count) < 0)
    return -1;
  if (FIELD("target_planes") && parse_planes(v, field_what, s, &r->target_planes, &r->target_plane_count) < 0)
    return -1;
  if (FIELD("weight") && get_double(v, field_what, &r->weight) < 0) return -1;
  if (FIELD("scale") && get_double(v, field_what, &r->scale) < 0) return -1;
  if (FIELD("rotation") && get_doubles(v, field_what, 9, r->rotation) < 0) return -1;
  if (FIELD("keys") && parse_keys(v, field_what, s, &r->keys, &r->key_count) < 0) return -1;
  if (FIELD("smoothing") && parse_smoothing(v, field_what, &r->smoothing) < 0) return -1;
  if (FIELD("blend") && get_double(v, field_what, &r->blend) < 0) return -1;
#undef FIELD
  return 0;
}

/* ------------------------------------------------------------------------------------------------
 * The Transfer type
 * --------------------------------------------------------------------------------------------- */

typedef struct TransferObject {
  PyObject_HEAD
  sat_transfer *handle;       /* NULL after close() */
  progress_ctx progress;      /* its address is the core's progress_user */
  int busy;                   /* a call into the core is running (GIL released) */
  size_t target_vertex_count;
  size_t source_count;
  size_t *source_vertex_counts; /* PyMem, source_count entries */
  size_t pair_count;
  size_t *pair_sources;         /* PyMem, pair_count entries: the source of each pair */
} TransferObject;

static int transfer_traverse(PyObject *self_obj, visitproc visit, void *arg) {
  TransferObject *self = (TransferObject *)self_obj;
  Py_VISIT(Py_TYPE(self_obj));
  Py_VISIT(self->progress.callable);
  Py_VISIT(self->progress.exc_type);
  Py_VISIT(self->progress.exc_value);
  Py_VISIT(self->progress.exc_tb);
  return 0;
}

static int transfer_clear(PyObject *self_obj) {
  TransferObject *self = (TransferObject *)self_obj;
  /* A running core call may still invoke the trampoline; it reads `callable` only after taking
   * the GIL, so clearing under the GIL is safe, but keep it while busy to honour the callback. */
  if (!self->busy) Py_CLEAR(self->progress.callable);
  progress_reset(&self->progress);
  return 0;
}

static void transfer_dealloc(PyObject *self_obj) {
  TransferObject *self = (TransferObject *)self_obj;
  PyTypeObject *tp = Py_TYPE(self_obj);
  PyObject_GC_UnTrack(self_obj);
  transfer_clear(self_obj);
  Py_CLEAR(self->progress.callable);
  sat_transfer_free(self->handle);
  self->handle = NULL;
  PyMem_Free(self->source_vertex_counts);
  PyMem_Free(self->pair_sources);
  freefunc tp_free = (freefunc)PyType_GetSlot(tp, Py_tp_free);
  tp_free(self_obj);
  Py_DECREF(tp);
}

/* Guards every method: the handle exists and no other call is using it. */
static int transfer_enter(TransferObject *self) {
  if (!self->handle) {
    PyErr_SetString(PyExc_ValueError, "this Transfer has been closed");
    return -1;
  }
  if (self->busy) {
    PyErr_SetString(PyExc_RuntimeError,
                    "this Transfer is already running (from another thread or from its own progress callback)");
    return -1;
  }
  return 0;
}

/* What Transfer() hands to sat_transfer_create: views of the caller's buffers (held in `buffers`
 * until the call returns) and the scratch blocks of the parsed pairs. */
typedef struct transfer_inputs {
  buffer_set buffers;
  scratch s;
  sat_mesh target;
  sat_source *sources;
  size_t source_count;
  sat_pair *pairs;
  size_t pair_count;
  sat_options options;
} transfer_inputs;

static void transfer_inputs_release(transfer_inputs *in) {
  buffer_set_release(&in->buffers);
  scratch_free(&in->s);
}

static int parse_target(transfer_inputs *in, PyObject *positions, PyObject *triangles) {
  void *data;
  Py_ssize_t items;
  if (buffer_get(&in->buffers, positions, KIND_DOUBLE, 0, "target_positions", 3, -1, &data, &items) < 0) return -1;
  in->target.positions = (const double *)data;
  in->target.vertex_count = (size_t)(items / 3);
  if (triangles != Py_None) {
    if (buffer_get(&in->buffers, triangles, KIND_INT32, 0, "target_triangles", 3, -1, &data, &items) < 0) return -1;
    in->target.triangles = (const int32_t *)data;
    in->target.triangle_count = (size_t)(items / 3);
    if (in->target.triangle_count == 0) in->target.triangles = NULL;
  }
  return 0;
}

/* sources[i] = (positions, triangles) into r (rest positions and triangles borrowed from buffers). */
static int parse_source(transfer_inputs *in, PyObject *item, Py_ssize_t i, sat_source *r) {
  char what[64], field[80];
  name_format(what, sizeof what, "sources[%zd]", i);
  if (!((PyTuple_Check(item) || PyList_Check(item)) && PySequence_Size(item) == 2)) {
    PyErr_Format(PyExc_TypeError, "%s: expected a (positions, triangles) pair of buffers", what);
    return -1;
  }
  PyObject *pos = PySequence_GetItem(item, 0), *tri = PySequence_GetItem(item, 1);
  void *data;
  Py_ssize_t items;
  int rc = -1;
  if (pos && tri) {
    name_format(field, sizeof field, "%s.positions", what);
    rc = buffer_get(&in->buffers, pos, KIND_DOUBLE, 0, field, 3, -1, &data, &items);
    if (rc == 0) {
      r->rest_positions = (const double *)data;
      r->vertex_count = (size_t)(items / 3);
      name_format(field, sizeof field, "%s.triangles", what);
      rc = buffer_get(&in->buffers, tri, KIND_INT32, 0, field, 3, -1, &data, &items);
      if (rc == 0) {
        r->triangles = (const int32_t *)data;
        r->triangle_count = (size_t)(items / 3);
      }
    }
  }
  Py_XDECREF(pos);
  Py_XDECREF(tri);
  return rc;
}

static int parse_sources(TransferObject *self, transfer_inputs *in, PyObject *sources) {
  const Py_ssize_t count = (Py_ssize_t)in->source_count;
  in->sources = (sat_source *)scratch_calloc(&in->s, (size_t)count, sizeof(sat_source));
  self->source_vertex_counts = (size_t *)PyMem_Calloc((size_t)count, sizeof(size_t));
  if (!in->sources || !self->source_vertex_counts) {
    if (!PyErr_Occurred()) PyErr_NoMemory();
    return -1;
  }
  for (Py_ssize_t i = 0; i < count; i++) {
    PyObject *item = PySequence_GetItem(sources, i);
    if (!item) return -1;
    int rc = parse_source(in, item, i, &in->sources[i]);
    Py_DECREF(item);
    if (rc < 0) return -1;
    self->source_vertex_counts[i] = in->sources[i].vertex_count;
  }
  self->source_count = in->source_count;
  return 0;
}

static int parse_pairs(TransferObject *self, transfer_inputs *in, PyObject *pairs) {
  const Py_ssize_t count = (Py_ssize_t)in->pair_count;
  in->pairs = (sat_pair *)scratch_calloc(&in->s, (size_t)count, sizeof(sat_pair));
  self->pair_sources = (size_t *)PyMem_Calloc((size_t)count, sizeof(size_t));
  if (!in->pairs || !self->pair_sources) {
    if (!PyErr_Occurred()) PyErr_NoMemory();
    return -1;
  }
  for (Py_ssize_t k = 0; k < count; k++) {
    PyObject *item = PySequence_GetItem(pairs, k);
    if (!item) return -1;
    int rc = parse_pair(item, k, in->source_count, &in->buffers, &in->s, &in->pairs[k]);
    Py_DECREF(item);
    if (rc < 0) return -1;
    self->pair_sources[k] = in->pairs[k].source;
  }
  self->pair_count = in->pair_count;
  return 0;
}

/* The bind itself, with the GIL released; on success self owns the handle. With `previous` (a
 * Transfer, checked by the caller) it is a rebind: previous is busy during it, and on success its
 * handle was consumed by the core (sat_transfer_rebind) and it is closed. */
static int transfer_bind(TransferObject *self, module_state *st, transfer_inputs *in, TransferObject *previous) {
  /* Always install the trampoline: it returns at once while no callable is set (set_progress may
   * install one later), and the core keeps this pointer for the handle's lifetime. */
  in->options.progress = progress_trampoline;
  in->options.progress_user = &self->progress;
  sat_error err;
  sat_error_init(&err);
  sat_status status;
  sat_transfer *handle = NULL;
  self->busy = 1;
  sat_transfer *old = previous ? previous->handle : NULL;
  if (previous) previous->busy = 1;
  Py_BEGIN_ALLOW_THREADS
  if (old)
    status = sat_transfer_rebind(old, &in->target, in->sources, in->source_count, in->pairs, in->pair_count,
                                 &in->options, &handle, &err);
  else
    status = sat_transfer_create(&in->target, in->sources, in->source_count, in->pairs, in->pair_count,
                                 &in->options, &handle, &err);
  Py_END_ALLOW_THREADS
  self->busy = 0;
  if (previous) {
    previous->busy = 0;
    if (status == SAT_OK) previous->handle = NULL; /* freed by the rebind: what it reused lives on in handle */
  }
  if (status != SAT_OK || self->progress.exc_type) {
    sat_transfer_free(handle);
    raise_status(st, status != SAT_OK ? status : SAT_ERROR_CANCELLED, &err, &self->progress);
    return -1;
  }
  self->handle = handle;
  self->target_vertex_count = in->target.vertex_count;
  return 0;
}

static PyObject *transfer_new(PyTypeObject *type, PyObject *args, PyObject *kwds) {
  static char *kwlist[] = {"target_positions", "target_triangles", "sources", "pairs", "options", "progress",
                           "previous", NULL};
  PyObject *target_positions, *target_triangles, *sources, *pairs, *options, *progress = Py_None;
  PyObject *previous_obj = Py_None;
  if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOOO|OO:Transfer", kwlist, &target_positions, &target_triangles,
                                   &sources, &pairs, &options, &progress, &previous_obj))
    return NULL;
  module_state *st = (module_state *)PyType_GetModuleState(type);
  if (!st) return NULL;
  TransferObject *previous = NULL;
  if (previous_obj != Py_None) {
    if (!PyObject_TypeCheck(previous_obj, type)) {
      raise_type("previous", "a Transfer or None", previous_obj);
      return NULL;
    }
    previous = (TransferObject *)previous_obj;
    if (transfer_enter(previous) < 0) return NULL;
  }
  if (progress != Py_None && !PyCallable_Check(progress)) {
    raise_type("progress", "a callable or None", progress);
    return NULL;
  }
  Py_ssize_t source_count, pair_count;
  if (require_sequence(sources, "sources", &source_count) < 0) return NULL;
  if (require_sequence(pairs, "pairs", &pair_count) < 0) return NULL;
  if (pair_count < 1) {
    PyErr_SetString(PyExc_ValueError, "pairs: at least one sketch pair is needed, got 0");
    return NULL;
  }
  if (source_count < 1) {
    PyErr_SetString(PyExc_ValueError, "sources: at least one source is needed, got 0");
    return NULL;
  }

  allocfunc tp_alloc = (allocfunc)PyType_GetSlot(type, Py_tp_alloc);
  TransferObject *self = (TransferObject *)tp_alloc(type, 0);
  if (!self) return NULL;
  transfer_inputs in;
  memset(&in, 0, sizeof in);
  in.source_count = (size_t)source_count;
  in.pair_count = (size_t)pair_count;
  PyObject *result = NULL;
  if (buffer_set_init(&in.buffers, 2 + 2 * source_count + 4 * pair_count) < 0) goto cleanup;
  if (parse_target(&in, target_positions, target_triangles) < 0) goto cleanup;
  if (parse_sources(self, &in, sources) < 0) goto cleanup;
  if (parse_pairs(self, &in, pairs) < 0) goto cleanup;
  if (sat_py_parse_options(options, &in.options) < 0) goto cleanup;
  if (progress != Py_None) {
    Py_INCREF(progress);
    self->progress.callable = progress;
  }
  Py_XINCREF((PyObject *)previous); /* alive while the GIL is released */
  int bound = transfer_bind(self, st, &in, previous);
  Py_XDECREF((PyObject *)previous);
  if (bound < 0) goto cleanup;
  result = (PyObject *)self;
  self = NULL;

cleanup:
  transfer_inputs_release(&in);
  Py_XDECREF((PyObject *)self);
  return result;
}

static PyObject *transfer_frame(PyObject *self_obj, PyObject *args) {
  TransferObject *self = (TransferObject *)self_obj;
  PyObject *sources, *out;
  if (!PyArg_ParseTuple(args, "OO:frame", &sources, &out)) return NULL;
  if (transfer_enter(self) < 0) return NULL;
  module_state *st = (module_state *)PyType_GetModuleState(Py_TYPE(self_obj));
  if (!st) return NULL;
  Py_ssize_t count;
  if (require_sequence(sources, "source_positions", &count) < 0) return NULL;
  if ((size_t)count != self->source_count) {
    PyErr_Format(PyExc_ValueError, "source_positions: expected %zu sources (one per bound source), got %zd",
                 self->source_count, count);
    return NULL;
  }
  buffer_set buffers;
  if (buffer_set_init(&buffers, count + 1) < 0) return NULL;
  PyObject *result = NULL;
  const double **ptrs = (const double **)PyMem_Calloc((size_t)count, sizeof(double *));
  if (!ptrs) {
    PyErr_NoMemory();
    goto cleanup;
  }
  void *data;
  Py_ssize_t items;
  for (Py_ssize_t i = 0; i < count; i++) {
    char what[64];
    name_format(what, sizeof what, "source_positions[%zd]", i);
    PyObject *item = PySequence_GetItem(sources, i);
    if (!item) goto cleanup;
    int rc = buffer_get(&buffers, item, KIND_DOUBLE, 0, what, 3, (Py_ssize_t)(3 * self->source_vertex_counts[i]),
                        &data, &items);
    Py_DECREF(item);
    if (rc < 0) goto cleanup;
    ptrs[i] = (const double *)data;
  }
  if (buffer_get(&buffers, out, KIND_DOUBLE, 1, "out", 3, (Py_ssize_t)(3 * self->target_vertex_count), &data,
                 &items) < 0)
    goto cleanup;
  double *r_positions = (double *)data;
  sat_error err;
  sat_error_init(&err);
  sat_status status;
  progress_reset(&self->progress);
  self->busy = 1;
  Py_BEGIN_ALLOW_THREADS
  status = sat_transfer_frame(self->handle, (const double *const *)ptrs, r_positions, &err);
  Py_END_ALLOW_THREADS
  self->busy = 0;
  if (status != SAT_OK || self->progress.exc_type) {
    raise_status(st, status != SAT_OK ? status : SAT_ERROR_CANCELLED, &err, &self->progress);
    goto cleanup;
  }
  if (buffer_set_commit(&buffers, "out") < 0) goto cleanup;
  result = Py_NewRef(Py_None);
cleanup:
  buffer_set_release(&buffers);
  PyMem_Free(ptrs);
  return result;
}

static PyObject *transfer_inbetween(PyObject *self_obj, PyObject *args) {
  TransferObject *self = (TransferObject *)self_obj;
  PyObject *key_a, *key_b, *out;
  double t;
  if (!PyArg_ParseTuple(args, "OOdO:inbetween", &key_a, &key_b, &t, &out)) return NULL;
  if (transfer_enter(self) < 0) return NULL;
  module_state *st = (module_state *)PyType_GetModuleState(Py_TYPE(self_obj));
  if (!st) return NULL;
  if (!(t >= 0.0 && t <= 1.0)) {
    PyErr_Format(PyExc_ValueError, "t: expected a number in [0, 1], got %R", PyTuple_GetItem(args, 2));
    return NULL;
  }
  buffer_set buffers;
  if (buffer_set_init(&buffers, 3) < 0) return NULL;
  PyObject *result = NULL;
  Py_ssize_t n3 = (Py_ssize_t)(3 * self->target_vertex_count), items;
  void *a, *b, *r;
  if (buffer_get(&buffers, key_a, KIND_DOUBLE, 0, "key_a", 3, n3, &a, &items) < 0 ||
      buffer_get(&buffers, key_b, KIND_DOUBLE, 0, "key_b", 3, n3, &b, &items) < 0 ||
      buffer_get(&buffers, out, KIND_DOUBLE, 1, "out", 3, n3, &r, &items) < 0)
    goto cleanup;
  sat_error err;
  sat_error_init(&err);
  sat_status status;
  progress_reset(&self->progress);
  self->busy = 1;
  Py_BEGIN_ALLOW_THREADS
  status = sat_transfer_inbetween(self->handle, (const double *)a, (const double *)b, t, (double *)r, &err);
  Py_END_ALLOW_THREADS
  self->busy = 0;
  if (status != SAT_OK || self->progress.exc_type) {
    raise_status(st, status != SAT_OK ? status : SAT_ERROR_CANCELLED, &err, &self->progress);
    goto cleanup;
  }
  if (buffer_set_commit(&buffers, "out") < 0) goto cleanup;
  result = Py_NewRef(Py_None);
cleanup:
  buffer_set_release(&buffers);
  return result;
}

/* Sets a dict item from a new reference, consuming it. */
static int dict_set_steal(PyObject *dict, const char *key, PyObject *value) {
  if (!value) return -1;
  int rc = PyDict_SetItemString(dict, key, value);
  Py_DECREF(value);
  return rc;
}

static int dict_set_size(PyObject *dict, const char *key, size_t value) {
  return dict_set_steal(dict, key, PyLong_FromSize_t(value));
}

static int dict_set_double(PyObject *dict, const char *key, double value) {
  return dict_set_steal(dict, key, PyFloat_FromDouble(value));
}

static PyObject *transfer_info(PyObject *self_obj, PyObject *unused) {
  (void)unused;
  TransferObject *self = (TransferObject *)self_obj;
  if (transfer_enter(self) < 0) return NULL;
  module_state *st = (module_state *)PyType_GetModuleState(Py_TYPE(self_obj));
  if (!st) return NULL;
  sat_transfer_info info;
  memset(&info, 0, sizeof info);
  sat_status status = sat_transfer_get_info(self->handle, &info);
  if (status != SAT_OK) return raise_status(st, status, NULL, NULL);
  PyObject *d = PyDict_New(), *seconds = PyDict_New();
  if (!d || !seconds) goto fail;
  if (dict_set_size(d, "target_vertex_count", info.target_vertex_count) < 0 ||
      dict_set_size(d, "pair_count", info.pair_count) < 0 ||
      dict_set_size(d, "covered_vertex_count", info.covered_vertex_count) < 0 ||
      dict_set_size(d, "weight_nonzeros", info.weight_nonzeros) < 0 ||
      dict_set_size(d, "weight_far_entries", info.weight_far_entries) < 0 ||
      dict_set_size(d, "fallback_rows", info.fallback_rows) < 0 ||
      dict_set_size(d, "rejected_rows", info.rejected_rows) < 0 ||
      dict_set_size(d, "matrix_nonzeros", info.matrix_nonzeros) < 0 ||
      dict_set_size(d, "invalid_tetrahedra", info.invalid_tetrahedra) < 0 ||
      dict_set_size(d, "frames_evaluated", info.frames_evaluated) < 0 ||
      dict_set_size(d, "component_count", info.component_count) < 0 ||
      dict_set_size(d, "followed_vertex_count", info.followed_vertex_count) < 0 ||
      dict_set_size(d, "rigid_component_count", info.rigid_component_count) < 0 ||
      dict_set_size(d, "rigid_vertex_count", info.rigid_vertex_count) < 0 ||
      dict_set_size(d, "gradient_incompatible", info.gradient_incompatible) < 0 ||
      dict_set_size(d, "gradient_uncovered", info.gradient_uncovered) < 0)
    goto fail;
  {
    PyObject *name = PyUnicode_FromString(info.transfer == SAT_TRANSFER_GRADIENT ? "gradient" : "mvc");
    if (!name || PyDict_SetItemString(d, "transfer", name) < 0) {
      Py_XDECREF(name);
      goto fail;
    }
    Py_DECREF(name);
  }
  if (info.rigid_component_count) {
    /* the components no region reaches, each with the one it follows */
    PyObject *list = PyList_New(0);
    if (!list) goto fail;
    for (size_t c = 0; c < info.component_count; c++) {
      sat_component_info ci;
      if (sat_transfer_get_component(self->handle, c, &ci) != SAT_OK || ci.follows < 0) continue;
      PyObject *item = Py_BuildValue("{s:n,s:n,s:n,s:n}", "component", (Py_ssize_t)c, "vertex_count",
                                     (Py_ssize_t)ci.vertex_count, "first_vertex", (Py_ssize_t)ci.first_vertex,
                                     "follows", (Py_ssize_t)ci.follows);
      if (!item || PyList_Append(list, item) < 0) {
        Py_XDECREF(item);
        Py_DECREF(list);
        goto fail;
      }
      Py_DECREF(item);
    }
    if (PyDict_SetItemString(d, "rigid_components", list) < 0) {
      Py_DECREF(list);
      goto fail;
    }
    Py_DECREF(list);
  }
  for (int i = 0; i < SAT_STAGE_COUNT; i++)
    if (dict_set_double(seconds, sat_stage_name((sat_stage)i), info.seconds[i]) < 0) goto fail;
  if (PyDict_SetItemString(d, "seconds", seconds) < 0) goto fail;
  Py_DECREF(seconds);
  return d;
fail:
  Py_XDECREF(d);
  Py_XDECREF(seconds);
  return NULL;
}

static int parse_pair_index(TransferObject *self, PyObject *obj, size_t *r) {
  long k;
  if (get_long(obj, "pair", 0, (long)self->pair_count - 1, &k) < 0) return -1;
  *r = (size_t)k;
  return 0;
}

/* `which`: 0 / 'source' or 1 / 'target'. */
static int parse_which(PyObject *obj, int *r) {
  if (PyUnicode_Check(obj)) {
    if (PyUnicode_CompareWithASCIIString(obj, "source") == 0) {
      *r = 0;
      return 0;
    }
    if (PyUnicode_CompareWithASCIIString(obj, "target") == 0) {
      *r = 1;
      return 0;
    }
  } else if (PyLong_Check(obj) && !PyBool_Check(obj)) {
    long v = PyLong_AsLong(obj);
    if (v == -1 && PyErr_Occurred()) return -1;
    if (v == 0 || v == 1) {
      *r = (int)v;
      return 0;
    }
  }
  PyErr_Format(PyExc_ValueError, "which: expected 'source' (0) or 'target' (1), got %R", obj);
  return -1;
}

static PyObject *transfer_pair_info(PyObject *self_obj, PyObject *arg) {
  TransferObject *self = (TransferObject *)self_obj;
  if (transfer_enter(self) < 0) return NULL;
  module_state *st = (module_state *)PyType_GetModuleState(Py_TYPE(self_obj));
  if (!st) return NULL;
  size_t k;
  if (parse_pair_index(self, arg, &k) < 0) return NULL;
  sat_pair_info pi;
  memset(&pi, 0, sizeof pi);
  sat_status status = sat_transfer_get_pair_info(self->handle, k, &pi);
  if (status != SAT_OK) return raise_status(st, status, NULL, NULL);
  PyObject *d = PyDict_New();
  if (!d) return NULL;
  if (dict_set_size(d, "source", self->pair_sources[k]) < 0 ||
      dict_set_size(d, "source_roi_count", pi.source_roi_count) < 0 ||
      dict_set_size(d, "target_roi_count", pi.target_roi_count) < 0 ||
      dict_set_size(d, "source_sketch_count", pi.source_sketch_count) < 0 ||
      dict_set_size(d, "target_sketch_count", pi.target_sketch_count) < 0 ||
      dict_set_double(d, "source_length", pi.source_length) < 0 ||
      dict_set_double(d, "target_length", pi.target_length) < 0 || dict_set_double(d, "scale", pi.scale) < 0 ||
      dict_set_double(d, "source_radius", pi.source_radius) < 0 ||
      dict_set_double(d, "target_radius", pi.target_radius) < 0 || dict_set_double(d, "area", pi.area) < 0 ||
      dict_set_size(d, "order", pi.order) < 0 || dict_set_size(d, "fallback_rows", pi.fallback_rows) < 0 ||
      dict_set_size(d, "rejected_rows", pi.rejected_rows) < 0 ||
      dict_set_steal(d, "target_component", PyLong_FromLong(pi.target_component)) < 0 ||
      dict_set_size(d, "target_component_size", pi.target_component_size) < 0) {
    Py_DECREF(d);
    return NULL;
  }
  return d;
}

static PyObject *transfer_sketch(PyObject *self_obj, PyObject *args) {
  TransferObject *self = (TransferObject *)self_obj;
  PyObject *pair_obj, *which_obj;
  if (!PyArg_ParseTuple(args, "OO:sketch", &pair_obj, &which_obj)) return NULL;
  if (transfer_enter(self) < 0) return NULL;
  module_state *st = (module_state *)PyType_GetModuleState(Py_TYPE(self_obj));
  if (!st) return NULL;
  size_t k;
  int which;
  if (parse_pair_index(self, pair_obj, &k) < 0 || parse_which(which_obj, &which) < 0) return NULL;
  double *points = (double *)PyMem_Malloc(3 * SAT_SKETCH_MAX_POINTS * sizeof(double));
  if (!points) return PyErr_NoMemory();
  size_t count = 0;
  sat_status status = sat_transfer_get_sketch(self->handle, k, which, points, SAT_SKETCH_MAX_POINTS, &count);
  PyObject *result;
  if (status != SAT_OK) {
    result = raise_status(st, status, NULL, NULL);
  } else {
    if (count > SAT_SKETCH_MAX_POINTS) count = SAT_SKETCH_MAX_POINTS;
    result = PyBytes_FromStringAndSize((const char *)points, (Py_ssize_t)(count * 3 * sizeof(double)));
  }
  PyMem_Free(points);
  return result;
}

static PyObject *transfer_roi(PyObject *self_obj, PyObject *args) {
  TransferObject *self = (TransferObject *)self_obj;
  PyObject *pair_obj, *which_obj;
  if (!PyArg_ParseTuple(args, "OO:roi", &pair_obj, &which_obj)) return NULL;
  if (transfer_enter(self) < 0) return NULL;
  module_state *st = (module_state *)PyType_GetModuleState(Py_TYPE(self_obj));
  if (!st) return NULL;
  size_t k;
  int which;
  if (parse_pair_index(self, pair_obj, &k) < 0 || parse_which(which_obj, &which) < 0) return NULL;
  size_t n = which == 0 ? self->source_vertex_counts[self->pair_sources[k]] : self->target_vertex_count;
  uint8_t *mask = (uint8_t *)PyMem_Calloc(n ? n : 1, 1);
  if (!mask) return PyErr_NoMemory();
  sat_status status = sat_transfer_get_roi(self->handle, k, which, mask);
  PyObject *result = status != SAT_OK ? raise_status(st, status, NULL, NULL)
                                      : PyBytes_FromStringAndSize((const char *)mask, (Py_ssize_t)n);
  PyMem_Free(mask);
  return result;
}

static PyObject *transfer_mapped_source(PyObject *self_obj, PyObject *pair_obj) {
  TransferObject *self = (TransferObject *)self_obj;
  if (transfer_enter(self) < 0) return NULL;
  module_state *st = (module_state *)PyType_GetModuleState(Py_TYPE(self_obj));
  if (!st) return NULL;
  size_t k;
  if (parse_pair_index(self, pair_obj, &k) < 0) return NULL;
  sat_pair_info pi;
  sat_status status = sat_transfer_get_pair_info(self->handle, k, &pi);
  if (status != SAT_OK) return raise_status(st, status, NULL, NULL);
  double *out = (double *)PyMem_Malloc(3 * (pi.source_roi_count ? pi.source_roi_count : 1) * sizeof(double));
  if (!out) return PyErr_NoMemory();
  status = sat_transfer_get_mapped_source(self->handle, k, out);
  const Py_ssize_t bytes = (Py_ssize_t)(3 * pi.source_roi_count * sizeof(double));
  PyObject *result = status != SAT_OK ? raise_status(st, status, NULL, NULL)
                                      : PyBytes_FromStringAndSize((const char *)out, bytes);
  PyMem_Free(out);
  return result;
}

static PyObject *transfer_set_progress(PyObject *self_obj, PyObject *callable) {
  TransferObject *self = (TransferObject *)self_obj;
  if (transfer_enter(self) < 0) return NULL;
  if (callable != Py_None && !PyCallable_Check(callable)) {
    raise_type("progress", "a callable or None", callable);
    return NULL;
  }
  PyObject *old = self->progress.callable;
  self->progress.callable = callable == Py_None ? NULL : Py_NewRef(callable);
  Py_XDECREF(old);
  Py_RETURN_NONE;
}

static PyObject *transfer_close(PyObject *self_obj, PyObject *unused) {
  (void)unused;
  TransferObject *self = (TransferObject *)self_obj;
  if (self->busy) {
    PyErr_SetString(PyExc_RuntimeError, "cannot close a Transfer while it is running");
    return NULL;
  }
  sat_transfer_free(self->handle);
  self->handle = NULL;
  Py_CLEAR(self->progress.callable);
  Py_RETURN_NONE;
}

static PyObject *transfer_get_target_vertex_count(PyObject *self_obj, void *closure) {
  (void)closure;
  return PyLong_FromSize_t(((TransferObject *)self_obj)->target_vertex_count);
}

static PyObject *transfer_get_pair_count(PyObject *self_obj, void *closure) {
  (void)closure;
  return PyLong_FromSize_t(((TransferObject *)self_obj)->pair_count);
}

static PyObject *transfer_get_source_vertex_counts(PyObject *self_obj, void *closure) {
  (void)closure;
  TransferObject *self = (TransferObject *)self_obj;
  PyObject *t = PyTuple_New((Py_ssize_t)self->source_count);
  if (!t) return NULL;
  for (size_t i = 0; i < self->source_count; i++) {
    PyObject *v = PyLong_FromSize_t(self->source_vertex_counts[i]);
    if (!v || PyTuple_SetItem(t, (Py_ssize_t)i, v) < 0) {
      Py_DECREF(t);
      return NULL;
    }
  }
  return t;
}

static PyObject *transfer_get_closed(PyObject *self_obj, void *closure) {
  (void)closure;
  return PyBool_FromLong(((TransferObject *)self_obj)->handle == NULL);
}

static PyObject *transfer_get_running(PyObject *self_obj, void *closure) {
  (void)closure;
  return PyBool_FromLong(((TransferObject *)self_obj)->busy);
}

static PyObject *transfer_reuse(PyObject *self_obj, PyObject *unused) {
  (void)unused;
  TransferObject *self = (TransferObject *)self_obj;
  if (transfer_enter(self) < 0) return NULL;
  sat_reuse_info r;
  sat_transfer_get_reuse(self->handle, &r);
  return Py_BuildValue("{s:n,s:n,s:O,s:O,s:n}", "sketches", (Py_ssize_t)r.sketches_reused, "pairs",
                       (Py_ssize_t)r.pairs_reused, "regions", r.regions_reused ? Py_True : Py_False, "factor",
                       r.factor_reused ? Py_True : Py_False, "gradient", (Py_ssize_t)r.gradient_reused);
}

static PyMethodDef transfer_methods[] = {
    {"frame", transfer_frame, METH_VARARGS,
     "frame(source_positions, out)\n--\n\nEvaluates one key frame: source_positions is a list with one "
     "float64 buffer (3 x vertex_count) per source; writes the target positions into the writable float64 "
     "buffer `out` (3 x target_vertex_count)."},
    {"inbetween", transfer_inbetween, METH_VARARGS,
     "inbetween(key_a, key_b, t, out)\n--\n\nEvaluates an in-between at t in [0, 1] between two "
     "evaluated key frames (float64 buffers of the target's size) into `out`."},
    {"info", transfer_info, METH_NOARGS, "info()\n--\n\nCounts and per-stage wall-clock seconds as a dict."},
    {"pair_info", transfer_pair_info, METH_O, "pair_info(k)\n--\n\nWhat the bind computed for pair k, as a dict."},
    {"sketch", transfer_sketch, METH_VARARGS,
     "sketch(k, which)\n--\n\nThe processed sketch of pair k ('source' or 'target') as bytes of float64 xyz."},
    {"mapped_source", transfer_mapped_source, METH_O,
     "mapped_source(k)\n--\n\nPair k's source ROI at rest mapped into target space (SPEC 2.5): "
     "3 doubles per ROI vertex, in source vertex order, as bytes."},
    {"roi", transfer_roi, METH_VARARGS,
     "roi(k, which)\n--\n\nThe ROI of pair k over the source's or the target's vertices, as 0/1 bytes."},
    {"set_progress", transfer_set_progress, METH_O,
     "set_progress(callable_or_None)\n--\n\nReplaces the progress callable used by later calls."},
    {"close", transfer_close, METH_NOARGS, "close()\n--\n\nReleases the C handle now; later calls raise."},
    {"reuse", transfer_reuse, METH_NOARGS,
     "reuse()\n--\n\nWhat this bind took from its previous Transfer: {'sketches', 'pairs', 'regions', 'factor', 'gradient'}."},
    {NULL, NULL, 0, NULL}};

static PyGetSetDef transfer_getset[] = {
    {"target_vertex_count", transfer_get_target_vertex_count, NULL, "number of target vertices", NULL},
    {"pair_count", transfer_get_pair_count, NULL, "number of sketch pairs", NULL},
    {"source_vertex_counts", transfer_get_source_vertex_counts, NULL, "vertex count of each source", NULL},
    {"closed", transfer_get_closed, NULL, "True after close() (or after a rebind consumed it)", NULL},
    {"running", transfer_get_running, NULL, "True while a call (or a rebind taking from it) runs", NULL},
    {NULL, NULL, NULL, NULL, NULL}};

PyDoc_STRVAR(transfer_doc,
             "Transfer(target_positions, target_triangles, sources, pairs, options, progress=None, previous=None)"
             "\n--\n\n"
             "Binds a target (float64 xyz buffer and int32 triangle buffer, or None for a point cloud) to "
             "its sources (a list of (positions, triangles) buffers, rest frames) through sketch pairs (a list "
             "of dicts) with options (a dict, or None for the defaults). progress(stage, fraction) is called "
             "during long calls; returning False or raising cancels the call. previous: a Transfer to rebind "
             "from (sat_transfer_rebind): stages whose inputs are unchanged are taken from it, the result is "
             "identical to a fresh bind, and on success previous is closed (its handle was consumed).");

static PyType_Slot transfer_slots[] = {{Py_tp_new, transfer_new},
                                       {Py_tp_dealloc, transfer_dealloc},
                                       {Py_tp_traverse, transfer_traverse},
                                       {Py_tp_clear, transfer_clear},
                                       {Py_tp_methods, transfer_methods},
                                       {Py_tp_getset, transfer_getset},
                                       {Py_tp_doc, (void *)transfer_doc},
                                       {0, NULL}};

static PyType_Spec transfer_spec = {"_sat.Transfer", sizeof(TransferObject), 0,
                                    Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC | Py_TPFLAGS_IMMUTABLETYPE,
                                    transfer_slots};

/* ------------------------------------------------------------------------------------------------
 * Module functions: 2D contours (SPEC §7) and defaults
 * --------------------------------------------------------------------------------------------- */

/* The element type of a float array: KIND_DOUBLE, KIND_FLOAT, or -1 (not a float array). */
static int float_kind(PyObject *obj) {
  char code[16];
  Py_ssize_t itemsize;
  if (PyBytes_Check(obj) || PyByteArray_Check(obj) || element_code(obj, code, sizeof code, &itemsize) <= 0) {
    PyErr_Clear();
    return -1;
  }
  return format_matches(code, itemsize, KIND_DOUBLE) ? KIND_DOUBLE : format_matches(code, itemsize, KIND_FLOAT) ? KIND_FLOAT : -1;
}

/* transform_points(points, matrix, out): out[i] = M p_i for flat xyz points, M given as the 12
 * numbers of its top three rows (row-major 3 x 4). points and out are float32 or float64 buffers
 * of the same length (out writable; it may be points itself). The bridge's world <-> local
 * conversions, which cost more in Python than the engine's frame. */
static PyObject *module_transform_points(PyObject *module, PyObject *args) {
  (void)module;
  PyObject *points, *matrix, *out;
  if (!PyArg_ParseTuple(args, "OOO:transform_points", &points, &matrix, &out)) return NULL;
  double m[12];
  const Py_ssize_t count = PySequence_Check(matrix) ? PySequence_Size(matrix) : -1;
  if (count != 12) {
    PyErr_Clear();
    PyErr_Format(PyExc_ValueError, "matrix: expected a sequence of 12 numbers, got %R", matrix);
    return NULL;
  }
  for (Py_ssize_t i = 0; i < 12; i++) {
    PyObject *item = PySequence_GetItem(matrix, i);
    if (!item) return NULL;
    const int bad = get_double(item, "matrix", &m[i]) < 0;
    Py_DECREF(item);
    if (bad) return NULL;
  }
  const int kin = float_kind(points), kout = float_kind(out);
  if (kin < 0 || kout < 0) {
    raise_type(kin < 0 ? "points" : "out", "a float32 or float64 buffer", kin < 0 ? points : out);
    return NULL;
  }
  buffer_set buffers;
  if (buffer_set_init(&buffers, 2) < 0) return NULL;
  PyObject *result = NULL;
  void *src, *dst;
  Py_ssize_t n_src, n_dst;
  if (buffer_get(&buffers, points, (buffer_kind)kin, 0, "points", 3, -1, &src, &n_src) < 0) goto done;
  if (buffer_get(&buffers, out, (buffer_kind)kout, 1, "out", 3, n_src, &dst, &n_dst) < 0) goto done;
  Py_BEGIN_ALLOW_THREADS
  for (Py_ssize_t i = 0; i < n_src; i += 3) {
    double p[3];
    for (int c = 0; c < 3; c++) p[c] = kin == KIND_DOUBLE ? ((const double *)src)[i + c] : ((const float *)src)[i + c];
    for (int r = 0; r < 3; r++) {
      const double v = m[4 * r] * p[0] + m[4 * r + 1] * p[1] + m[4 * r + 2] * p[2] + m[4 * r + 3];
      if (kout == KIND_DOUBLE) ((double *)dst)[i + r] = v;
      else ((float *)dst)[i + r] = (float)v;
    }
  }
  Py_END_ALLOW_THREADS
  if (buffer_set_commit(&buffers, "out") < 0) goto done;
  result = Py_NewRef(Py_None);
done:
  buffer_set_release(&buffers);
  return result;
}

static PyObject *module_contour_trace(PyObject *module, PyObject *args, PyObject *kwds) {
  static char *kwlist[] = {"pixels", "width", "height", "threshold", "max_points", NULL};
  PyObject *pixels;
  Py_ssize_t width, height, limit = -1;
  int threshold = 128;
  if (!PyArg_ParseTupleAndKeywords(args, kwds, "Onn|in:contour_trace", kwlist, &pixels, &width, &height, &threshold,
                                   &limit))
    return NULL;
  module_state *st = state_of_module(module);
  if (width < 1 || height < 1 || width > (1 << 20) || height > (1 << 20)) {
    PyErr_Format(PyExc_ValueError, "width, height: expected sizes in [1, 1048576], got %zd x %zd", width, height);
    return NULL;
  }
  if (threshold < 0 || threshold > 255) {
    PyErr_Format(PyExc_ValueError, "threshold: expected an integer in [0, 255], got %d", threshold);
    return NULL;
  }
  buffer_set buffers;
  if (buffer_set_init(&buffers, 1) < 0) return NULL;
  PyObject *result = NULL;
  double *points = NULL;
  void *data;
  Py_ssize_t items;
  if (buffer_get(&buffers, pixels, KIND_BYTE, 0, "pixels", 0, width * height, &data, &items) < 0) goto cleanup;
  /* Marching squares places at most one contour point on each edge between neighbouring pixel
   * centres, including the one-pixel background border it pads the image with: 2 (W + 2)(H + 2)
   * points at worst. That bound is 32 bytes per pixel (2 GB for a 64 MP mask), so the first try
   * has room for a few perimeters (any blob-like mask), and only a ragged one is traced a second
   * time with exactly the room the first try reported; max_points >= 0 refuses larger contours
   * before their room is allocated (docs/reliability.md). */
  size_t worst = 2 * ((size_t)width + 2) * ((size_t)height + 2) + 16;
  size_t room = 8 * ((size_t)width + (size_t)height) + 64;
  if (room > worst) room = worst;
  if (limit >= 0 && room > (size_t)limit) room = (size_t)limit;
  sat_error err;
  sat_status status = SAT_OK;
  size_t count = 0;
  for (int attempt = 0; attempt < 2; attempt++) {
    points = (double *)PyMem_Malloc((room > 0 ? room : 1) * 2 * sizeof(double));
    if (!points) {
      PyErr_NoMemory();
      goto cleanup;
    }
    sat_error_init(&err);
    count = 0;
    Py_BEGIN_ALLOW_THREADS
    status = sat_contour_trace((const uint8_t *)data, (size_t)width, (size_t)height, (uint8_t)threshold, points,
                               room, &count, &err);
    Py_END_ALLOW_THREADS
    if (status == SAT_OK || count <= room) break; /* done, or an error other than "no room" */
    PyMem_Free(points);
    points = NULL;
    if (limit >= 0 && count > (size_t)limit) {
      PyErr_Format(PyExc_ValueError, "the traced contour has %zu points, more than the limit of %zd points per contour",
                   count, limit);
      goto cleanup;
    }
    room = count;
  }
  if (status != SAT_OK) {
    raise_status(st, status, &err, NULL);
    goto cleanup;
  }
  if (count > room) count = room;
  result = PyList_New((Py_ssize_t)count);
  if (!result) goto cleanup;
  for (size_t i = 0; i < count; i++) {
    PyObject *xy = Py_BuildValue("(dd)", points[2 * i], points[2 * i + 1]);
    if (!xy || PyList_SetItem(result, (Py_ssize_t)i, xy) < 0) {
      Py_CLEAR(result);
      goto cleanup;
    }
  }
cleanup:
  buffer_set_release(&buffers);
  PyMem_Free(points);
  return result;
}

static PyObject *module_contour_correspond(PyObject *module, PyObject *args, PyObject *kwds) {
  static char *kwlist[] = {"contours", "markers", NULL};
  PyObject *contours, *markers;
  if (!PyArg_ParseTupleAndKeywords(args, kwds, "OO:contour_correspond", kwlist, &contours, &markers)) return NULL;
  module_state *st = state_of_module(module);
  Py_ssize_t frames, marker_count;
  if (require_sequence(contours, "contours", &frames) < 0 || require_sequence(markers, "markers", &marker_count) < 0)
    return NULL;
  if (frames < 1) {
    PyErr_SetString(PyExc_ValueError, "contours: at least one frame is needed, got 0");
    return NULL;
  }
  if (marker_count != frames) {
    PyErr_Format(PyExc_ValueError, "markers: expected one marker per frame (%zd), got %zd", frames, marker_count);
    return NULL;
  }
  buffer_set buffers;
  if (buffer_set_init(&buffers, frames) < 0) return NULL;
  PyObject *result = NULL;
  size_t *counts = (size_t *)PyMem_Calloc((size_t)frames, sizeof(size_t));
  size_t *marks = (size_t *)PyMem_Calloc((size_t)frames, sizeof(size_t));
  const double **parts = (const double **)PyMem_Calloc((size_t)frames, sizeof(double *));
  double *joined = NULL, *out = NULL;
  if (!counts || !marks || !parts) {
    PyErr_NoMemory();
    goto cleanup;
  }
  size_t total = 0;
  for (Py_ssize_t f = 0; f < frames; f++) {
    char what[64];
    name_format(what, sizeof what, "contours[%zd]", f);
    PyObject *item = PySequence_GetItem(contours, f);
    if (!item) goto cleanup;
    void *data;
    Py_ssize_t items;
    int rc = buffer_get(&buffers, item, KIND_DOUBLE, 0, what, 2, -1, &data, &items);
    Py_DECREF(item);
    if (rc < 0) goto cleanup;
    if (items < 6) {
      PyErr_Format(PyExc_ValueError, "%s: a contour needs at least 3 points, got %zd", what, items / 2);
      goto cleanup;
    }
    parts[f] = (const double *)data;
    counts[f] = (size_t)(items / 2);
    total += counts[f];
    name_format(what, sizeof what, "markers[%zd]", f);
    item = PySequence_GetItem(markers, f);
    if (!item) goto cleanup;
    long m;
    rc = get_long(item, what, 0, (long)counts[f] - 1, &m);
    Py_DECREF(item);
    if (rc < 0) goto cleanup;
    marks[f] = (size_t)m;
  }
  joined = (double *)PyMem_Malloc(total * 2 * sizeof(double));
  out = (double *)PyMem_Malloc((size_t)frames * counts[0] * 2 * sizeof(double));
  if (!joined || !out) {
    PyErr_NoMemory();
    goto cleanup;
  }
  size_t at = 0;
  for (Py_ssize_t f = 0; f < frames; f++) {
    memcpy(joined + 2 * at, parts[f], counts[f] * 2 * sizeof(double));
    at += counts[f];
  }
  sat_error err;
  sat_error_init(&err);
  sat_status status;
  Py_BEGIN_ALLOW_THREADS
  status = sat_contour_correspond(joined, counts, marks, (size_t)frames, out, &err);
  Py_END_ALLOW_THREADS
  if (status != SAT_OK) {
    raise_status(st, status, &err, NULL);
    goto cleanup;
  }
  result = PyBytes_FromStringAndSize((const char *)out, (Py_ssize_t)((size_t)frames * counts[0] * 2 * sizeof(double)));
cleanup:
  buffer_set_release(&buffers);
  PyMem_Free(counts);
  PyMem_Free(marks);
  PyMem_Free(parts);
  PyMem_Free(joined);
  PyMem_Free(out);
  return result;
}

static PyObject *module_contour_bipyramid(PyObject *module, PyObject *args, PyObject *kwds) {
  static char *kwlist[] = {"points", "h", NULL};
  PyObject *points_obj;
  double h;
  if (!PyArg_ParseTupleAndKeywords(args, kwds, "Od:contour_bipyramid", kwlist, &points_obj, &h)) return NULL;
  module_state *st = state_of_module(module);
  if (!(h > 0.0) || !isfinite(h)) {
    PyErr_Format(PyExc_ValueError, "h: expected a finite apex height > 0, got %R", PyTuple_GetItem(args, 1));
    return NULL;
  }
  buffer_set buffers;
  if (buffer_set_init(&buffers, 1) < 0) return NULL;
  PyObject *result = NULL;
  double *positions = NULL;
  int32_t *triangles = NULL;
  void *data;
  Py_ssize_t items;
  if (buffer_get(&buffers, points_obj, KIND_DOUBLE, 0, "points", 2, -1, &data, &items) < 0) goto cleanup;
  size_t n = (size_t)(items / 2);
  if (n < 3) {
    PyErr_Format(PyExc_ValueError, "points: a contour needs at least 3 points, got %zu", n);
    goto cleanup;
  }
  positions = (double *)PyMem_Malloc((n + 2) * 3 * sizeof(double));
  triangles = (int32_t *)PyMem_Malloc(2 * n * 3 * sizeof(int32_t));
  if (!positions || !triangles) {
    PyErr_NoMemory();
    goto cleanup;
  }
  sat_error err;
  sat_error_init(&err);
  sat_status status;
  Py_BEGIN_ALLOW_THREADS
  status = sat_contour_bipyramid((const double *)data, n, h, positions, triangles, &err);
  Py_END_ALLOW_THREADS
  if (status != SAT_OK) {
    raise_status(st, status, &err, NULL);
    goto cleanup;
  }
  result = Py_BuildValue("(y#y#)", (const char *)positions, (Py_ssize_t)((n + 2) * 3 * sizeof(double)),
                         (const char *)triangles, (Py_ssize_t)(2 * n * 3 * sizeof(int32_t)));
cleanup:
  buffer_set_release(&buffers);
  PyMem_Free(positions);
  PyMem_Free(triangles);
  return result;
}

static PyMethodDef module_methods[] = {
    {"transform_points", (PyCFunction)module_transform_points, METH_VARARGS,
     "transform_points(points, matrix, out)\n--\n\nout = M p for flat xyz points (float32 or float64 buffers "
     "of equal length; out may be points), M the 12 numbers of a 3 x 4 row-major matrix."},
    {"contour_trace", (PyCFunction)(void (*)(void))module_contour_trace, METH_VARARGS | METH_KEYWORDS,
     "contour_trace(pixels, width, height, threshold=128, max_points=-1)\n--\n\nOuter contour of the largest "
     "foreground region of a width x height byte image (row-major, y down), as a list of (x, y) pixel positions; "
     "ValueError if it has more than max_points points (when max_points >= 0)."},
    {"contour_correspond", (PyCFunction)(void (*)(void))module_contour_correspond, METH_VARARGS | METH_KEYWORDS,
     "contour_correspond(contours, markers)\n--\n\nBrings closed 2D contours (a list of float64 xy buffers) into "
     "correspondence with frame 0, starting at markers[f]; returns bytes of frames x n0 x 2 float64."},
    {"contour_bipyramid", (PyCFunction)(void (*)(void))module_contour_bipyramid, METH_VARARGS | METH_KEYWORDS,
     "contour_bipyramid(points, h)\n--\n\nClosed bipyramid cage of one contour (float64 xy buffer, n points): "
     "returns (positions bytes, (n + 2) x 3 float64; triangles bytes, 2n x 3 int32)."},
    {"options_defaults", sat_py_options_defaults, METH_NOARGS,
     "options_defaults()\n--\n\nThe core's default options (sat_options_defaults) as a dict."},
    {"options_schema", sat_py_options_schema, METH_NOARGS,
     "options_schema()\n--\n\nThe option schema (csrc/src/options.c): a tuple of one dict per option."},
    {"options_check", sat_py_options_check, METH_O,
     "options_check(options)\n--\n\nParses and checks an options dict as Transfer() does; returns the given "
     "keys normalized (floats, choice names), or raises ValueError / TypeError naming the option."},
    {NULL, NULL, 0, NULL}};

/* ------------------------------------------------------------------------------------------------
 * Module definition (multi-phase)
 * --------------------------------------------------------------------------------------------- */

PyDoc_STRVAR(error_doc,
             "A failure reported by the Sketch Transfer core. Attributes: status (str: 'argument', "
             "'geometry', 'solver', 'numeric', 'cancelled', ...), stage (str), index (int, -1 if none), "
             "message (str, the core's sentence).");

static int module_exec(PyObject *module) {
  module_state *st = state_of_module(module);
  st->error_type = PyErr_NewExceptionWithDoc("_sat.Error", error_doc, PyExc_ValueError, NULL);
  if (!st->error_type || PyModule_AddObjectRef(module, "Error", st->error_type) < 0) return -1;
  st->transfer_type = PyType_FromModuleAndSpec(module, &transfer_spec, NULL);
  if (!st->transfer_type || PyModule_AddObjectRef(module, "Transfer", st->transfer_type) < 0) return -1;
  char version[32];
  snprintf(version, sizeof version, "%d.%d.%d", SAT_VERSION_MAJOR, SAT_VERSION_MINOR, SAT_VERSION_PATCH);
  if (PyModule_AddStringConstant(module, "version", version) < 0) return -1;
  if (PyModule_AddIntConstant(module, "SKETCH_MAX_POINTS", SAT_SKETCH_MAX_POINTS) < 0) return -1;
  PyObject *stages = PyTuple_New(SAT_STAGE_COUNT);
  if (!stages) return -1;
  for (int i = 0; i < SAT_STAGE_COUNT; i++) {
    PyObject *name = PyUnicode_FromString(sat_stage_name((sat_stage)i));
    if (!name || PyTuple_SetItem(stages, i, name) < 0) {
      Py_DECREF(stages);
      return -1;
    }
  }
  int rc = PyModule_AddObjectRef(module, "stage_names", stages);
  Py_DECREF(stages);
  return rc;
}

static int module_traverse(PyObject *module, visitproc visit, void *arg) {
  module_state *st = state_of_module(module);
  if (st) {
    Py_VISIT(st->error_type);
    Py_VISIT(st->transfer_type);
  }
  return 0;
}

static int module_clear(PyObject *module) {
  module_state *st = state_of_module(module);
  if (st) {
    Py_CLEAR(st->error_type);
    Py_CLEAR(st->transfer_type);
  }
  return 0;
}

static void module_free(void *module) { module_clear((PyObject *)module); }

static PyModuleDef_Slot module_slots[] = {{Py_mod_exec, (void *)module_exec}, {0, NULL}};

PyDoc_STRVAR(module_doc,
             "Sketch Transfer core (C11), limited-API binding. Use it through sketch_transfer.engine.");

static struct PyModuleDef module_def = {PyModuleDef_HEAD_INIT,
                                        "_sat",
                                        module_doc,
                                        sizeof(module_state),
                                        module_methods,
                                        module_slots,
                                        module_traverse,
                                        module_clear,
                                        module_free};

PyMODINIT_FUNC PyInit__sat(void);
PyMODINIT_FUNC PyInit__sat(void) { return PyModuleDef_Init(&module_def); }
