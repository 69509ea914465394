/*
 * module_options.h — what module.c uses of module_options.c (the option schema on the Python side).
 */
#ifndef SAT_MODULE_OPTIONS_H
#define SAT_MODULE_OPTIONS_H

#include "sat.h"

/* Fills o with the defaults, then the options dict obj (None: defaults only) row by row. Raises
 * TypeError / ValueError naming "options.<key>" and returns -1 on a wrong type or unknown key;
 * ranges are sat_options_check's (called by sat_transfer_create and options_check). */
int sat_py_parse_options(PyObject *obj, sat_options *o);

/* _sat.options_schema(): a tuple of one dict per schema row (name, type, default, min, max,
 * min_open, max_open, auto, choices, true_choice, false_choice, unit, label, doc, section, since). */
PyObject *sat_py_options_schema(PyObject *module, PyObject *unused);

/* _sat.options_defaults(): every option at its default (object options nested). */
PyObject *sat_py_options_defaults(PyObject *module, PyObject *unused);

/* _sat.options_check(options): parses and checks; returns the given keys with their normalized
 * values, or raises ValueError / TypeError whose message starts with the option's path. */
PyObject *sat_py_options_check(PyObject *module, PyObject *obj);

#endif
