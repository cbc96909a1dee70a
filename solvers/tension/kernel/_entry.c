/* The control cycle's entry in C: solvers.tension.kernel.lean.distribute_lean for its common
 * case, without the CPython around it.
 *
 * ``lean(robot, pose, wrench, external_wrench, controller_force, method, nu, direction, model,
 * ctx)`` answers exactly what ``distribute_lean`` answers (same kernel, same numbers, the same
 * result class with the same fields); it takes the case where
 *
 *   - the context serves this robot through the kernel and its plan for (method, model) is
 *     known (the context's KernelData ``plans``), with the corner form for ``intermediate``;
 *   - ν is a float or an int (in [0, 1) for ``intermediate``), no rate limit applies;
 *   - the pose and the wrench part are (6,) C-contiguous float64 ndarrays (or the part is
 *     None), no controller force;
 *   - the context's bounds and the SOTDA direction are the ones its KernelData cached last;
 *
 * copies pose | wrench into the context's request record, takes a free output record of the
 * plan (the same reference-count rule as ``lean.take_record``), calls the kernel's cfunc
 * (``kernel.centry``) and, when the kernel's code is OK, builds the KernelDistribution itself
 * -- or refills the one it built last into the same record when nobody holds that one any
 * more ("result reuse" below). Every other code goes to ``lean.lean_tail`` (Python), every
 * other case to ``distribute_lean``: the kernel runs once per call, whichever finishes it.
 *
 * The GIL stays held while the kernel runs (2-10 µs): releasing it would let another thread
 * take it for a whole switch interval.
 *
 * ndarrays are read through numpy's documented leading fields of PyArrayObject (data, nd,
 * dimensions, strides, base, descr, flags; ndarraytypes.h ``PyArrayObject_fields``), so the
 * module builds without numpy's headers; ``lean`` checks at configuration that what it reads
 * is what numpy reports (``probe_array``) and the Python side keeps the Python entry if not.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <structmember.h>

typedef struct {
    PyObject_HEAD
    char *data;
    int nd;
    Py_ssize_t *dimensions;
    Py_ssize_t *strides;
    PyObject *base;
    PyObject *descr;
    int flags;
} ArrayFields;

#define A_C_CONTIGUOUS 0x0001
#define A_ALIGNED 0x0100
#define A_WRITEABLE 0x0400

/* the kernel's cfunc (kernel.centry): point model (1: model I), robot record, request, bounds
 * (2, m), probe_d (2, 6), mode, nu, gravity, fixed, output record, float and int scratch;
 * lengths beside their pointers */
typedef int64_t (*cycle_fn)(int64_t, double *, int64_t, double *, int64_t, double *, int64_t,
                            double *, int64_t, double, int64_t, int64_t, double *, int64_t,
                            double *, int64_t, int64_t *, int64_t);

/* ---- configuration (set once by lean.py) ---------------------------------------------- */
static PyTypeObject *ndarray_type;
static PyObject *f8_descr;
static PyObject *fallback;      /* distribute_lean */
static PyObject *tail;          /* lean_tail(robot, ctx, kd, plan, rec, code, mode, nu, probe, lo, hi) */
static PyObject *take_record;   /* take_record(plan, kd) */
static PyTypeObject *result_type; /* KernelDistribution */
static PyObject *verdicts;      /* tuple of (status, action, applies) by verdict code */
static PyObject *empty_args;    /* () */
static PyObject *corners;       /* "corners" */
static Py_ssize_t rec_free, view_free; /* Py_REFCNT of a free record and of a free view */
static long o_verdict, o_residual, o_scale, o_margin_min, o_margin_max;
static long mode_bm, mode_is, code_ok;
static int configured;
/* types whose instances keep the attributes read here in their __dict__ (no descriptor of
 * those names in their classes: checked by centry.configure): DistributionContext, KernelData */
static PyTypeObject *plain_types[2];

static PyObject *s_robot, *s_use_kernel, *s_kernel_data, *s_c_entry, *s_plans, *s_so_form,
    *s_previous, *s_max_step, *s_max_deviation, *s_t_min, *s_t_max, *s_bounds, *s_last_dir,
    *s_last_probe, *s_record;
static PyObject *field_names[10];
static PyObject *s_message, *empty_str;

/* ---- the per-robot state (one per KernelData) ----------------------------------------- */
#define PLAN_CACHE 4
#define KEEP 12 /* results kept for reuse: PLAN_CACHE plans × lean.MAX_RECORDS records */

typedef struct {
    PyObject_HEAD
    /* ndarrays, kept alive here */
    PyObject *robot_rec, *request, *default_probe, *scratch_f, *scratch_i;
    double *robot_p, *request_p, *probe_p, *scratch_f_p;
    int64_t *scratch_i_p;
    int64_t robot_n, m, out_n, scratch_f_n, scratch_i_n;
    cycle_fn cycle; /* the kernel's cfunc (both point models), NULL until it is compiled */
    PyObject *cache_method[PLAN_CACHE], *cache_model[PLAN_CACHE], *cache_plan[PLAN_CACHE];
    int cache_next;
    long long served; /* kernel runs made by the C entry (tests read it: ``served()``) */
    /* the KernelData's bounds of the last (t_min, t_max) pair and probe of the last
     * direction, as found there (kept by identity, as KernelData keeps them) */
    PyObject *b_lo, *b_hi, *b_bounds, *d_dir, *d_probe;
    long b_fixed;
    /* the last results built here, by output record ("result reuse"): kept_res[k] is over
     * kept_rec[k]; kept_verdict[k] its verdict code */
    PyObject *kept_rec[KEEP], *kept_res[KEEP];
    Py_ssize_t kept_verdict[KEEP];
    int kept_next;
} State;

/* obj.name (a new reference), from the instance dict for the plain types */
static PyObject *get_attr(PyObject *obj, PyObject *name) {
    PyTypeObject *t = Py_TYPE(obj);
    if (t == plain_types[0] || t == plain_types[1]) {
        PyObject *dict = PyObject_GenericGetDict(obj, NULL);
        if (dict != NULL) {
            PyObject *v = PyDict_GetItemWithError(dict, name);
            Py_XINCREF(v);
            Py_DECREF(dict);
            if (v != NULL || PyErr_Occurred()) return v;
        }
        PyErr_Clear();
    }
    return PyObject_GetAttr(obj, name);
}

/* the instance dict of a plain type's object (a new reference), else NULL (no error set) */
static PyObject *plain_dict(PyObject *obj) {
    PyTypeObject *t = Py_TYPE(obj);
    if (t != plain_types[0] && t != plain_types[1]) return NULL;
    PyObject *dict = PyObject_GenericGetDict(obj, NULL);
    if (dict == NULL) PyErr_Clear();
    return dict;
}

/* obj is of a plain type and dict its instance dict */
static int plain_dict_is(PyObject *obj, PyObject *dict) {
    PyObject *d = plain_dict(obj);
    Py_XDECREF(d);
    return d != NULL && d == dict;
}

/* obj.name (a new reference), from dict (plain_dict(obj)) when there is one */
static PyObject *dict_attr(PyObject *dict, PyObject *obj, PyObject *name) {
    if (dict != NULL) {
        PyObject *v = PyDict_GetItemWithError(dict, name);
        if (v != NULL) return Py_NewRef(v);
        if (PyErr_Occurred()) return NULL;
    }
    return PyObject_GetAttr(obj, name);
}

/* obj.name = value, in the instance dict for the plain types */
static int set_attr(PyObject *obj, PyObject *name, PyObject *value) {
    PyTypeObject *t = Py_TYPE(obj);
    if (t == plain_types[0] || t == plain_types[1]) {
        PyObject *dict = PyObject_GenericGetDict(obj, NULL);
        if (dict != NULL) {
            int r = PyDict_SetItem(dict, name, value);
            Py_DECREF(dict);
            return r;
        }
        PyErr_Clear();
    }
    return PyObject_SetAttr(obj, name, value);
}

static int plain_array(PyObject *a, Py_ssize_t n) {
    if (Py_TYPE(a) != ndarray_type) return 0;
    ArrayFields *f = (ArrayFields *)a;
    return f->nd == 1 && f->dimensions[0] == n && f->descr == f8_descr &&
           (f->flags & (A_C_CONTIGUOUS | A_ALIGNED)) == (A_C_CONTIGUOUS | A_ALIGNED);
}

static double *array_data(PyObject *a) { return (double *)((ArrayFields *)a)->data; }

static Py_ssize_t array_size(PyObject *a) {
    ArrayFields *f = (ArrayFields *)a;
    Py_ssize_t n = 1;
    for (int k = 0; k < f->nd; k++) n *= f->dimensions[k];
    return n;
}

/* a writable, C-contiguous, aligned ndarray of any shape (of float64 if f8) */
static int own_buffer(PyObject *a, int f8) {
    if (Py_TYPE(a) != ndarray_type) return 0;
    ArrayFields *f = (ArrayFields *)a;
    int need = A_C_CONTIGUOUS | A_ALIGNED | A_WRITEABLE;
    return (!f8 || f->descr == f8_descr) && (f->flags & need) == need;
}

static int own_array(PyObject *a) { return own_buffer(a, 1); }

static int State_init(State *self, PyObject *args, PyObject *kw) {
    PyObject *robot_rec, *request, *probe, *sf, *si;
    long long m, out_n;
    if (!PyArg_ParseTuple(args, "OOOLLOO", &robot_rec, &request, &probe, &m, &out_n, &sf, &si))
        return -1;
    if (!configured) {
        PyErr_SetString(PyExc_RuntimeError, "configure() first");
        return -1;
    }
    if (!own_array(robot_rec) || !own_array(request) || !own_array(probe) ||
        array_size(request) < 12 || array_size(probe) != 12 || m < 1 || out_n < 1 ||
        !own_array(sf) || !own_buffer(si, 0)) {
        PyErr_SetString(PyExc_ValueError, "robot record, request (≥ 12), probe (2, 6) and "
                                          "scratch must be writable C-contiguous arrays");
        return -1;
    }
    Py_INCREF(sf);
    Py_INCREF(si);
    Py_XSETREF(self->scratch_f, sf);
    Py_XSETREF(self->scratch_i, si);
    self->scratch_f_p = array_data(sf);
    self->scratch_f_n = array_size(sf);
    self->scratch_i_p = (int64_t *)((ArrayFields *)si)->data;
    self->scratch_i_n = array_size(si);
    Py_INCREF(robot_rec);
    Py_INCREF(request);
    Py_INCREF(probe);
    Py_XSETREF(self->robot_rec, robot_rec);
    Py_XSETREF(self->request, request);
    Py_XSETREF(self->default_probe, probe);
    self->robot_p = array_data(robot_rec);
    self->robot_n = array_size(robot_rec);
    self->request_p = array_data(request);
    self->probe_p = array_data(probe);
    self->m = m;
    self->out_n = out_n;
    return 0;
}

static void State_clear_cache(State *self) {
    for (int k = 0; k < PLAN_CACHE; k++) {
        Py_CLEAR(self->cache_method[k]);
        Py_CLEAR(self->cache_model[k]);
        Py_CLEAR(self->cache_plan[k]);
    }
}

static int State_traverse(State *self, visitproc visit, void *arg) {
    Py_VISIT(self->robot_rec);
    Py_VISIT(self->request);
    Py_VISIT(self->default_probe);
    Py_VISIT(self->scratch_f);
    Py_VISIT(self->scratch_i);
    Py_VISIT(self->b_lo);
    Py_VISIT(self->b_hi);
    Py_VISIT(self->b_bounds);
    Py_VISIT(self->d_dir);
    Py_VISIT(self->d_probe);
    for (int k = 0; k < PLAN_CACHE; k++) {
        Py_VISIT(self->cache_method[k]);
        Py_VISIT(self->cache_model[k]);
        Py_VISIT(self->cache_plan[k]);
    }
    for (int k = 0; k < KEEP; k++) {
        Py_VISIT(self->kept_rec[k]);
        Py_VISIT(self->kept_res[k]);
    }
    return 0;
}

static int State_clear(State *self) {
    Py_CLEAR(self->robot_rec);
    Py_CLEAR(self->request);
    Py_CLEAR(self->default_probe);
    Py_CLEAR(self->scratch_f);
    Py_CLEAR(self->scratch_i);
    Py_CLEAR(self->b_lo);
    Py_CLEAR(self->b_hi);
    Py_CLEAR(self->b_bounds);
    Py_CLEAR(self->d_dir);
    Py_CLEAR(self->d_probe);
    State_clear_cache(self);
    for (int k = 0; k < KEEP; k++) {
        Py_CLEAR(self->kept_rec[k]);
        Py_CLEAR(self->kept_res[k]);
    }
    return 0;
}

static void State_dealloc(State *self) {
    PyObject_GC_UnTrack(self);
    State_clear(self);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyObject *State_set_cycle(State *self, PyObject *arg) {
    unsigned long long address = PyLong_AsUnsignedLongLong(arg);
    if (address == (unsigned long long)-1 && PyErr_Occurred()) return NULL;
    self->cycle = (cycle_fn)(uintptr_t)address;
    Py_RETURN_NONE;
}

static PyObject *State_served(State *self, PyObject *unused) {
    return PyLong_FromLongLong(self->served);
}

static PyObject *State_kept(State *self, PyObject *unused) {
    PyObject *list = PyList_New(0);
    for (int k = 0; list != NULL && k < KEEP; k++)
        if (self->kept_res[k] != NULL && PyList_Append(list, self->kept_res[k]) < 0)
            Py_CLEAR(list);
    return list;
}

static PyMethodDef State_methods[] = {
    {"set_cycle", (PyCFunction)State_set_cycle, METH_O,
     "set_cycle(address): the kernel's cfunc (kernel.centry.cycle_address)"},
    {"served", (PyCFunction)State_served, METH_NOARGS, "kernel runs made by the C entry"},
    {"kept", (PyCFunction)State_kept, METH_NOARGS, "the results kept for reuse (a new list)"},
    {NULL, NULL, 0, NULL}};

static PyTypeObject StateType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "solvers.tension.kernel._entry.State",
    .tp_basicsize = sizeof(State),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC,
    .tp_doc = "State(robot_record, request, default_probe, m, out_size): one robot's kernel "
              "inputs for lean()",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)State_init,
    .tp_traverse = (traverseproc)State_traverse,
    .tp_clear = (inquiry)State_clear,
    .tp_dealloc = (destructor)State_dealloc,
    .tp_methods = State_methods,
};

/* the plan of (method, model): the state's identity cache, else kd.plans[method, model]
 * (a new reference; NULL without an error set: not a kernel call here) */
static PyObject *find_plan(State *st, PyObject *kd, PyObject *method, PyObject *model) {
    for (int k = 0; k < PLAN_CACHE; k++) {
        if (st->cache_method[k] == method && st->cache_model[k] == model) {
            Py_INCREF(st->cache_plan[k]);
            return st->cache_plan[k];
        }
    }
    PyObject *plans = get_attr(kd, s_plans);
    if (plans == NULL || !PyDict_Check(plans)) {
        Py_XDECREF(plans);
        PyErr_Clear();
        return NULL;
    }
    PyObject *key = PyTuple_Pack(2, method, model);
    PyObject *plan = key ? PyDict_GetItemWithError(plans, key) : NULL;
    Py_XDECREF(key);
    Py_DECREF(plans);
    if (plan == NULL || !PyTuple_Check(plan) || PyTuple_GET_SIZE(plan) < 4) {
        PyErr_Clear();
        return NULL;
    }
    int k = st->cache_next;
    st->cache_next = (k + 1) % PLAN_CACHE;
    Py_INCREF(method);
    Py_INCREF(model);
    Py_INCREF(plan);
    Py_XSETREF(st->cache_method[k], method);
    Py_XSETREF(st->cache_model[k], model);
    Py_XSETREF(st->cache_plan[k], plan);
    Py_INCREF(plan);
    return plan;
}

/* the bounds (2, m) of (lo, hi) (borrowed) and their ``fixed`` flag: the state's, else the
 * KernelData's ``_bounds`` when it is of that pair; NULL (no error set) when neither */
static PyObject *find_bounds(State *st, PyObject *kd, PyObject *lo, PyObject *hi, long *fixed) {
    if (st->b_bounds != NULL && st->b_lo == lo && st->b_hi == hi) {
        *fixed = st->b_fixed;
        return st->b_bounds;
    }
    PyObject *cached = get_attr(kd, s_bounds);
    if (cached == NULL || !PyTuple_Check(cached) || PyTuple_GET_SIZE(cached) != 4 ||
        PyTuple_GET_ITEM(cached, 0) != lo || PyTuple_GET_ITEM(cached, 1) != hi) {
        Py_XDECREF(cached);
        PyErr_Clear();
        return NULL;
    }
    PyObject *bounds = PyTuple_GET_ITEM(cached, 2);
    long f = PyLong_AsLong(PyTuple_GET_ITEM(cached, 3));
    if ((f == -1 && PyErr_Occurred()) || !own_array(bounds) || array_size(bounds) != 2 * st->m) {
        Py_DECREF(cached);
        PyErr_Clear();
        return NULL;
    }
    Py_XSETREF(st->b_lo, Py_NewRef(lo));
    Py_XSETREF(st->b_hi, Py_NewRef(hi));
    Py_XSETREF(st->b_bounds, Py_NewRef(bounds));
    st->b_fixed = *fixed = f;
    Py_DECREF(cached);
    return st->b_bounds;
}

/* the probe_d (2, 6) of a direction (borrowed): the state's, else the KernelData's last one
 * when it is of that direction; NULL (no error set) when neither */
static PyObject *find_probe(State *st, PyObject *kd, PyObject *direction) {
    if (st->d_probe != NULL && st->d_dir == direction) return st->d_probe;
    PyObject *last = get_attr(kd, s_last_dir);
    if (last == NULL) {
        PyErr_Clear();
        return NULL;
    }
    Py_DECREF(last);
    if (last != direction) return NULL;
    PyObject *probe = get_attr(kd, s_last_probe);
    if (probe == NULL || !own_array(probe) || array_size(probe) != 12) {
        Py_XDECREF(probe);
        PyErr_Clear();
        return NULL;
    }
    Py_XSETREF(st->d_dir, Py_NewRef(direction));
    Py_XSETREF(st->d_probe, probe);
    return probe;
}

static int record_free(PyObject *rec) {
    return Py_REFCNT(PyTuple_GET_ITEM(rec, 0)) == rec_free &&
           Py_REFCNT(PyTuple_GET_ITEM(rec, 1)) == view_free &&
           Py_REFCNT(PyTuple_GET_ITEM(rec, 2)) == view_free &&
           Py_REFCNT(PyTuple_GET_ITEM(rec, 3)) == view_free;
}

/* The gate's reads of the last context (its robot, KernelData and C state, bounds, SOTDA
 * form, rate limits), reused while the context's instance dict and its KernelData's are
 * unchanged. A dict's version tag changes with every change of it and is unique over the
 * process, so an equal tag is the same dict in the same state: the objects below, borrowed,
 * are alive (the dicts hold them), and the two dicts are compared by address only. The
 * entry's own write of the previous tensions moves the tag on. */
#if PY_VERSION_HEX < 0x030C0000
#define GATE_CACHE 1
#define DICT_VERSION(d) (((PyDictObject *)(d))->ma_version_tag)
#else
#define GATE_CACHE 0
#define DICT_VERSION(d) ((uint64_t)0)
#endif
static struct {
    PyObject *cdict, *kdict;
    uint64_t cversion, kversion;
    PyObject *robot, *kd, *state, *lo, *hi;
    int so_corners, limits_none;
} gate;

/* the context dict cdict is the gate's, unchanged since its reads */
static int gate_holds(PyObject *cdict) {
    return GATE_CACHE && cdict != NULL && cdict == gate.cdict && DICT_VERSION(cdict) == gate.cversion;
}

/* the context's rate limits are both None (read from its dict) */
static int limits_none(PyObject *cdict) {
    PyObject *a = PyDict_GetItemWithError(cdict, s_max_step);
    PyObject *b = a != NULL ? PyDict_GetItemWithError(cdict, s_max_deviation) : NULL;
    PyErr_Clear();
    return a == Py_None && b == Py_None;
}

/* ---- result reuse -----------------------------------------------------------------------
 * A KernelDistribution built here is kept (State.kept_res) beside the output record it is
 * over. A later call that finds it free -- the entry's reference alone, no weak reference,
 * its attributes still the inline values its fields were set into and no others (no
 * instance dict made: ``details`` is cached in one, so a result whose details were read is
 * never reused), its record tuple and the record's arrays held by it alone -- knows nobody
 * can see it any more, and writes its next answer into the same record into it: the
 * record's views are its arrays already, only the verdict, the four numbers and ν change
 * (a number in place when only the result holds it). A record so held counts as free.
 *
 * CPython 3.11's layout of an object with a managed dict is read (pycore_object.h: the
 * inline values' pointer 4 words before the object, the dict's 3 words before; the values'
 * insertion order, its length at byte -2, before the values); configure() checks it on a
 * probe (result_layout) and leaves the reuse off when it is not what is read here. */
#define N_INLINE 11 /* the ten fields and ``message`` */
static int reuse_on;
static Py_ssize_t weak_off, record_off; /* the result's weak list and ``_record`` slot */
static Py_ssize_t field_ix[10];         /* each field's index in the inline values */

#if PY_VERSION_HEX >= 0x030B0000 && PY_VERSION_HEX < 0x030C0000
/* obj's inline values and their count; NULL when it has none or its dict was made */
static PyObject **inline_values(PyObject *obj, int *count) {
    if (!(Py_TYPE(obj)->tp_flags & Py_TPFLAGS_MANAGED_DICT)) return NULL;
    PyObject **values = ((PyObject ***)obj)[-4];
    if (values == NULL || ((PyObject **)obj)[-3] != NULL) return NULL;
    *count = ((uint8_t *)values)[-2];
    return values;
}
#else
static PyObject **inline_values(PyObject *obj, int *count) { return NULL; }
#endif

/* the index of v among obj's inline values (the one holding it), else -1 */
static Py_ssize_t inline_index(PyObject *obj, PyObject *v) {
    int n;
    PyObject **values = inline_values(obj, &n);
    if (values == NULL) return -1;
    const uint8_t *order = (const uint8_t *)values - 2; /* entries at order[-1 .. -n] */
    Py_ssize_t found = -1;
    for (int k = 1; k <= n; k++) {
        int ix = order[-k];
        if (values[ix] != v) continue;
        if (found >= 0) return -1;
        found = ix;
    }
    return found;
}

static PyObject **slot_at(PyObject *obj, Py_ssize_t off) {
    return (PyObject **)((char *)obj + off);
}

static void release_kept(State *st, int k) {
    Py_CLEAR(st->kept_res[k]);
    Py_CLEAR(st->kept_rec[k]);
}

/* the kept result over rec that nobody else can see (the block above): its slot, else -1.
 * One that only this entry holds but that cannot be refilled (its details read, a weak
 * reference, ...) is let go here, its record then free by the counts. */
static int free_kept(State *st, PyObject *rec) {
    if (!reuse_on) return -1;
    int k = 0;
    while (k < KEEP && st->kept_rec[k] != rec) k++;
    if (k == KEEP) return -1;
    PyObject *d = st->kept_res[k];
    if (Py_REFCNT(d) != 1) return -1; /* a caller holds it */
    int n;
    PyObject **values = inline_values(d, &n);
    PyObject *tup = *slot_at(d, record_off), *out = PyTuple_GET_ITEM(rec, 0);
    /* its arrays are the record's views (tensions, motor_torques, wrench: fields 0, 1, 8) */
    PyObject *t = PyTuple_GET_ITEM(rec, 1), *q = PyTuple_GET_ITEM(rec, 2),
             *w = PyTuple_GET_ITEM(rec, 3);
    if (*slot_at(d, weak_off) != NULL || values == NULL || n != N_INLINE || tup == NULL ||
        !PyTuple_CheckExact(tup) || Py_REFCNT(tup) != 1 || PyTuple_GET_SIZE(tup) != 4 ||
        PyTuple_GET_ITEM(tup, 0) != out || values[field_ix[0]] != t ||
        values[field_ix[1]] != q || values[field_ix[8]] != w) {
        release_kept(st, k);
        return -1;
    }
    /* the record's arrays held by nothing else (the context's previous tensions, a view) */
    return Py_REFCNT(out) == rec_free + 1 && Py_REFCNT(t) == view_free + 1 &&
                   Py_REFCNT(q) == view_free + 1 && Py_REFCNT(w) == view_free + 1
               ? k
               : -1;
}

/* every kept result nobody else can see let go (its record free for the Python entry) */
static void release_free(State *st) {
    for (int k = 0; k < KEEP; k++)
        if (st->kept_rec[k] != NULL && free_kept(st, st->kept_rec[k]) == k) release_kept(st, k);
}

/* before the Python entry serves a call on kd's robot: the records the kept results alone
 * hold made free for it (lean.take_record reads the counts) */
static void release_for_python(PyObject *kd) {
    if (kd == NULL || kd == Py_None) return;
    PyObject *state = get_attr(kd, s_c_entry);
    if (state != NULL && Py_TYPE(state) == &StateType) release_free((State *)state);
    Py_XDECREF(state);
    PyErr_Clear();
}

/* d (over rec, a new result) kept for reuse, in rec's slot, else a free one, else the next */
static void keep_result(State *st, PyObject *rec, PyObject *d, Py_ssize_t verdict) {
    int k = 0;
    while (k < KEEP && st->kept_rec[k] != rec) k++;
    if (k == KEEP) {
        k = 0;
        while (k < KEEP && st->kept_rec[k] != NULL) k++;
    }
    if (k == KEEP) {
        k = st->kept_next;
        st->kept_next = (k + 1) % KEEP;
    }
    Py_XSETREF(st->kept_res[k], Py_NewRef(d));
    Py_XSETREF(st->kept_rec[k], Py_NewRef(rec));
    st->kept_verdict[k] = verdict;
}

/* a number field at values[ix] set to x: in place when only the result holds it */
static int set_number(PyObject **values, Py_ssize_t ix, double x) {
    PyObject *f = values[ix];
    if (PyFloat_CheckExact(f) && Py_REFCNT(f) == 1) {
        ((PyFloatObject *)f)->ob_fval = x;
        return 0;
    }
    PyObject *g = PyFloat_FromDouble(x);
    if (g == NULL) return -1;
    values[ix] = g;
    Py_DECREF(f);
    return 0;
}

/* the kept result k (free_kept) refilled with the answer of verdict v into its record */
static int refill(State *st, int k, Py_ssize_t v, const double *h, PyObject *nu_obj, double nu) {
    PyObject *d = st->kept_res[k];
    int n;
    PyObject **values = inline_values(d, &n);
    PyObject *was = PyTuple_GET_ITEM(verdicts, st->kept_verdict[k]);
    Py_ssize_t is = field_ix[2], ia = field_ix[3];
    if (values == NULL || values[is] != PyTuple_GET_ITEM(was, 0) ||
        values[ia] != PyTuple_GET_ITEM(was, 1))
        return 1; /* not what was set: build anew */
    for (int j = 4; j < 8; j++)
        if (values[field_ix[j]] == NULL) return 1;
    if (v != st->kept_verdict[k]) {
        PyObject *pair = PyTuple_GET_ITEM(verdicts, v);
        Py_SETREF(values[is], Py_NewRef(PyTuple_GET_ITEM(pair, 0)));
        Py_SETREF(values[ia], Py_NewRef(PyTuple_GET_ITEM(pair, 1)));
        st->kept_verdict[k] = v;
    }
    double residual = h[o_residual];
    if (set_number(values, field_ix[4], residual) < 0 ||
        set_number(values, field_ix[5], residual / h[o_scale]) < 0 ||
        set_number(values, field_ix[6], h[o_margin_min]) < 0 ||
        set_number(values, field_ix[7], h[o_margin_max]) < 0)
        return -1;
    /* ν in the record tuple (out, KernelData, mode, ν): the same out, KernelData and mode */
    PyObject *tup = *slot_at(d, record_off), *old = PyTuple_GET_ITEM(tup, 3);
    if (old != nu_obj) {
        double was_nu = PyFloat_AS_DOUBLE(old);
        if (memcmp(&was_nu, &nu, sizeof(double)) != 0) {
            PyObject *nu_f = PyFloat_CheckExact(nu_obj) ? Py_NewRef(nu_obj) : PyFloat_FromDouble(nu);
            if (nu_f == NULL) return -1;
            PyTuple_SET_ITEM(tup, 3, nu_f);
            Py_DECREF(old);
        }
    }
    return 0;
}

/* the result type's layout as free_kept reads it, checked on a probe instance: 1 when the
 * reuse may be on (its field indices learnt), else 0 */
static int result_layout(PyTypeObject *rt) {
    if (!(rt->tp_flags & Py_TPFLAGS_MANAGED_DICT) || rt->tp_weaklistoffset <= 0) return 0;
    PyObject *descr = _PyType_Lookup(rt, s_record);
    if (descr == NULL || !Py_IS_TYPE(descr, &PyMemberDescr_Type)) return 0;
    PyMemberDef *member = ((PyMemberDescrObject *)descr)->d_member;
    if (member->type != T_OBJECT_EX || (member->flags & READONLY)) return 0;
    PyObject *d = PyBaseObject_Type.tp_new(rt, empty_args, NULL);
    if (d == NULL) {
        PyErr_Clear();
        return 0;
    }
    int ok = 1, n = -1;
    PyObject *marks[10] = {NULL};
    for (int k = 0; k < 10 && ok; k++) {
        marks[k] = PyFloat_FromDouble(k);
        ok = marks[k] != NULL && PyObject_GenericSetAttr(d, field_names[k], marks[k]) == 0;
    }
    ok = ok && PyObject_GenericSetAttr(d, s_message, empty_str) == 0;
    ok = ok && inline_values(d, &n) != NULL && n == N_INLINE;
    for (int k = 0; k < 10 && ok; k++) {
        field_ix[k] = inline_index(d, marks[k]);
        ok = field_ix[k] >= 0;
    }
    if (ok) { /* the dict, once made, is seen */
        PyObject *dict = PyObject_GenericGetDict(d, NULL);
        ok = dict != NULL && PyDict_GET_SIZE(dict) == N_INLINE && inline_values(d, &n) == NULL;
        Py_XDECREF(dict);
    }
    for (int k = 0; k < 10; k++) Py_XDECREF(marks[k]);
    Py_DECREF(d);
    PyErr_Clear();
    if (ok) {
        weak_off = rt->tp_weaklistoffset;
        record_off = member->offset;
    }
    return ok;
}

/* the result of an OK kernel run into rec (a new reference): the kept result of slot ``kept``
 * refilled (free_record found it free), else a new one, kept for reuse when rec is one of
 * the plan's records (kept -1; -2: a record of this call alone) */
static PyObject *ok_result(State *st, int kept, PyObject *ctx, PyObject *kd, PyObject *plan,
                           PyObject *rec, PyObject *nu_obj, double nu) {
    PyObject *out = PyTuple_GET_ITEM(rec, 0);
    const double *h = array_data(out);
    Py_ssize_t v = (Py_ssize_t)h[o_verdict];
    if (v < 0 || v >= PyTuple_GET_SIZE(verdicts)) return Py_NewRef(Py_None); /* not reached */
    PyObject *pair = PyTuple_GET_ITEM(verdicts, v);
    PyObject *status = PyTuple_GET_ITEM(pair, 0), *action = PyTuple_GET_ITEM(pair, 1);
    PyObject *t = PyTuple_GET_ITEM(rec, 1);
    /* an applicable answer is the context's previous tensions (distribute_lean's rule) */
    if (PyTuple_GET_ITEM(pair, 2) == Py_True) {
        PyObject *cdict = gate.cdict;
        int tracked = gate_holds(cdict) && plain_dict_is(ctx, cdict);
        if (set_attr(ctx, s_previous, t) < 0) return NULL;
        /* the gate's reads stand (previous set: the rate limits decide, both None here) */
        if (tracked && gate.limits_none)
            gate.cversion = DICT_VERSION(cdict);
        else if (tracked)
            gate.cdict = NULL;
    }
    if (kept >= 0) {
        int r = refill(st, kept, v, h, nu_obj, nu);
        if (r < 0) return NULL;
        if (r == 0) return Py_NewRef(st->kept_res[kept]);
    }
    /* object.__new__(KernelDistribution): the fields without the frozen __init__ */
    PyObject *d = PyBaseObject_Type.tp_new(result_type, empty_args, NULL);
    if (d == NULL) return NULL;
    double residual = h[o_residual];
    PyObject *values[10];
    values[0] = Py_NewRef(t);
    values[1] = Py_NewRef(PyTuple_GET_ITEM(rec, 2));
    values[2] = Py_NewRef(status);
    values[3] = Py_NewRef(action);
    values[4] = PyFloat_FromDouble(residual);
    values[5] = PyFloat_FromDouble(residual / h[o_scale]);
    values[6] = PyFloat_FromDouble(h[o_margin_min]);
    values[7] = PyFloat_FromDouble(h[o_margin_max]);
    values[8] = Py_NewRef(PyTuple_GET_ITEM(rec, 3));
    values[9] = Py_NewRef(PyTuple_GET_ITEM(plan, 0));
    /* object.__setattr__, as the frozen dataclass's own __init__ sets its fields */
    int failed = 0;
    for (int k = 0; k < 10; k++) {
        if (!failed &&
            (values[k] == NULL || PyObject_GenericSetAttr(d, field_names[k], values[k]) < 0))
            failed = 1;
        Py_XDECREF(values[k]);
    }
    if (!failed) {
        /* (output record, KernelData, mode, ν): what ``details`` is built from */
        PyObject *nu_f = PyFloat_CheckExact(nu_obj) ? Py_NewRef(nu_obj) : PyFloat_FromDouble(nu);
        PyObject *record = nu_f ? PyTuple_New(4) : NULL;
        if (record != NULL) {
            PyTuple_SET_ITEM(record, 0, Py_NewRef(out));
            PyTuple_SET_ITEM(record, 1, Py_NewRef(kd));
            PyTuple_SET_ITEM(record, 2, Py_NewRef(PyTuple_GET_ITEM(plan, 1)));
            PyTuple_SET_ITEM(record, 3, nu_f);
        } else {
            Py_XDECREF(nu_f);
        }
        if (record == NULL || PyObject_GenericSetAttr(d, s_record, record) < 0) failed = 1;
        Py_XDECREF(record);
    }
    /* the class default, in the instance: a read of it is then as cheap as a field's */
    if (!failed && PyObject_GenericSetAttr(d, s_message, empty_str) < 0) failed = 1;
    if (failed) {
        Py_DECREF(d);
        return NULL;
    }
    if (reuse_on && kept != -2) keep_result(st, rec, d, v);
    return d;
}

static PyObject *call_fallback(PyObject *const *args) {
    return PyObject_Vectorcall(fallback, args, 10, NULL);
}

/* The context serves this robot through the kernel and no rate limit applies (kernel_plan's
 * and lean.declines' rules, read from the context): 1, else 0 (no error set). */
static int context_serves(PyObject *cdict, PyObject *ctx, PyObject *robot) {
    PyObject *attr = dict_attr(cdict, ctx, s_robot);
    if (attr == NULL) goto no;
    Py_DECREF(attr);
    if (attr != robot) return 0;
    attr = dict_attr(cdict, ctx, s_use_kernel);
    if (attr == NULL) goto no;
    int use = PyObject_IsTrue(attr);
    Py_DECREF(attr);
    if (use != 1) goto no;
    attr = dict_attr(cdict, ctx, s_previous);
    if (attr == NULL) goto no;
    int has_previous = attr != Py_None;
    Py_DECREF(attr);
    if (!has_previous) return 1;
    /* a rate limit decides from the previous tensions: Python's rule */
    PyObject *limits[2] = {s_max_step, s_max_deviation};
    for (int k = 0; k < 2; k++) {
        attr = dict_attr(cdict, ctx, limits[k]);
        if (attr == NULL) goto no;
        Py_DECREF(attr);
        if (attr != Py_None) return 0;
    }
    return 1;
no:
    PyErr_Clear();
    return 0;
}

/* A free output record of the plan (lean.take_record's rule), else take_record's (a new
 * reference); NULL with *failed set on an error, NULL alone when the record is not one this
 * entry takes. */
static PyObject *free_record(State *st, PyObject *plan, PyObject *kd, int *failed, int *kept) {
    *failed = 0;
    if (kept != NULL) *kept = -2;
    PyObject *records = PyTuple_GET_ITEM(plan, 3), *rec = NULL;
    if (!PyList_Check(records)) return NULL;
    for (Py_ssize_t k = 0; k < PyList_GET_SIZE(records); k++) {
        PyObject *r = PyList_GET_ITEM(records, k);
        if (!PyTuple_Check(r) || PyTuple_GET_SIZE(r) < 4) continue;
        int held = -1;
        Py_INCREF(r); /* letting a kept result go may run a weak reference's callback */
        if (record_free(r) || (held = free_kept(st, r)) >= 0 || record_free(r)) {
            rec = r;
            if (kept != NULL)
                *kept = held;
            else if (held >= 0) /* the stream's replies are lists: the result let go */
                release_kept(st, held);
            break;
        }
        Py_DECREF(r);
    }
    if (rec == NULL) {
        rec = PyObject_CallFunctionObjArgs(take_record, plan, kd, NULL);
        if (rec == NULL) {
            *failed = 1;
            return NULL;
        }
        /* a new record: the plan's when take_record kept it */
        for (Py_ssize_t k = 0; kept != NULL && k < PyList_GET_SIZE(records); k++)
            if (PyList_GET_ITEM(records, k) == rec) *kept = -1;
    }
    PyObject *out = PyTuple_Check(rec) && PyTuple_GET_SIZE(rec) >= 4 ? PyTuple_GET_ITEM(rec, 0)
                                                                      : NULL;
    if (out == NULL || !own_array(out) || array_size(out) != st->out_n) {
        Py_DECREF(rec);
        return NULL;
    }
    return rec;
}

/* the common case of lean() (the module doc): *handled is 0 when it did nothing (the kernel
 * did not run; no error set), else the answer (Distribution or KernelOutcome; NULL: an error) */
static PyObject *lean_core(PyObject *const *args, int *handled) {
    *handled = 0;
    if (!configured) return NULL;
    PyObject *robot = args[0], *pose = args[1], *wrench = args[2], *external = args[3],
             *force = args[4], *method = args[5], *nu_obj = args[6], *direction = args[7],
             *model = args[8], *ctx = args[9];
    PyObject *cdict = NULL, *kd = NULL, *state = NULL, *plan = NULL, *lo = NULL, *hi = NULL,
             *probe = NULL, *rec = NULL, *result = NULL, *attr;
    if (force != Py_None) goto python;
    /* the gate: kernel_plan's rule, read from the context */
    cdict = plain_dict(ctx);
    int hit = 0;
    if (gate_holds(cdict) && robot == gate.robot) {
        PyObject *kdict = plain_dict(gate.kd);
        hit = kdict != NULL && kdict == gate.kdict && DICT_VERSION(kdict) == gate.kversion;
        Py_XDECREF(kdict);
    }
    if (hit) {
        kd = Py_NewRef(gate.kd);
        state = Py_NewRef(gate.state);
    } else {
        if (!context_serves(cdict, ctx, robot)) goto python;
        kd = dict_attr(cdict, ctx, s_kernel_data);
        if (kd == NULL || kd == Py_None) goto python;
        state = get_attr(kd, s_c_entry);
        if (state == NULL || Py_TYPE(state) != &StateType) goto python;
    }
    State *st = (State *)state;
    plan = find_plan(st, kd, method, model);
    if (plan == NULL) goto python;
    PyObject *mode_obj = PyTuple_GET_ITEM(plan, 1), *point_obj = PyTuple_GET_ITEM(plan, 2);
    if (!PyLong_CheckExact(mode_obj)) goto python;
    long mode = PyLong_AsLong(mode_obj);
    if (mode == mode_is && !(hit && gate.so_corners == 1)) {
        attr = dict_attr(cdict, ctx, s_so_form);
        if (attr == NULL) goto python;
        int same = attr == corners || (PyUnicode_Check(attr) && PyUnicode_Compare(attr, corners) == 0);
        Py_DECREF(attr);
        if (!same) goto python;
        if (hit) gate.so_corners = 1;
    }
    double nu;
    if (PyFloat_CheckExact(nu_obj)) {
        nu = PyFloat_AS_DOUBLE(nu_obj);
    } else if (PyLong_CheckExact(nu_obj)) {
        nu = PyLong_AsDouble(nu_obj);
        if (nu == -1.0 && PyErr_Occurred()) goto python;
    } else {
        goto python;
    }
    if (mode == mode_is && !(nu >= 0.0 && nu < 1.0)) goto python;
    /* the request record: pose | wrench part */
    int gravity = wrench == Py_None;
    PyObject *part = gravity ? external : wrench;
    if (!plain_array(pose, 6) || (part != Py_None && !plain_array(part, 6))) goto python;
    memcpy(st->request_p, array_data(pose), 6 * sizeof(double));
    int64_t request_n = 6;
    if (part != Py_None) {
        memcpy(st->request_p + 6, array_data(part), 6 * sizeof(double));
        request_n = 12;
    }
    /* the bounds and the probe the KernelData cached last */
    if (hit) {
        lo = Py_NewRef(gate.lo);
        hi = Py_NewRef(gate.hi);
    } else {
        lo = dict_attr(cdict, ctx, s_t_min);
        hi = lo ? dict_attr(cdict, ctx, s_t_max) : NULL;
        PyObject *kdict = hi && cdict ? plain_dict(kd) : NULL;
        if (GATE_CACHE && kdict != NULL) { /* no Python ran since the reads: the tags are theirs */
            gate.cdict = cdict, gate.cversion = DICT_VERSION(cdict);
            gate.kdict = kdict, gate.kversion = DICT_VERSION(kdict);
            gate.robot = robot, gate.kd = kd, gate.state = state, gate.lo = lo, gate.hi = hi;
            gate.so_corners = mode == mode_is ? 1 : -1;
            gate.limits_none = limits_none(cdict);
        }
        Py_XDECREF(kdict);
    }
    long fixed;
    PyObject *bounds = hi ? find_bounds(st, kd, lo, hi, &fixed) : NULL;
    if (bounds == NULL) goto python;
    probe = mode == mode_bm ? st->default_probe : find_probe(st, kd, direction);
    if (probe == NULL) goto python;
    Py_INCREF(probe);
    double *probe_p = array_data(probe);
    int failed;
    int kept;
    rec = free_record(st, plan, kd, &failed, &kept);
    if (rec == NULL) {
        if (failed) goto fail;
        goto python;
    }
    PyObject *out = PyTuple_GET_ITEM(rec, 0);
    int point = PyObject_IsTrue(point_obj);
    if (point < 0) goto fail;
    cycle_fn fn = st->cycle;
    if (fn == NULL) goto python;
    int64_t code = fn(point ? 1 : 0, st->robot_p, st->robot_n, st->request_p, request_n,
                      array_data(bounds),
                      st->m, probe_p, (int64_t)mode, nu, (int64_t)gravity, (int64_t)fixed,
                      array_data(out), st->out_n, st->scratch_f_p, st->scratch_f_n,
                      st->scratch_i_p, st->scratch_i_n);
    *handled = 1;
    st->served++;
    if (code == code_ok) {
        result = ok_result(st, kept, ctx, kd, plan, rec, nu_obj, nu);
    } else {
        PyObject *code_obj = PyLong_FromLongLong(code), *mode_o = PyLong_FromLong(mode),
                 *nu_o = PyFloat_FromDouble(nu);
        if (code_obj && mode_o && nu_o) {
            PyObject *targs[11] = {robot, ctx, kd, plan, rec, code_obj, mode_o, nu_o, probe, lo, hi};
            result = PyObject_Vectorcall(tail, targs, 11, NULL);
        }
        Py_XDECREF(code_obj);
        Py_XDECREF(mode_o);
        Py_XDECREF(nu_o);
    }
    goto done;
python: /* not handled: the caller's Python entry does everything */
    PyErr_Clear();
    if (kd == NULL && ctx != NULL) {
        PyObject *dict = cdict != NULL ? cdict : plain_dict(ctx);
        kd = dict_attr(dict, ctx, s_kernel_data);
        if (dict != cdict) Py_XDECREF(dict);
    }
    release_for_python(kd);
    result = NULL;
    goto done;
fail:
    *handled = 1;
    result = NULL;
done:
    Py_XDECREF(cdict);
    Py_XDECREF(kd);
    Py_XDECREF(state);
    Py_XDECREF(plan);
    Py_XDECREF(lo);
    Py_XDECREF(hi);
    Py_XDECREF(probe);
    Py_XDECREF(rec);
    return result;
}

/* lean(robot, pose, wrench, external_wrench, controller_force, method, nu, direction, model,
 * ctx): distribute_lean's answer (the module doc) */
static PyObject *lean(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 10) {
        PyErr_SetString(PyExc_TypeError, "lean() takes 10 positional arguments");
        return NULL;
    }
    int handled;
    PyObject *result = lean_core(args, &handled);
    return handled ? result : call_fallback(args);
}


/* ---- the front door: solvers.tension.distribute ---------------------------------------- */
/* Front(python_distribute, finish, Distribution, (method, nu, direction, model) defaults): a
 * callable with the Python distribute's keyword form. A call of the control cycle's shape
 * (robot, pose and the keywords below) goes to lean_core; what it answers with a Distribution
 * is returned, a KernelOutcome goes to finish(robot, pose, outcome, **the same keywords)
 * (the full path, from the kernel's run), and every other call — another keyword, another
 * shape, a case lean_core does not take — to the Python distribute itself. */
#define N_KW 8
static PyObject *kw_names[N_KW]; /* wrench ... context, in lean()'s argument order from 2 */

typedef struct {
    PyObject_HEAD
    PyObject *python, *finish, *dist_type, *defaults[4], *dict;
    vectorcallfunc vectorcall;
} Front;

static PyObject *front_vectorcall(PyObject *callable, PyObject *const *args, size_t nargsf,
                                  PyObject *kwnames) {
    Front *self = (Front *)callable;
    Py_ssize_t nargs = PyVectorcall_NARGS(nargsf);
    Py_ssize_t nk = kwnames ? PyTuple_GET_SIZE(kwnames) : 0;
    if (nargs != 2 || !configured || nk > N_KW) goto python;
    PyObject *v[10] = {args[0],           args[1],           Py_None,           Py_None,
                       Py_None,           self->defaults[0], self->defaults[1], self->defaults[2],
                       self->defaults[3], Py_None};
    for (Py_ssize_t k = 0; k < nk; k++) {
        PyObject *name = PyTuple_GET_ITEM(kwnames, k);
        int slot = -1;
        for (int j = 0; j < N_KW && slot < 0; j++)
            if (name == kw_names[j]) slot = j;
        for (int j = 0; j < N_KW && slot < 0; j++)
            if (PyUnicode_Compare(name, kw_names[j]) == 0) slot = j;
        if (slot < 0) {
            PyErr_Clear();
            goto python;
        }
        v[2 + slot] = args[nargs + k];
    }
    if (v[9] == Py_None) goto python;
    int handled;
    PyObject *r = lean_core(v, &handled);
    if (!handled) goto python;
    if (r == NULL || PyObject_TypeCheck(r, (PyTypeObject *)self->dist_type)) return r;
    /* a KernelOutcome: the full path finishes from the kernel's run */
    PyObject *fargs[3 + N_KW];
    fargs[0] = args[0];
    fargs[1] = args[1];
    fargs[2] = r;
    for (Py_ssize_t k = 0; k < nk; k++) fargs[3 + k] = args[nargs + k];
    PyObject *answer = PyObject_Vectorcall(self->finish, fargs, 3, kwnames);
    Py_DECREF(r);
    return answer;
python:
    return PyObject_Vectorcall(self->python, args, nargsf, kwnames);
}

static int Front_init(Front *self, PyObject *args, PyObject *kw) {
    PyObject *py, *fin, *dt, *d0, *d1, *d2, *d3;
    if (!PyArg_ParseTuple(args, "OOO(OOOO)", &py, &fin, &dt, &d0, &d1, &d2, &d3)) return -1;
    if (!PyCallable_Check(py) || !PyCallable_Check(fin) || !PyType_Check(dt)) {
        PyErr_SetString(PyExc_TypeError, "Front(distribute, finish, Distribution, defaults)");
        return -1;
    }
    Py_XSETREF(self->python, Py_NewRef(py));
    Py_XSETREF(self->finish, Py_NewRef(fin));
    Py_XSETREF(self->dist_type, Py_NewRef(dt));
    PyObject *d[4] = {d0, d1, d2, d3};
    for (int k = 0; k < 4; k++) Py_XSETREF(self->defaults[k], Py_NewRef(d[k]));
    self->vectorcall = front_vectorcall;
    return 0;
}

static PyObject *Front_call(PyObject *self, PyObject *args, PyObject *kwargs) {
    return PyVectorcall_Call(self, args, kwargs);
}

static int Front_traverse(Front *self, visitproc visit, void *arg) {
    Py_VISIT(self->python);
    Py_VISIT(self->finish);
    Py_VISIT(self->dist_type);
    for (int k = 0; k < 4; k++) Py_VISIT(self->defaults[k]);
    Py_VISIT(self->dict);
    return 0;
}

static int Front_clear(Front *self) {
    Py_CLEAR(self->python);
    Py_CLEAR(self->finish);
    Py_CLEAR(self->dist_type);
    for (int k = 0; k < 4; k++) Py_CLEAR(self->defaults[k]);
    Py_CLEAR(self->dict);
    return 0;
}

static void Front_dealloc(Front *self) {
    PyObject_GC_UnTrack(self);
    Front_clear(self);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* pickled by name, as a module-level function is */
static PyObject *Front_reduce(PyObject *self, PyObject *unused) {
    return PyObject_GetAttrString(self, "__qualname__");
}

static PyMethodDef Front_methods[] = {
    {"__reduce__", Front_reduce, METH_NOARGS, "pickled by its qualified name"},
    {NULL, NULL, 0, NULL}};

static PyGetSetDef Front_getset[] = {
    {"__dict__", PyObject_GenericGetDict, PyObject_GenericSetDict, NULL, NULL},
    {NULL, NULL, NULL, NULL, NULL}};

static PyTypeObject FrontType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "solvers.tension.kernel._entry.Front",
    .tp_basicsize = sizeof(Front),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC | Py_TPFLAGS_HAVE_VECTORCALL,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Front_init,
    .tp_traverse = (traverseproc)Front_traverse,
    .tp_clear = (inquiry)Front_clear,
    .tp_dealloc = (destructor)Front_dealloc,
    .tp_call = Front_call,
    .tp_vectorcall_offset = offsetof(Front, vectorcall),
    .tp_dictoffset = offsetof(Front, dict),
    .tp_methods = Front_methods,
    .tp_getset = Front_getset,
};

/* ---- the stream's solver: StreamSolver.solve ------------------------------------------- */
/* StreamFront(solver_python_solve, answer, robot, ctx, kd, StreamResult, replies): the
 * callable a StreamSolver puts in front of its Python solve. prepare(method, nu, direction,
 * model, plan, nu_value, probe) sets what the stream's arguments decide (StreamSolver._prepare);
 * a call solve(pose, external_wrench, controller_force, method, nu, direction, model) with
 * those same objects, list / tuple pose and wrench of 6 numbers and no controller force runs
 * the kernel here (the rules of StreamSolver.solve) and, when its code is OK, builds the
 * StreamResult; another code goes to answer(rec, code, pose, wrench, None, plan, nu_value,
 * direction, model); every other call to the Python solve. replies: (status, feasible,
 * action, diagnostic) by verdict code. */
typedef struct {
    PyObject_HEAD
    vectorcallfunc vectorcall;
    PyObject *python, *answer, *robot, *ctx, *kd, *result_type, *replies;
    PyObject *p_method, *p_nu, *p_direction, *p_model, *plan, *probe;
    double nu_f;
    /* the last reply built, refilled by the next when nothing else holds it (stream_ok);
     * reuse: the reply type has no instance dict and no weak references */
    PyObject *kept;
    int reuse;
} StreamFront;

/* a list or tuple of 6 exact floats / ints into dst; 0 if it is not one */
static int six_numbers(PyObject *seq, double *dst) {
    PyObject **items;
    if (PyList_CheckExact(seq)) {
        if (PyList_GET_SIZE(seq) != 6) return 0;
        items = ((PyListObject *)seq)->ob_item;
    } else if (PyTuple_CheckExact(seq)) {
        if (PyTuple_GET_SIZE(seq) != 6) return 0;
        items = ((PyTupleObject *)seq)->ob_item;
    } else {
        return 0;
    }
    for (int k = 0; k < 6; k++) {
        PyObject *x = items[k];
        if (PyFloat_CheckExact(x)) {
            dst[k] = PyFloat_AS_DOUBLE(x);
        } else if (PyLong_CheckExact(x)) {
            dst[k] = PyLong_AsDouble(x);
            if (dst[k] == -1.0 && PyErr_Occurred()) {
                PyErr_Clear();
                return 0;
            }
        } else {
            return 0;
        }
    }
    return 1;
}

static PyObject *float_list(const double *x, Py_ssize_t n) {
    PyObject *list = PyList_New(n);
    if (list == NULL) return NULL;
    for (Py_ssize_t k = 0; k < n; k++) {
        PyObject *v = PyFloat_FromDouble(x[k]);
        if (v == NULL) {
            Py_DECREF(list);
            return NULL;
        }
        PyList_SET_ITEM(list, k, v);
    }
    return list;
}

/* *item (a reply's list field, owned by the reply) set to the n numbers x: the list refilled
 * in place when only the reply holds it (its numbers too when only it holds them) */
static int fill_list(PyObject **item, const double *x, Py_ssize_t n) {
    PyObject *list = *item;
    if (list == NULL || !PyList_CheckExact(list) || Py_REFCNT(list) != 1 ||
        PyList_GET_SIZE(list) != n) {
        PyObject *fresh = float_list(x, n);
        if (fresh == NULL) return -1;
        *item = fresh;
        Py_XDECREF(list);
        return 0;
    }
    PyObject **v = ((PyListObject *)list)->ob_item;
    for (Py_ssize_t k = 0; k < n; k++) {
        if (PyFloat_CheckExact(v[k]) && Py_REFCNT(v[k]) == 1) {
            ((PyFloatObject *)v[k])->ob_fval = x[k];
        } else {
            PyObject *f = PyFloat_FromDouble(x[k]);
            if (f == NULL) return -1;
            Py_SETREF(v[k], f);
        }
    }
    return 0;
}

static void set_item(PyObject **item, PyObject *value) {
    if (*item != value) Py_XSETREF(*item, Py_NewRef(value));
}

/* the kept reply r (nobody else holds it) refilled: lists at 0, 1 (command) or 5 (diagnostic) */
static int stream_refill(PyObject *r, PyObject *reply, const double *h, int64_t m, int64_t t_at,
                         int64_t q_at) {
    PyObject **items = ((PyTupleObject *)r)->ob_item;
    PyObject *feasible = PyTuple_GET_ITEM(reply, 1), *diagnostic = PyTuple_GET_ITEM(reply, 3);
    if (feasible == Py_True) {
        if (fill_list(&items[0], h + t_at, m) < 0 || fill_list(&items[1], h + q_at, m) < 0)
            return -1;
        set_item(&items[5], Py_None);
    } else {
        set_item(&items[0], Py_None);
        set_item(&items[1], Py_None);
        if (diagnostic == Py_True) {
            if (fill_list(&items[5], h + t_at, m) < 0) return -1;
        } else {
            set_item(&items[5], Py_None);
        }
    }
    set_item(&items[2], PyTuple_GET_ITEM(reply, 0));
    set_item(&items[3], feasible);
    set_item(&items[4], PyTuple_GET_ITEM(reply, 2));
    return 0;
}

/* the StreamResult of an OK run into rec (a new reference) */
static PyObject *stream_ok(StreamFront *self, PyObject *rec, const double *h, int64_t m,
                           int64_t t_at, int64_t q_at) {
    Py_ssize_t v = (Py_ssize_t)h[o_verdict];
    if (v < 0 || v >= PyTuple_GET_SIZE(self->replies)) return NULL;
    PyObject *reply = PyTuple_GET_ITEM(self->replies, v);
    PyObject *status = PyTuple_GET_ITEM(reply, 0), *feasible = PyTuple_GET_ITEM(reply, 1),
             *action = PyTuple_GET_ITEM(reply, 2), *diagnostic = PyTuple_GET_ITEM(reply, 3);
    PyObject *items[6] = {NULL, NULL, status, feasible, action, NULL};
    if (feasible == Py_True && set_attr(self->ctx, s_previous, PyTuple_GET_ITEM(rec, 1)) < 0)
        return NULL;
    PyTypeObject *type = (PyTypeObject *)self->result_type;
    PyObject *kept = self->kept;
    if (kept != NULL && Py_REFCNT(kept) == 1 && Py_TYPE(kept) == type &&
        PyTuple_GET_SIZE(kept) == 6) {
        if (stream_refill(kept, reply, h, m, t_at, q_at) < 0) return NULL;
        return Py_NewRef(kept);
    }
    if (feasible == Py_True) {
        items[0] = float_list(h + t_at, m);
        items[1] = items[0] ? float_list(h + q_at, m) : NULL;
        if (items[1] == NULL) {
            Py_XDECREF(items[0]);
            return NULL;
        }
    } else if (diagnostic == Py_True) {
        items[5] = float_list(h + t_at, m);
        if (items[5] == NULL) return NULL;
    }
    PyObject *r = type->tp_alloc(type, 6);
    if (r == NULL) {
        Py_XDECREF(items[0]);
        Py_XDECREF(items[1]);
        Py_XDECREF(items[5]);
        return NULL;
    }
    for (int k = 0; k < 6; k++)
        PyTuple_SET_ITEM(r, k, items[k] ? (k == 0 || k == 1 || k == 5 ? items[k] : Py_NewRef(items[k]))
                                        : Py_NewRef(Py_None));
    if (self->reuse) Py_XSETREF(self->kept, Py_NewRef(r));
    return r;
}

static PyObject *stream_vectorcall(PyObject *callable, PyObject *const *args, size_t nargsf,
                                   PyObject *kwnames) {
    StreamFront *self = (StreamFront *)callable;
    Py_ssize_t nargs = PyVectorcall_NARGS(nargsf);
    PyObject *cdict = NULL, *state = NULL, *lo = NULL, *hi = NULL, *rec = NULL, *result = NULL;
    if (!configured || kwnames != NULL || nargs != 7 || self->plan == NULL) goto python;
    PyObject *pose = args[0], *wrench = args[1];
    if (args[2] != Py_None || args[3] != self->p_method || args[4] != self->p_nu ||
        args[5] != self->p_direction || args[6] != self->p_model)
        goto python;
    PyObject *ctx = self->ctx, *kd = self->kd, *plan = self->plan;
    cdict = plain_dict(ctx);
    if (!context_serves(cdict, ctx, self->robot)) goto python;
    long mode = PyLong_AsLong(PyTuple_GET_ITEM(plan, 1));
    if (mode == -1 && PyErr_Occurred()) goto python;
    if (mode == mode_is && !(self->nu_f >= 0.0 && self->nu_f < 1.0)) goto python;
    state = get_attr(kd, s_c_entry);
    if (state == NULL || Py_TYPE(state) != &StateType) goto python;
    State *st = (State *)state;
    double request[12];
    if (!six_numbers(pose, request) || !six_numbers(wrench, request + 6)) goto python;
    lo = dict_attr(cdict, ctx, s_t_min);
    hi = lo ? dict_attr(cdict, ctx, s_t_max) : NULL;
    long fixed;
    PyObject *bounds = hi ? find_bounds(st, kd, lo, hi, &fixed) : NULL;
    if (bounds == NULL || !own_array(self->probe) || array_size(self->probe) != 12) goto python;
    int failed;
    rec = free_record(st, plan, kd, &failed, NULL);
    if (rec == NULL) {
        if (failed) goto fail;
        goto python;
    }
    PyObject *out = PyTuple_GET_ITEM(rec, 0);
    int point = PyObject_IsTrue(PyTuple_GET_ITEM(plan, 2));
    if (point < 0) goto fail;
    cycle_fn fn = st->cycle;
    if (fn == NULL) goto python;
    memcpy(st->request_p, request, sizeof(request));
    double *o = array_data(out);
    int64_t code = fn(point ? 1 : 0, st->robot_p, st->robot_n, st->request_p, 12,
                      array_data(bounds), st->m,
                      array_data(self->probe), (int64_t)mode, self->nu_f, 1, (int64_t)fixed, o,
                      st->out_n, st->scratch_f_p, st->scratch_f_n, st->scratch_i_p,
                      st->scratch_i_n);
    st->served++;
    if (code == code_ok) {
        /* the tensions and torques views' offsets in the record */
        ArrayFields *tv = (ArrayFields *)PyTuple_GET_ITEM(rec, 1);
        ArrayFields *qv = (ArrayFields *)PyTuple_GET_ITEM(rec, 2);
        result = stream_ok(self, rec, o, st->m, (double *)tv->data - o, (double *)qv->data - o);
    } else {
        PyObject *code_obj = PyLong_FromLongLong(code), *nu_o = PyFloat_FromDouble(self->nu_f);
        if (code_obj && nu_o) {
            PyObject *targs[9] = {rec,     code_obj, pose,   wrench,        Py_None,
                                  plan,    nu_o,     args[5], args[6]};
            result = PyObject_Vectorcall(self->answer, targs, 9, NULL);
        }
        Py_XDECREF(code_obj);
        Py_XDECREF(nu_o);
    }
    goto done;
python:
    PyErr_Clear();
    release_for_python(self->kd);
    result = PyObject_Vectorcall(self->python, args, nargsf, kwnames);
    goto done;
fail:
    result = NULL;
done:
    Py_XDECREF(cdict);
    Py_XDECREF(state);
    Py_XDECREF(lo);
    Py_XDECREF(hi);
    Py_XDECREF(rec);
    return result;
}

static int StreamFront_init(StreamFront *self, PyObject *args, PyObject *kw) {
    PyObject *py, *ans, *robot, *ctx, *kd, *rt, *replies;
    if (!PyArg_ParseTuple(args, "OOOOOOO", &py, &ans, &robot, &ctx, &kd, &rt, &replies))
        return -1;
    if (!PyType_Check(rt) || !PyType_IsSubtype((PyTypeObject *)rt, &PyTuple_Type) ||
        !PyTuple_Check(replies)) {
        PyErr_SetString(PyExc_TypeError, "StreamFront(solve, answer, robot, ctx, kd, "
                                         "StreamResult, replies)");
        return -1;
    }
    for (Py_ssize_t k = 0; k < PyTuple_GET_SIZE(replies); k++) {
        PyObject *r = PyTuple_GET_ITEM(replies, k);
        if (!PyTuple_Check(r) || PyTuple_GET_SIZE(r) != 4 || !PyBool_Check(PyTuple_GET_ITEM(r, 1)) ||
            !PyBool_Check(PyTuple_GET_ITEM(r, 3))) {
            PyErr_SetString(PyExc_TypeError, "replies: (status, feasible, action, diagnostic)");
            return -1;
        }
    }
    Py_XSETREF(self->python, Py_NewRef(py));
    Py_XSETREF(self->answer, Py_NewRef(ans));
    Py_XSETREF(self->robot, Py_NewRef(robot));
    Py_XSETREF(self->ctx, Py_NewRef(ctx));
    Py_XSETREF(self->kd, Py_NewRef(kd));
    Py_XSETREF(self->result_type, Py_NewRef(rt));
    Py_XSETREF(self->replies, Py_NewRef(replies));
    Py_CLEAR(self->kept);
    PyTypeObject *t = (PyTypeObject *)rt;
    self->reuse = t->tp_dictoffset == 0 && t->tp_weaklistoffset == 0;
    self->vectorcall = stream_vectorcall;
    return 0;
}

/* prepare(method, nu, direction, model, plan, nu_value, probe); prepare(None): forget */
static PyObject *StreamFront_prepare(StreamFront *self, PyObject *args) {
    PyObject *me = Py_None, *nu = Py_None, *di = Py_None, *mo = Py_None, *plan = Py_None,
             *probe = Py_None;
    double nu_f = 0.0;
    if (!PyArg_ParseTuple(args, "O|OOOOdO", &me, &nu, &di, &mo, &plan, &nu_f, &probe))
        return NULL;
    if (me == Py_None || plan == Py_None) {
        Py_CLEAR(self->plan);
        Py_RETURN_NONE;
    }
    if (!PyTuple_Check(plan) || PyTuple_GET_SIZE(plan) < 4 || !own_array(probe)) {
        PyErr_SetString(PyExc_TypeError, "prepare(method, nu, direction, model, plan, nu, probe)");
        return NULL;
    }
    Py_XSETREF(self->p_method, Py_NewRef(me));
    Py_XSETREF(self->p_nu, Py_NewRef(nu));
    Py_XSETREF(self->p_direction, Py_NewRef(di));
    Py_XSETREF(self->p_model, Py_NewRef(mo));
    Py_XSETREF(self->probe, Py_NewRef(probe));
    self->nu_f = nu_f;
    Py_XSETREF(self->plan, Py_NewRef(plan));
    Py_RETURN_NONE;
}

static PyObject *StreamFront_call(PyObject *self, PyObject *args, PyObject *kwargs) {
    return PyVectorcall_Call(self, args, kwargs);
}

#define SF_FIELDS(X)                                                                          \
    X(python) X(answer) X(robot) X(ctx) X(kd) X(result_type) X(replies) X(p_method) X(p_nu)   \
        X(p_direction) X(p_model) X(plan) X(probe) X(kept)

static int StreamFront_traverse(StreamFront *self, visitproc visit, void *arg) {
#define V(f) Py_VISIT(self->f);
    SF_FIELDS(V)
#undef V
    return 0;
}

static int StreamFront_clear(StreamFront *self) {
#define C(f) Py_CLEAR(self->f);
    SF_FIELDS(C)
#undef C
    return 0;
}

static void StreamFront_dealloc(StreamFront *self) {
    PyObject_GC_UnTrack(self);
    StreamFront_clear(self);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyMethodDef StreamFront_methods[] = {
    {"prepare", (PyCFunction)StreamFront_prepare, METH_VARARGS,
     "prepare(method, nu, direction, model, plan, nu_value, probe) or prepare(None)"},
    {NULL, NULL, 0, NULL}};

static PyTypeObject StreamFrontType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "solvers.tension.kernel._entry.StreamFront",
    .tp_basicsize = sizeof(StreamFront),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC | Py_TPFLAGS_HAVE_VECTORCALL,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)StreamFront_init,
    .tp_traverse = (traverseproc)StreamFront_traverse,
    .tp_clear = (inquiry)StreamFront_clear,
    .tp_dealloc = (destructor)StreamFront_dealloc,
    .tp_call = StreamFront_call,
    .tp_vectorcall_offset = offsetof(StreamFront, vectorcall),
    .tp_methods = StreamFront_methods,
};

static PyObject *intern(const char *s) { return PyUnicode_InternFromString(s); }

/* configure(ndarray, float64 dtype, distribute_lean, lean_tail, take_record,
 * KernelDistribution, verdicts ((status, action, applies) by code), field names (10), header offsets (verdict, residual, scale,
 * margin_min, margin_max), (MODE_BM, MODE_IS, OK), (free record count, free view count),
 * (DistributionContext, KernelData) or None each: the plain types) */
static PyObject *configure(PyObject *module, PyObject *args) {
    PyObject *nd, *f8, *fb, *tl, *tr, *rt, *vd, *names, *p0, *p1;
    long ov, orr, os, omn, omx, mbm, mis, cok;
    Py_ssize_t rf, vf;
    if (!PyArg_ParseTuple(args, "OOOOOOOO(lllll)(lll)(nn)(OO)", &nd, &f8, &fb, &tl, &tr, &rt,
                          &vd, &names, &ov, &orr, &os, &omn, &omx, &mbm, &mis, &cok, &rf, &vf,
                          &p0, &p1))
        return NULL;
    if (!PyType_Check(nd) || !PyType_Check(rt) || !PyTuple_Check(vd) || !PyTuple_Check(names) ||
        PyTuple_GET_SIZE(names) != 10) {
        PyErr_SetString(PyExc_TypeError, "configure(): bad arguments");
        return NULL;
    }
    for (Py_ssize_t k = 0; k < PyTuple_GET_SIZE(vd); k++) {
        PyObject *pair = PyTuple_GET_ITEM(vd, k);
        if (!PyTuple_Check(pair) || PyTuple_GET_SIZE(pair) != 3 ||
            !PyBool_Check(PyTuple_GET_ITEM(pair, 2))) {
            PyErr_SetString(PyExc_TypeError,
                            "configure(): verdicts are (status, action, applies) triples");
            return NULL;
        }
    }
    for (int k = 0; k < 10; k++) {
        PyObject *name = PyTuple_GET_ITEM(names, k);
        if (!PyUnicode_Check(name)) {
            PyErr_SetString(PyExc_TypeError, "configure(): field names are strings");
            return NULL;
        }
        Py_INCREF(name);
        PyUnicode_InternInPlace(&name);
        Py_XSETREF(field_names[k], name);
    }
    Py_XSETREF(ndarray_type, (PyTypeObject *)Py_NewRef(nd));
    Py_XSETREF(f8_descr, Py_NewRef(f8));
    Py_XSETREF(fallback, Py_NewRef(fb));
    Py_XSETREF(tail, Py_NewRef(tl));
    Py_XSETREF(take_record, Py_NewRef(tr));
    Py_XSETREF(result_type, (PyTypeObject *)Py_NewRef(rt));
    Py_XSETREF(verdicts, Py_NewRef(vd));
    o_verdict = ov, o_residual = orr, o_scale = os, o_margin_min = omn, o_margin_max = omx;
    mode_bm = mbm, mode_is = mis, code_ok = cok;
    rec_free = rf, view_free = vf;
    PyObject *plain[2] = {p0, p1};
    for (int k = 0; k < 2; k++) {
        Py_XDECREF(plain_types[k]);
        plain_types[k] = PyType_Check(plain[k]) ? (PyTypeObject *)Py_NewRef(plain[k]) : NULL;
    }
    configured = 1;
    reuse_on = result_layout(result_type);
    Py_RETURN_NONE;
}

/* probe_array(a) -> (data address, nd, shape, is float64, flags) as this module reads them */
static PyObject *probe_array(PyObject *module, PyObject *a) {
    if (ndarray_type == NULL || Py_TYPE(a) != ndarray_type) {
        PyErr_SetString(PyExc_TypeError, "an ndarray (after configure())");
        return NULL;
    }
    ArrayFields *f = (ArrayFields *)a;
    PyObject *shape = PyTuple_New(f->nd);
    if (shape == NULL) return NULL;
    for (int k = 0; k < f->nd; k++) PyTuple_SET_ITEM(shape, k, PyLong_FromSsize_t(f->dimensions[k]));
    return Py_BuildValue("(KiNOi)", (unsigned long long)(uintptr_t)f->data, f->nd, shape,
                         f->descr == f8_descr ? Py_True : Py_False, f->flags);
}

/* refcounts(record) -> the Py_REFCNT of its first four items, as lean() reads them */
static PyObject *refcounts(PyObject *module, PyObject *rec) {
    if (!PyTuple_Check(rec) || PyTuple_GET_SIZE(rec) < 4) {
        PyErr_SetString(PyExc_TypeError, "an output record (a tuple of ≥ 4)");
        return NULL;
    }
    return Py_BuildValue("(nnnn)", Py_REFCNT(PyTuple_GET_ITEM(rec, 0)),
                         Py_REFCNT(PyTuple_GET_ITEM(rec, 1)), Py_REFCNT(PyTuple_GET_ITEM(rec, 2)),
                         Py_REFCNT(PyTuple_GET_ITEM(rec, 3)));
}

/* reuses() -> whether results are reused (result_layout found the layout it reads) */
static PyObject *reuses(PyObject *module, PyObject *unused) { return PyBool_FromLong(reuse_on); }

static PyMethodDef methods[] = {
    {"reuses", reuses, METH_NOARGS, "reuses(): the C entry refills results nobody holds"},
    {"lean", (PyCFunction)(void (*)(void))lean, METH_FASTCALL,
     "lean(robot, pose, wrench, external_wrench, controller_force, method, nu, direction, "
     "model, ctx): distribute_lean's answer (the module doc)"},
    {"configure", configure, METH_VARARGS, "configure(...): set once by kernel.lean"},
    {"probe_array", probe_array, METH_O, "probe_array(a): what lean() reads of an ndarray"},
    {"refcounts", refcounts, METH_O, "refcounts(record): the counts lean() compares"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, "_entry",
    "The control cycle's entry in C (solvers.tension.kernel.lean)", -1, methods};

PyMODINIT_FUNC PyInit__entry(void) {
    if (PyType_Ready(&StateType) < 0) return NULL;
    PyObject *m = PyModule_Create(&module_def);
    if (m == NULL) return NULL;
    if (PyType_Ready(&FrontType) < 0 || PyType_Ready(&StreamFrontType) < 0 ||
        PyModule_AddObjectRef(m, "StreamFront", (PyObject *)&StreamFrontType) < 0 ||
        PyModule_AddObjectRef(m, "Front", (PyObject *)&FrontType) < 0 ||
        PyModule_AddObjectRef(m, "State", (PyObject *)&StateType) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    if (!(s_robot = intern("robot")) || !(s_use_kernel = intern("use_kernel")) ||
        !(s_kernel_data = intern("kernel_data")) || !(s_c_entry = intern("c_entry")) ||
        !(s_plans = intern("plans")) || !(s_so_form = intern("so_form")) ||
        !(s_previous = intern("previous")) || !(s_max_step = intern("max_step")) ||
        !(s_max_deviation = intern("max_deviation")) || !(s_t_min = intern("t_min")) ||
        !(s_t_max = intern("t_max")) || !(s_bounds = intern("_bounds")) ||
        !(s_last_dir = intern("_last_dir")) || !(s_last_probe = intern("_last_probe")) ||
        !(s_record = intern("_record")) || !(corners = intern("corners")) ||
        !(s_message = intern("message")) || !(empty_str = PyUnicode_FromString("")) ||
        !(empty_args = PyTuple_New(0))) {
        Py_DECREF(m);
        return NULL;
    }
    const char *kws[N_KW] = {"wrench", "external_wrench", "controller_force", "method",
                             "nu",     "direction",       "model",            "context"};
    for (int k = 0; k < N_KW; k++) {
        if (!(kw_names[k] = intern(kws[k]))) {
            Py_DECREF(m);
            return NULL;
        }
    }
    return m;
}
