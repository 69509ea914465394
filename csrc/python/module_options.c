/*
 * module_options.c — the `_sat` module's side of the option schema (csrc/src/options.c): parsing an
 * options dict into sat_options row by row, and exporting the rows, the defaults and a checked,
 * normalized copy of an options dict to Python. module.c and this file are the only ones that
 * include Python.h.
 *
 * Nothing here knows an option by name: a new schema row is parsed, checked, exported and
 * documented without a change to this file. Messages use the job file's spelling of values (true,
 * null, 'text') because the engine passes them on to users of job files unchanged.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "module_options.h"

/* ------------------------------------------------------------------------------------------------
 * Rows by name
 * --------------------------------------------------------------------------------------------- */

static const sat_option_spec *schema(size_t *r_count) { return sat_option_schema(r_count); }

/* The row named `prefix` + "." + `name` (prefix NULL: a top-level row), or NULL. */
static const sat_option_spec *find_row(const char *prefix, const char *name) {
  size_t count;
  const sat_option_spec *rows = schema(&count);
  const size_t plen = prefix ? strlen(prefix) : 0;
  for (size_t i = 0; i < count; i++) {
    const char *full = rows[i].name;
    if (prefix) {
      if (strncmp(full, prefix, plen) != 0 || full[plen] != '.') continue;
      full += plen + 1;
    } else if (strchr(full, '.')) {
      continue;
    }
    if (strcmp(full, name) == 0) return &rows[i];
  }
  return NULL;
}

/* True when some row is a member of the object option `name` ("smoothing"). */
static int is_group(const char *name) {
  size_t count;
  const sat_option_spec *rows = schema(&count);
  const size_t len = strlen(name);
  for (size_t i = 0; i < count; i++)
    if (strncmp(rows[i].name, name, len) == 0 && rows[i].name[len] == '.') return 1;
  return 0;
}

/* The keys allowed at one level, "'window', 'hole', ...", each group once. */
static void known_keys(const char *prefix, char *buf, size_t size) {
  size_t count, used = 0;
  const sat_option_spec *rows = schema(&count);
  const size_t plen = prefix ? strlen(prefix) : 0;
  buf[0] = '\0';
  for (size_t i = 0; i < count && used + 1 < size; i++) {
    const char *name = rows[i].name;
    if (prefix) {
      if (strncmp(name, prefix, plen) != 0 || name[plen] != '.') continue;
      name += plen + 1;
    }
    size_t len = strcspn(name, ".");
    if (!prefix && name[len] == '.') {
      /* a group: list it once, at its first member */
      int seen = 0;
      for (size_t j = 0; j < i && !seen; j++) seen = strncmp(rows[j].name, name, len) == 0 && rows[j].name[len] == '.';
      if (seen) continue;
    }
    int n = snprintf(buf + used, size - used, "%s'%.*s'", used ? ", " : "", (int)len, name);
    if (n < 0) break;
    used += (size_t)n;
    if (used >= size) used = size - 1;
  }
}

/* ------------------------------------------------------------------------------------------------
 * Values as a job file writes them, for messages
 * --------------------------------------------------------------------------------------------- */

static PyObject *shown(PyObject *v) {
  if (v == Py_None) return PyUnicode_FromString("null");
  if (v == Py_True) return PyUnicode_FromString("true");
  if (v == Py_False) return PyUnicode_FromString("false");
  if (PyFloat_Check(v)) {
    double d = PyFloat_AsDouble(v);
    if (isnan(d)) return PyUnicode_FromString("NaN");
    if (isinf(d)) return PyUnicode_FromString(d > 0 ? "Infinity" : "-Infinity");
  }
  if (PyUnicode_Check(v) || PyLong_Check(v) || PyFloat_Check(v)) {
    PyObject *r = PyObject_Repr(v);
    if (r && PyUnicode_GetLength(r) > 60) {
      PyObject *cut = PyUnicode_Substring(r, 0, 57);
      Py_DECREF(r);
      if (!cut) return NULL;
      r = PyUnicode_FromFormat("%U...", cut);
      Py_DECREF(cut);
    }
    return r;
  }
  if (PyDict_Check(v)) return PyUnicode_FromString("an object");
  if (PyList_Check(v) || PyTuple_Check(v)) return PyUnicode_FromString("a list");
  return PyUnicode_FromString("a value of another type");
}

/* Raises exc("<path>: <sentence> <v shown>") where sentence ends in "got". */
static int fail_got(PyObject *exc, const char *path, const char *sentence, PyObject *v) {
  PyObject *s = shown(v);
  if (!s) return -1;
  PyErr_Format(exc, "%s: %s %U", path, sentence, s);
  Py_DECREF(s);
  return -1;
}

/* ------------------------------------------------------------------------------------------------
 * Parsing one value into its field
 * --------------------------------------------------------------------------------------------- */

static int parse_number(const sat_option_spec *s, PyObject *v, const char *path, double *r) {
  if ((s->flags & SAT_OPTION_AUTO) &&
      (v == Py_None || (PyUnicode_Check(v) && PyUnicode_CompareWithASCIIString(v, "auto") == 0))) {
    *r = s->auto_value;
    return 0;
  }
  if (PyBool_Check(v) || !(PyFloat_Check(v) || PyLong_Check(v)))
    return fail_got(PyExc_TypeError, path, "expected a number, got", v);
  double d = PyFloat_AsDouble(v);
  if (d == -1.0 && PyErr_Occurred()) {
    if (!PyErr_ExceptionMatches(PyExc_OverflowError)) return -1;
    PyErr_Clear();
    PyObject *text = PyObject_Str(v);
    Py_ssize_t digits = text ? PyUnicode_GetLength(text) : 0;
    Py_XDECREF(text);
    if (digits > 0 && PyObject_RichCompareBool(v, Py_False, Py_LT) == 1) digits--; /* the minus sign */
    PyErr_Format(PyExc_ValueError, "%s: expected a finite number, got an integer of %zd digits", path, digits);
    return -1;
  }
  if (!isfinite(d)) return fail_got(PyExc_ValueError, path, "expected a finite number, got", v);
  *r = d;
  return 0;
}

static int parse_integer(const sat_option_spec *s, PyObject *v, const char *path, int *r) {
  if (PyBool_Check(v) || !PyLong_Check(v)) return fail_got(PyExc_TypeError, path, "expected an integer, got", v);
  int overflow = 0;
  long l = PyLong_AsLongAndOverflow(v, &overflow);
  if (l == -1 && PyErr_Occurred()) return -1;
  if (overflow || l > 2147483647L || l < -2147483647L - 1) {
    /* Beyond int: refused here, with the row's range as sat_options_check would word it. */
    char sentence[96];
    snprintf(sentence, sizeof sentence, "expected an integer in [%g, %g], got", s->min, s->max);
    return fail_got(PyExc_ValueError, path, sentence, v);
  }
  *r = (int)l;
  return 0;
}

static int parse_choice(const sat_option_spec *s, PyObject *v, const char *path, int *r) {
  const char *name = NULL;
  if (PyBool_Check(v) && s->true_choice) name = v == Py_True ? s->true_choice : s->false_choice;
  for (const sat_option_choice *c = s->choices; c->name; c++) {
    if (name ? strcmp(name, c->name) == 0
             : (PyUnicode_Check(v) && PyUnicode_CompareWithASCIIString(v, c->name) == 0)) {
      *r = c->value;
      return 0;
    }
  }
  char listed[256];
  size_t used = 0;
  listed[0] = '\0';
  size_t n = 0;
  for (const sat_option_choice *c = s->choices; c->name; c++) n++;
  if (s->true_choice) used = (size_t)snprintf(listed, sizeof listed, "true, false, ");
  size_t i = 0;
  for (const sat_option_choice *c = s->choices; c->name && used + 8 < sizeof listed; c++, i++) {
    const char *sep = i == 0 ? "" : (s->true_choice && i == n - 1) ? " or " : ", ";
    int k = snprintf(listed + used, sizeof listed - used, "%s'%s'", sep, c->name);
    if (k < 0) break;
    used += (size_t)k;
    if (used >= sizeof listed) used = sizeof listed - 1;
  }
  char sentence[320];
  snprintf(sentence, sizeof sentence, "expected %s%s, got", s->true_choice ? "" : "one of ", listed);
  return fail_got(PyExc_ValueError, path, sentence, v);
}

static int parse_value(const sat_option_spec *s, PyObject *v, const char *path, sat_options *o) {
  char *field = (char *)o + s->offset;
  if (s->type == SAT_OPTION_NUMBER) {
    double d = 0.0;
    if (parse_number(s, v, path, &d) < 0) return -1;
    memcpy(field, &d, sizeof d);
    return 0;
  }
  int i = 0;
  if (s->type == SAT_OPTION_INTEGER) {
    if (parse_integer(s, v, path, &i) < 0) return -1;
  } else if (s->type == SAT_OPTION_BOOLEAN) {
    if (!PyBool_Check(v)) return fail_got(PyExc_TypeError, path, "expected true or false, got", v);
    i = v == Py_True;
  } else {
    if (parse_choice(s, v, path, &i) < 0) return -1;
  }
  memcpy(field, &i, sizeof i);
  return 0;
}

/* Parses the dict `obj` (the options, or the members of the group `prefix`) into o. */
static int parse_level(PyObject *obj, const char *prefix, const char *path, sat_options *o) {
  if (!PyDict_Check(obj)) return fail_got(PyExc_TypeError, path, "expected an object {...}, got", obj);
  Py_ssize_t pos = 0;
  PyObject *key, *value;
  while (PyDict_Next(obj, &pos, &key, &value)) {
    const char *name = PyUnicode_Check(key) ? PyUnicode_AsUTF8AndSize(key, NULL) : NULL;
    if (!name) {
      PyErr_Clear();
      return fail_got(PyExc_ValueError, path, "keys must be strings, got", key);
    }
    char sub[160];
    snprintf(sub, sizeof sub, "%s.%s", path, name);
    const sat_option_spec *row = find_row(prefix, name);
    if (row) {
      if (parse_value(row, value, sub, o) < 0) return -1;
    } else if (!prefix && is_group(name)) {
      if (parse_level(value, name, sub, o) < 0) return -1;
    } else {
      char listed[512];
      known_keys(prefix, listed, sizeof listed);
      PyErr_Format(PyExc_ValueError, "%s: unknown key (known keys here: %s)", sub, listed);
      return -1;
    }
  }
  return 0;
}

int sat_py_parse_options(PyObject *obj, sat_options *o) {
  sat_options_defaults(o);
  if (obj == Py_None) return 0;
  return parse_level(obj, NULL, "options", o);
}

/* ------------------------------------------------------------------------------------------------
 * Export
 * --------------------------------------------------------------------------------------------- */

static const char *TYPE_NAMES[] = {"number", "integer", "boolean", "choice"};

static const char *choice_name(const sat_option_spec *s, int value) {
  for (const sat_option_choice *c = s->choices; c->name; c++)
    if (c->value == value) return c->name;
  return "unknown";
}

/* The Python value of row s's field in o. */
static PyObject *field_value(const sat_option_spec *s, const sat_options *o) {
  const char *field = (const char *)o + s->offset;
  if (s->type == SAT_OPTION_NUMBER) {
    double d;
    memcpy(&d, field, sizeof d);
    return PyFloat_FromDouble(d);
  }
  int i;
  memcpy(&i, field, sizeof i);
  if (s->type == SAT_OPTION_INTEGER) return PyLong_FromLong(i);
  if (s->type == SAT_OPTION_BOOLEAN) return PyBool_FromLong(i);
  return PyUnicode_FromString(choice_name(s, i));
}

/* Sets d[key] = value (stolen); for "group.member" into the nested dict d[group]. */
static int set_nested(PyObject *d, const char *name, PyObject *value) {
  if (!value) return -1;
  const char *dot = strchr(name, '.');
  int rc;
  if (!dot) {
    rc = PyDict_SetItemString(d, name, value);
  } else {
    PyObject *group_key = PyUnicode_FromStringAndSize(name, dot - name);
    if (!group_key) {
      Py_DECREF(value);
      return -1;
    }
    PyObject *group = PyDict_GetItemWithError(d, group_key);
    if (!group && !PyErr_Occurred()) {
      group = PyDict_New();
      if (group && PyDict_SetItem(d, group_key, group) < 0) Py_CLEAR(group);
      Py_XDECREF(group); /* d holds it */
    }
    Py_DECREF(group_key);
    rc = group ? PyDict_SetItemString(group, dot + 1, value) : -1;
  }
  Py_DECREF(value);
  return rc;
}

static PyObject *float_or_none(double v) { return isfinite(v) ? PyFloat_FromDouble(v) : Py_NewRef(Py_None); }

static PyObject *row_dict(const sat_option_spec *s, const sat_options *defaults) {
  PyObject *choices;
  if (s->type == SAT_OPTION_CHOICE) {
    Py_ssize_t n = 0;
    for (const sat_option_choice *c = s->choices; c->name; c++) n++;
    choices = PyTuple_New(n);
    if (!choices) return NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
      const sat_option_choice *c = &s->choices[i];
      PyObject *item = Py_BuildValue("{s:s,s:i,s:s,s:s}", "name", c->name, "value", c->value, "label", c->label,
                                     "doc", c->doc);
      if (!item) {
        Py_DECREF(choices);
        return NULL;
      }
      PyTuple_SetItem(choices, i, item);
    }
  } else {
    choices = Py_NewRef(Py_None);
  }
  const int ranged = s->type == SAT_OPTION_NUMBER || s->type == SAT_OPTION_INTEGER;
  PyObject *lo = ranged ? float_or_none(s->min) : Py_NewRef(Py_None);
  PyObject *hi = ranged ? float_or_none(s->max) : Py_NewRef(Py_None);
  PyObject *def = field_value(s, defaults);
  PyObject *autov = (s->flags & SAT_OPTION_AUTO) ? PyFloat_FromDouble(s->auto_value) : Py_NewRef(Py_None);
  if (!lo || !hi || !def || !autov) {
    Py_XDECREF(lo);
    Py_XDECREF(hi);
    Py_XDECREF(def);
    Py_XDECREF(autov);
    Py_DECREF(choices);
    return NULL;
  }
  return Py_BuildValue("{s:s,s:s,s:N,s:N,s:N,s:O,s:O,s:N,s:N,s:z,s:z,s:s,s:s,s:s,s:s,s:s}", "name", s->name, "type",
                       TYPE_NAMES[s->type], "default", def, "min", lo, "max", hi, "min_open",
                       (s->flags & SAT_OPTION_MIN_OPEN) ? Py_True : Py_False, "max_open",
                       (s->flags & SAT_OPTION_MAX_OPEN) ? Py_True : Py_False, "auto", autov, "choices", choices,
                       "true_choice", s->true_choice, "false_choice", s->false_choice, "unit", s->unit, "label",
                       s->label, "doc", s->doc, "section", s->section, "since", s->since);
}

PyObject *sat_py_options_schema(PyObject *module, PyObject *unused) {
  (void)module;
  (void)unused;
  size_t count;
  const sat_option_spec *rows = schema(&count);
  sat_options defaults;
  sat_options_defaults(&defaults);
  PyObject *out = PyTuple_New((Py_ssize_t)count);
  if (!out) return NULL;
  for (size_t i = 0; i < count; i++) {
    PyObject *row = row_dict(&rows[i], &defaults);
    if (!row) {
      Py_DECREF(out);
      return NULL;
    }
    PyTuple_SetItem(out, (Py_ssize_t)i, row);
  }
  return out;
}

/* Every option of o as a dict (object options nested), or only those whose row is marked in `given`. */
static PyObject *options_dict(const sat_options *o, const unsigned char *given) {
  size_t count;
  const sat_option_spec *rows = schema(&count);
  PyObject *d = PyDict_New();
  if (!d) return NULL;
  for (size_t i = 0; i < count; i++) {
    if (given && !given[i]) continue;
    if (set_nested(d, rows[i].name, field_value(&rows[i], o)) < 0) {
      Py_DECREF(d);
      return NULL;
    }
  }
  return d;
}

PyObject *sat_py_options_defaults(PyObject *module, PyObject *unused) {
  (void)module;
  (void)unused;
  sat_options o;
  sat_options_defaults(&o);
  return options_dict(&o, NULL);
}

/* Marks in `given` the rows whose key the dict `obj` (already parsed) names. */
static void mark_given(PyObject *obj, unsigned char *given) {
  size_t count;
  const sat_option_spec *rows = schema(&count);
  for (size_t i = 0; i < count; i++) {
    const char *name = rows[i].name, *dot = strchr(name, '.');
    PyObject *v;
    if (!dot) {
      v = PyDict_GetItemString(obj, name);
    } else {
      char group[64];
      snprintf(group, sizeof group, "%.*s", (int)(dot - name), name);
      PyObject *g = PyDict_GetItemString(obj, group);
      v = g && PyDict_Check(g) ? PyDict_GetItemString(g, dot + 1) : NULL;
    }
    given[i] = v != NULL;
  }
}

PyObject *sat_py_options_check(PyObject *module, PyObject *obj) {
  (void)module;
  sat_options o;
  if (sat_py_parse_options(obj, &o) < 0) return NULL;
  sat_error err;
  memset(&err, 0, sizeof err);
  if (sat_options_check(&o, &err) != SAT_OK) {
    PyErr_SetString(PyExc_ValueError, err.message);
    return NULL;
  }
  if (obj == Py_None) return PyDict_New();
  size_t count;
  schema(&count);
  unsigned char given[256];
  if (count > sizeof given) {
    PyErr_SetString(PyExc_SystemError, "options_check: more schema rows than it can track");
    return NULL;
  }
  mark_given(obj, given);
  return options_dict(&o, given);
}
