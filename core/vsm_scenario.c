/* vsm_scenario: reading and validating a scenario file (JSON, parsed with cJSON).
 *
 * The whole file is checked before anything is stored: types, ranges, the step grid (t_end,
 * output_interval and every disturbance time must be whole multiples of dt within 1e-9
 * relative), node ids, the coupling graph and the power balance. The first rule broken, in
 * file order, is reported as one line "<label>: <field path> <rule> (got <value>)", and the
 * output struct is left zeroed. Unknown and duplicate keys are refused everywhere, with a
 * suggestion when the key looks like a misspelt known one. See vsm_scenario.h for the schema.
 *
 * Sections are checked in this order: the header scalars (an omega_ref schedule among them,
 * as it needs only dt and t_end), nodes, coupling, disturbances, delay (its links need the
 * nodes and the coupling graph). The power balance is the plan's (vsm_plan_build: it needs the
 * equilibrium solver once lines have losses). */
#include "vsm_scenario.h"

#include "vsm_file.h"
#include "vsm_law.h"

#include <cjson/cJSON.h>
#include <ctype.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_status.h"

#if defined(__GNUC__)
#define VSM_PRINTF(a, b) __attribute__((format(printf, a, b)))
#else
#define VSM_PRINTF(a, b)
#endif

#define VSM_SCN_MAX_FILE (16u * 1024u * 1024u) /* largest scenario file read, bytes */
#define VSM_SCN_GRID_TOL 1e-9                  /* relative tolerance of the step grid */
#define VSM_SCN_HALF_PI 1.57079632679489661923  /* largest |phi| (excluded), rad */
#define VSM_SCN_ID_MAX 4294967295.0            /* largest node id (UINT32_MAX) */
#define VSM_SCN_SEED_MAX 9007199254740992.0    /* largest delay seed (2^53, exact in a double) */
#if LONG_MAX > 1000000000000000L
#define VSM_SCN_MAX_STEPS 1e15 /* most steps t_end / dt (exact in a double and in a long) */
#else
#define VSM_SCN_MAX_STEPS ((double)LONG_MAX)
#endif

_Static_assert(UINT_MAX >= UINT32_MAX, "node ids need a 32-bit unsigned");

typedef struct {
  const char *label; /* source name, first on every message */
  char *err;         /* message buffer, may be NULL */
  size_t errlen;
} vsm_scn_ctx;

typedef struct {
  unsigned id;
  size_t idx;
} vsm_scn_id_entry;

/* ------------------------------------------------------------------------------------------ */
/* Messages                                                                                   */

/* Writes "<label>: <message>" into the context's buffer, as one line, and returns VSM_EINVAL. */
static int VSM_PRINTF(2, 3) scn_fail(vsm_scn_ctx *c, const char *fmt, ...) {
  if (!c->err || c->errlen == 0)
    return VSM_EINVAL;
  int k = snprintf(c->err, c->errlen, "%s: ", c->label);
  if (k >= 0 && (size_t)k < c->errlen) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(c->err + k, c->errlen - (size_t)k, fmt, ap);
    va_end(ap);
  }
  /* One line whatever the label or the strings quoted in it contain. */
  for (char *p = c->err; *p; p++)
    if ((unsigned char)*p < 0x20 || *p == 0x7f)
      *p = '?';
  return VSM_EINVAL;
}

static int scn_nomem(vsm_scn_ctx *c) {
  scn_fail(c, "out of memory");
  return VSM_ENOMEM;
}

/* A number as the user most likely wrote it: the shortest %g form that reads back exactly. */
static const char *fmt_num(char buf[32], double v) {
  if (isnan(v))
    return "nan";
  if (isinf(v))
    return v > 0 ? "inf" : "-inf";
  for (int prec = 15; prec <= 17; prec++) {
    snprintf(buf, 32, "%.*g", prec, v);
    if (strtod(buf, NULL) == v)
      break;
  }
  return buf;
}

/* A string quoted and escaped for a one-line message, cut after 40 bytes. */
static const char *fmt_str(char buf[128], const char *s) {
  size_t o = 0, cap = 128;
  buf[o++] = '"';
  size_t n = 0;
  for (; *s && n < 40; s++, n++) {
    unsigned char ch = (unsigned char)*s;
    if (o + 8 >= cap)
      break;
    if (ch == '"' || ch == '\\') {
      buf[o++] = '\\';
      buf[o++] = (char)ch;
    } else if (ch == '\n') {
      buf[o++] = '\\';
      buf[o++] = 'n';
    } else if (ch == '\t') {
      buf[o++] = '\\';
      buf[o++] = 't';
    } else if (ch < 0x20 || ch == 0x7f) {
      o += (size_t)snprintf(buf + o, cap - o, "\\x%02x", ch);
    } else {
      buf[o++] = (char)ch;
    }
  }
  buf[o++] = '"';
  if (*s && o + 4 < cap) {
    memcpy(buf + o, "...", 3);
    o += 3;
  }
  buf[o] = '\0';
  return buf;
}

static const char *type_name(const cJSON *v) {
  if (cJSON_IsNumber(v))
    return "number";
  if (cJSON_IsString(v))
    return "string";
  if (cJSON_IsBool(v))
    return "boolean";
  if (cJSON_IsNull(v))
    return "null";
  if (cJSON_IsArray(v))
    return "array";
  if (cJSON_IsObject(v))
    return "object";
  return "invalid value";
}

/* Field path "where.key", or "key" at the top level. */
static void join_path(char *out, size_t cap, const char *where, const char *key) {
  if (where[0])
    snprintf(out, cap, "%s.%s", where, key);
  else
    snprintf(out, cap, "%s", key);
}

static int fail_missing(vsm_scn_ctx *c, const char *where, const char *key) {
  if (where[0])
    return scn_fail(c, "%s: missing required key \"%s\"", where, key);
  return scn_fail(c, "missing required key \"%s\"", key);
}

/* ------------------------------------------------------------------------------------------ */
/* Keys                                                                                       */

/* Edit distance of two short strings, ignoring case; SIZE_MAX when too long to bother. */
static size_t edit_distance(const char *a, const char *b) {
  size_t la = strlen(a), lb = strlen(b);
  if (la > 32 || lb > 32)
    return SIZE_MAX;
  size_t row[33];
  for (size_t j = 0; j <= lb; j++)
    row[j] = j;
  for (size_t i = 1; i <= la; i++) {
    size_t diag = row[0];
    row[0] = i;
    for (size_t j = 1; j <= lb; j++) {
      size_t up = row[j];
      int same = tolower((unsigned char)a[i - 1]) == tolower((unsigned char)b[j - 1]);
      size_t best = diag + (same ? 0 : 1);
      if (up + 1 < best)
        best = up + 1;
      if (row[j - 1] + 1 < best)
        best = row[j - 1] + 1;
      row[j] = best;
      diag = up;
    }
  }
  return row[lb];
}

/* Refuses keys of obj not in allowed[] (NULL-terminated) and keys given twice. */
static int check_keys(vsm_scn_ctx *c, const cJSON *obj, const char *where,
                      const char *const *allowed) {
  char in[96], q[128];
  if (where[0])
    snprintf(in, sizeof in, "in %s", where);
  else
    snprintf(in, sizeof in, "at top level");
  for (const cJSON *it = obj->child; it; it = it->next) {
    const char *key = it->string ? it->string : "";
    for (const cJSON *prev = obj->child; prev != it; prev = prev->next)
      if (prev->string && strcmp(prev->string, key) == 0)
        return scn_fail(c, "duplicate key %s %s", fmt_str(q, key), in);
    size_t k = 0;
    while (allowed[k] && strcmp(allowed[k], key) != 0)
      k++;
    if (allowed[k])
      continue;
    const char *best = NULL;
    size_t best_d = SIZE_MAX;
    for (k = 0; allowed[k]; k++) {
      size_t d = edit_distance(key, allowed[k]);
      if (d < best_d) {
        best_d = d;
        best = allowed[k];
      }
    }
    size_t limit = strlen(key) <= 3 ? 1 : 2;
    if (best && best_d <= limit)
      return scn_fail(c, "unknown key %s %s; did you mean \"%s\"?", fmt_str(q, key), in, best);
    return scn_fail(c, "unknown key %s %s", fmt_str(q, key), in);
  }
  return VSM_OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Typed members                                                                              */

/* A finite number at obj.key; *present tells whether the key was there (absent is no error). */
static int get_number(vsm_scn_ctx *c, const cJSON *obj, const char *where, const char *key,
                      double *out, bool *present) {
  char path[96], g[32];
  const cJSON *v = cJSON_GetObjectItemCaseSensitive(obj, key);
  *present = v != NULL;
  if (!v)
    return VSM_OK;
  join_path(path, sizeof path, where, key);
  if (!cJSON_IsNumber(v))
    return scn_fail(c, "%s must be a number (got %s)", path, type_name(v));
  if (isinf(v->valuedouble)) /* JSON has no infinity: a literal such as 1e400 overflowed */
    return scn_fail(c, "%s is out of range: a number beyond %s1.8e308 cannot be represented",
                    path, v->valuedouble > 0 ? "+" : "-");
  if (!isfinite(v->valuedouble))
    return scn_fail(c, "%s must be finite (got %s)", path, fmt_num(g, v->valuedouble));
  *out = v->valuedouble;
  return VSM_OK;
}

/* A required finite number. */
static int need_number(vsm_scn_ctx *c, const cJSON *obj, const char *where, const char *key,
                       double *out) {
  bool present;
  int rc = get_number(c, obj, where, key, out, &present);
  if (rc == VSM_OK && !present)
    return fail_missing(c, where, key);
  return rc;
}

static int get_bool(vsm_scn_ctx *c, const cJSON *obj, const char *where, const char *key,
                    bool *out, bool *present) {
  char path[96];
  const cJSON *v = cJSON_GetObjectItemCaseSensitive(obj, key);
  *present = v != NULL;
  if (!v)
    return VSM_OK;
  join_path(path, sizeof path, where, key);
  if (!cJSON_IsBool(v))
    return scn_fail(c, "%s must be a boolean (got %s)", path, type_name(v));
  *out = cJSON_IsTrue(v);
  return VSM_OK;
}

/* A required node id: an integer in [1, UINT32_MAX]. */
static int need_id(vsm_scn_ctx *c, const cJSON *obj, const char *where, const char *key,
                   unsigned *out) {
  char path[96], g[32];
  double v = 0.0;
  int rc = need_number(c, obj, where, key, &v);
  if (rc)
    return rc;
  join_path(path, sizeof path, where, key);
  if (v != floor(v) || v < 1.0)
    return scn_fail(c, "%s must be a positive integer (got %s)", path, fmt_num(g, v));
  if (v > VSM_SCN_ID_MAX)
    return scn_fail(c, "%s must be <= 4294967295 (got %s)", path, fmt_num(g, v));
  *out = (unsigned)v;
  return VSM_OK;
}

/* ------------------------------------------------------------------------------------------ */
/* The step grid                                                                              */

/* v / dt must be a whole number k within the grid tolerance, kmin <= k <= kmax. On error the
 * message names the nearest valid values. */
static int on_grid(vsm_scn_ctx *c, const char *path, double v, double dt, long kmin, long kmax,
                   long *k_out) {
  char g[32], d[32];
  double r = v / dt;
  double kr = nearbyint(r);
  bool whole = fabs(r - kr) <= VSM_SCN_GRID_TOL * fmax(1.0, fabs(r));
  if (whole && kr >= (double)kmin && kr <= (double)kmax) {
    *k_out = (long)kr;
    return VSM_OK;
  }
  double lo = floor(r), hi = ceil(r);
  if (lo < (double)kmin)
    lo = (double)kmin;
  if (hi > (double)kmax)
    hi = (double)kmax;
  if (hi < (double)kmin)
    hi = (double)kmin;
  if (lo > hi)
    lo = hi;
  if (lo == hi)
    return scn_fail(c, "%s must be a whole multiple of dt = %s (got %s); nearest valid value is "
                    "%.15g", path, fmt_num(d, dt), fmt_num(g, v), hi * dt);
  return scn_fail(c, "%s must be a whole multiple of dt = %s (got %s); nearest valid values are "
                  "%.15g and %.15g", path, fmt_num(d, dt), fmt_num(g, v), lo * dt, hi * dt);
}

/* ------------------------------------------------------------------------------------------ */
/* Node ids                                                                                   */

static int cmp_id_entry(const void *a, const void *b) {
  const vsm_scn_id_entry *x = a, *y = b;
  if (x->id != y->id)
    return x->id < y->id ? -1 : 1;
  return x->idx < y->idx ? -1 : (x->idx > y->idx ? 1 : 0);
}

/* Index of id in the sorted table, or -1. */
static long lookup_id(const vsm_scn_id_entry *tab, size_t n, unsigned id) {
  size_t lo = 0, hi = n;
  while (lo < hi) {
    size_t mid = lo + (hi - lo) / 2;
    if (tab[mid].id < id)
      lo = mid + 1;
    else
      hi = mid;
  }
  return lo < n && tab[lo].id == id ? (long)tab[lo].idx : -1;
}

/* ------------------------------------------------------------------------------------------ */
/* Sections                                                                                   */

static const char *const top_keys[] = {"name", "dt", "t_end", "output_interval", "controller",
                                       "omega_ref", "nodes", "coupling", "disturbances",
                                       "allow_imbalance", "delay", "coupling_mode", "exchange",
                                       NULL};
static const char *const node_keys[] = {"id", "type", "controller", "P", "Kp", "Ki", "tau", NULL}; /* and the law's */
static const char *const coupling_keys[] = {"all_to_all", "edges", "phi", NULL};
static const char *const edge_keys[] = {"i", "j", "K", "phi", NULL};
static const char *const dist_keys[] = {"t", "node", "dP", "balanced", NULL};
static const char *const delay_keys[] = {"coupling", "reference", "links", "jitter", "loss",
                                         "seed", NULL};
static const char *const link_keys[] = {"from", "to", "delay", NULL};
static const char *const ref_keys[] = {"t", "value", "ramp_to", "over", NULL};

/* Kp, Ki or tau: required under pi_washout; when present always checked, even if ignored. */
static int controller_gain(vsm_scn_ctx *c, const cJSON *o, const char *where, const char *key,
                           vsm_controller ctrl, bool strict, double *out) {
  char path[96], g[32];
  bool present;
  double v = 0.0;
  int rc = get_number(c, o, where, key, &v, &present);
  if (rc)
    return rc;
  join_path(path, sizeof path, where, key);
  if (!present) {
    if (ctrl == VSM_CTRL_PI_WASHOUT)
      return scn_fail(c, "%s is required when controller is \"pi_washout\"", path);
    return VSM_OK;
  }
  if (strict ? !(v > 0.0) : !(v >= 0.0))
    return scn_fail(c, "%s must be %s 0 (got %s)", path, strict ? ">" : ">=", fmt_num(g, v));
  if (ctrl == VSM_CTRL_PI_WASHOUT)
    *out = v;
  return VSM_OK;
}

/* A key that is a parameter of some law: which law's (the first), else NULL. */
static const vsm_law *law_of_key(const char *key) {
  for (int k = 0; k < VSM_N_LAWS; k++)
    for (const vsm_law_param *q = vsm_law_get((vsm_law_id)k)->params; q->key; q++)
      if (!strcmp(q->key, key))
        return vsm_law_get((vsm_law_id)k);
  return NULL;
}

static int parse_controller(vsm_scn_ctx *c, const cJSON *v, const char *path, vsm_controller *out) {
  char q[128];
  if (!cJSON_IsString(v) || !v->valuestring)
    return scn_fail(c, "%s must be a string (got %s)", path, type_name(v));
  if (strcmp(v->valuestring, "none") == 0)
    *out = VSM_CTRL_NONE;
  else if (strcmp(v->valuestring, "pi_washout") == 0)
    *out = VSM_CTRL_PI_WASHOUT;
  else
    return scn_fail(c, "%s must be \"none\" or \"pi_washout\" (got %s)", path,
                    fmt_str(q, v->valuestring));
  return VSM_OK;
}

static int parse_node(vsm_scn_ctx *c, const cJSON *o, size_t i, vsm_controller ctrl,
                      vsm_scn_node *nd) {
  char where[48], path[96], g[32], q[128];
  snprintf(where, sizeof where, "nodes[%zu]", i);
  if (!cJSON_IsObject(o))
    return scn_fail(c, "%s must be an object (got %s)", where, type_name(o));
  /* the law first: it says which keys the node takes */
  const cJSON *tv = cJSON_GetObjectItemCaseSensitive(o, "type");
  const vsm_law *law = &vsm_law_vsm;
  vsm_node_params *prm = &nd->prm;
  memset(prm, 0, sizeof *prm); /* VSM_LAW_VSM */
  if (tv) {
    join_path(path, sizeof path, where, "type");
    if (!cJSON_IsString(tv) || !tv->valuestring)
      return scn_fail(c, "%s must be a string (got %s)", path, type_name(tv));
    if (!(law = vsm_law_find(tv->valuestring, &prm->law)))
      return scn_fail(c, "%s must be \"vsm\", \"droop\", \"dvoc\" or \"sg\" (got %s)", path,
                      fmt_str(q, tv->valuestring));
  }
  const char *keys[24];
  size_t nk = 0;
  for (const char *const *k = node_keys; *k; k++)
    keys[nk++] = *k;
  for (const vsm_law_param *lp = law->params; lp->key && nk < 23; lp++)
    keys[nk++] = lp->key;
  keys[nk] = NULL;
  for (const cJSON *it = o->child; it; it = it->next) { /* another law's key: say whose */
    const char *const *k = keys;
    while (*k && (!it->string || strcmp(*k, it->string)))
      k++;
    const vsm_law *other = it->string && !*k ? law_of_key(it->string) : NULL;
    if (other) {
      char list[96] = "";
      size_t used = 0;
      for (const vsm_law_param *lp = law->params; lp->key && used + 16 < sizeof list; lp++)
        used += (size_t)snprintf(list + used, sizeof list - used, "%s%s", used ? ", " : "", lp->key);
      join_path(path, sizeof path, where, it->string);
      return scn_fail(c, "%s is not a parameter of type \"%s\" (a %s node takes %s)", path,
                      law->name, law->name, list);
    }
  }
  int rc = check_keys(c, o, where, keys);
  if (rc)
    return rc;
  if ((rc = need_id(c, o, where, "id", &nd->id)))
    return rc;
  for (const vsm_law_param *lp = law->params; lp->key; lp++) {
    double v = 0.0;
    bool present;
    if ((rc = get_number(c, o, where, lp->key, &v, &present)))
      return rc;
    join_path(path, sizeof path, where, lp->key);
    if (!present)
      return scn_fail(c, "%s: missing required key \"%s\" (a %s node takes it)", where, lp->key,
                      law->name);
    if (lp->strict ? !(v > 0.0) : !(v >= 0.0))
      return scn_fail(c, "%s must be %s 0 (got %s)", path, lp->strict ? ">" : ">=", fmt_num(g, v));
    memcpy((char *)prm + lp->offset, &v, sizeof v);
  }
  if (law == &vsm_law_dvoc && !isfinite(vsm_law_dvoc_gain(prm))) {
    join_path(path, sizeof path, where, "v_set");
    return scn_fail(c, "%s is too small: the gain eta / v_set^2 overflows (got %s)", path,
                    fmt_num(g, prm->v_set));
  }
  if ((rc = need_number(c, o, where, "P", &nd->P)))
    return rc;
  const cJSON *cv = cJSON_GetObjectItemCaseSensitive(o, "controller");
  if (cv) { /* this node's own controller instead of the scenario's */
    join_path(path, sizeof path, where, "controller");
    if ((rc = parse_controller(c, cv, path, &ctrl)))
      return rc;
  }
  prm->ctrl = ctrl;
  prm->tau = 1.0;
  if ((rc = controller_gain(c, o, where, "Kp", ctrl, false, &prm->Kp)))
    return rc;
  if ((rc = controller_gain(c, o, where, "Ki", ctrl, false, &prm->Ki)))
    return rc;
  return controller_gain(c, o, where, "tau", ctrl, true, &prm->tau);
}

/* nodes: fills s->n, s->nodes and the sorted id table *tab_out (caller frees). */
static int parse_nodes(vsm_scn_ctx *c, const cJSON *root, vsm_scenario *s,
                       vsm_scn_id_entry **tab_out) {
  const cJSON *arr = cJSON_GetObjectItemCaseSensitive(root, "nodes");
  if (!arr)
    return fail_missing(c, "", "nodes");
  if (!cJSON_IsArray(arr))
    return scn_fail(c, "nodes must be an array (got %s)", type_name(arr));
  size_t n = 0;
  for (const cJSON *it = arr->child; it; it = it->next)
    n++;
  if (n < 2)
    return scn_fail(c, "nodes must have at least 2 entries (got %zu)", n);
  s->nodes = calloc(n, sizeof *s->nodes);
  if (!s->nodes)
    return scn_nomem(c);
  s->n = n;
  size_t i = 0;
  for (const cJSON *it = arr->child; it; it = it->next, i++) {
    int rc = parse_node(c, it, i, s->controller, &s->nodes[i]);
    if (rc)
      return rc;
  }
  vsm_scn_id_entry *tab = malloc(n * sizeof *tab);
  if (!tab)
    return scn_nomem(c);
  *tab_out = tab;
  for (i = 0; i < n; i++) {
    tab[i].id = s->nodes[i].id;
    tab[i].idx = i;
  }
  qsort(tab, n, sizeof *tab, cmp_id_entry);
  /* The repeat met first in file order: the smallest index that is not first of its id. */
  size_t dup = SIZE_MAX, orig = 0;
  for (i = 1; i < n; i++)
    if (tab[i].id == tab[i - 1].id && tab[i - 1].id != (i >= 2 ? tab[i - 2].id : 0) &&
        tab[i].idx < dup) {
      dup = tab[i].idx;
      orig = tab[i - 1].idx;
    }
  if (dup != SIZE_MAX)
    return scn_fail(c, "nodes[%zu].id duplicates nodes[%zu].id (got %u)", dup, orig,
                    s->nodes[dup].id);
  return VSM_OK;
}

/* A node reference (edge end or disturbance target): a valid id naming an existing node. */
static int node_ref(vsm_scn_ctx *c, const cJSON *o, const char *where, const char *key,
                    const vsm_scn_id_entry *tab, size_t n, size_t *idx) {
  char path[96];
  unsigned id = 0;
  int rc = need_id(c, o, where, key, &id);
  if (rc)
    return rc;
  long k = lookup_id(tab, n, id);
  if (k < 0) {
    join_path(path, sizeof path, where, key);
    return scn_fail(c, "%s names unknown node %u", path, id);
  }
  *idx = (size_t)k;
  return VSM_OK;
}

/* Index of the first of edges[0 .. upto) joining nodes a and b (either orientation). */
static size_t first_edge_between(const cJSON *edges, size_t upto, unsigned a, unsigned b) {
  size_t k = 0;
  for (const cJSON *e = edges->child; e && k < upto; e = e->next, k++) {
    const cJSON *vi = cJSON_GetObjectItemCaseSensitive(e, "i");
    const cJSON *vj = cJSON_GetObjectItemCaseSensitive(e, "j");
    double x = vi->valuedouble, y = vj->valuedouble; /* validated already */
    if ((x == a && y == b) || (x == b && y == a))
      return k;
  }
  return upto;
}

/* An optional phase shift phi (rad) at obj.phi: finite, |phi| < pi/2 (a line's impedance
 * angle; beyond pi/2 the coupling would push the angles apart). Absent: 0. */
static int get_phi(vsm_scn_ctx *c, const cJSON *o, const char *where, double *phi) {
  char path[96], g[32];
  bool present;
  *phi = 0.0;
  int rc = get_number(c, o, where, "phi", phi, &present);
  if (rc || !present)
    return rc;
  if (!(fabs(*phi) < VSM_SCN_HALF_PI)) {
    join_path(path, sizeof path, where, "phi");
    return scn_fail(c, "%s must be in (-pi/2, pi/2) rad (got %s)", path, fmt_num(g, *phi));
  }
  return VSM_OK;
}

static int parse_coupling(vsm_scn_ctx *c, const cJSON *root, vsm_scenario *s,
                          const vsm_scn_id_entry *tab) {
  char g[32], where[64], path[96];
  const cJSON *cp = cJSON_GetObjectItemCaseSensitive(root, "coupling");
  if (!cp)
    return fail_missing(c, "", "coupling");
  if (!cJSON_IsObject(cp))
    return scn_fail(c, "coupling must be an object (got %s)", type_name(cp));
  int rc = check_keys(c, cp, "coupling", coupling_keys);
  if (rc)
    return rc;
  const cJSON *all = cJSON_GetObjectItemCaseSensitive(cp, "all_to_all");
  const cJSON *edges = cJSON_GetObjectItemCaseSensitive(cp, "edges");
  if (!all == !edges)
    return scn_fail(c, "coupling must have exactly one of \"all_to_all\" or \"edges\" (got %s)",
                    all ? "both" : "neither");
  size_t n = s->n;
  if (n > SIZE_MAX / sizeof(double) / n)
    return scn_nomem(c);
  s->K = calloc(n * n, sizeof *s->K);
  s->phi = calloc(n * n, sizeof *s->phi);
  if (!s->K || !s->phi)
    return scn_nomem(c);
  if (all) {
    double K0 = 0.0, phi0 = 0.0;
    if ((rc = need_number(c, cp, "coupling", "all_to_all", &K0)))
      return rc;
    if (!(K0 > 0.0))
      return scn_fail(c, "coupling.all_to_all must be > 0 (got %s)", fmt_num(g, K0));
    if ((rc = get_phi(c, cp, "coupling", &phi0)))
      return rc;
    for (size_t i = 0; i < n; i++)
      for (size_t j = 0; j < n; j++) {
        s->K[i * n + j] = i == j ? 0.0 : K0;
        s->phi[i * n + j] = i == j ? 0.0 : phi0;
      }
    s->lossy = phi0 != 0.0;
    return VSM_OK;
  }
  if (cJSON_GetObjectItemCaseSensitive(cp, "phi"))
    return scn_fail(c, "coupling.phi is only allowed with \"all_to_all\" (give each edge its "
                    "own \"phi\")");
  if (!cJSON_IsArray(edges))
    return scn_fail(c, "coupling.edges must be an array (got %s)", type_name(edges));
  size_t k = 0;
  for (const cJSON *e = edges->child; e; e = e->next, k++) {
    snprintf(where, sizeof where, "coupling.edges[%zu]", k);
    if (!cJSON_IsObject(e))
      return scn_fail(c, "%s must be an object (got %s)", where, type_name(e));
    if ((rc = check_keys(c, e, where, edge_keys)))
      return rc;
    size_t a = 0, b = 0;
    double K = 0.0;
    if ((rc = node_ref(c, e, where, "i", tab, n, &a)))
      return rc;
    if ((rc = node_ref(c, e, where, "j", tab, n, &b)))
      return rc;
    if (a == b)
      return scn_fail(c, "%s is a self loop (i = j = %u)", where, s->nodes[a].id);
    if ((rc = need_number(c, e, where, "K", &K)))
      return rc;
    if (!(K > 0.0)) {
      join_path(path, sizeof path, where, "K");
      return scn_fail(c, "%s must be > 0 (got %s)", path, fmt_num(g, K));
    }
    if (s->K[a * n + b] != 0.0) {
      size_t first = first_edge_between(edges, k, s->nodes[a].id, s->nodes[b].id);
      return scn_fail(c, "%s duplicates coupling.edges[%zu] (edge between nodes %u and %u)",
                      where, first, s->nodes[a].id, s->nodes[b].id);
    }
    double phi = 0.0;
    if ((rc = get_phi(c, e, where, &phi)))
      return rc;
    s->K[a * n + b] = K;
    s->K[b * n + a] = K;
    s->phi[a * n + b] = phi;
    s->phi[b * n + a] = phi;
    if (phi != 0.0)
      s->lossy = true;
  }
  return VSM_OK;
}

typedef struct {
  long step;
  size_t k;
} vsm_scn_order;

static int cmp_order(const void *a, const void *b) {
  const vsm_scn_order *x = a, *y = b;
  if (x->step != y->step)
    return x->step < y->step ? -1 : 1;
  return x->k < y->k ? -1 : (x->k > y->k ? 1 : 0);
}

/* A required time at obj.key on the step grid, 0 <= t < t_end (disturbances, omega_ref). An
 * event at t_end would act on no RK4 step (the last one starts at t_end - dt) and yet count
 * in the metrics and the reference's final value, so it is refused, naming that last step. */
static int need_grid_time(vsm_scn_ctx *c, const cJSON *o, const char *where, const char *key,
                          const vsm_scenario *s, double *t, long *step) {
  char path[96], g[32], e[32], l[32];
  int rc = need_number(c, o, where, key, t);
  if (rc)
    return rc;
  join_path(path, sizeof path, where, key);
  if (!(*t >= 0.0))
    return scn_fail(c, "%s must be >= 0 (got %s)", path, fmt_num(g, *t));
  if (*t > s->t_end) {
    /* Allowed only when it is t_end up to the grid tolerance. */
    double r = *t / s->dt;
    if (!(fabs(r - (double)s->steps) <= VSM_SCN_GRID_TOL * fmax(1.0, r)))
      return scn_fail(c, "%s must be < t_end = %s (got %s)", path, fmt_num(e, s->t_end),
                      fmt_num(g, *t));
  }
  if ((rc = on_grid(c, path, *t, s->dt, 0, s->steps, step)))
    return rc;
  if (*step >= s->steps)
    return scn_fail(c,
                    "%s = %s is t_end: an event at the end of the run acts on nothing (the last "
                    "step at which an event still acts starts at t = %s)",
                    path, fmt_num(g, *t), fmt_num(l, (double)(s->steps - 1) * s->dt));
  return VSM_OK;
}

static int parse_disturbance(vsm_scn_ctx *c, const cJSON *o, size_t k, const vsm_scenario *s,
                             const vsm_scn_id_entry *tab, vsm_scn_disturbance *d) {
  char where[48];
  snprintf(where, sizeof where, "disturbances[%zu]", k);
  if (!cJSON_IsObject(o))
    return scn_fail(c, "%s must be an object (got %s)", where, type_name(o));
  int rc = check_keys(c, o, where, dist_keys);
  if (rc)
    return rc;
  if ((rc = need_grid_time(c, o, where, "t", s, &d->t, &d->step)))
    return rc;
  if ((rc = node_ref(c, o, where, "node", tab, s->n, &d->node)))
    return rc;
  if ((rc = need_number(c, o, where, "dP", &d->dP)))
    return rc;
  bool present;
  d->balanced = true;
  return get_bool(c, o, where, "balanced", &d->balanced, &present);
}

static int parse_disturbances(vsm_scn_ctx *c, const cJSON *root, vsm_scenario *s,
                              const vsm_scn_id_entry *tab) {
  const cJSON *arr = cJSON_GetObjectItemCaseSensitive(root, "disturbances");
  if (!arr)
    return VSM_OK;
  if (!cJSON_IsArray(arr))
    return scn_fail(c, "disturbances must be an array (got %s)", type_name(arr));
  size_t m = 0;
  for (const cJSON *it = arr->child; it; it = it->next)
    m++;
  if (m == 0)
    return VSM_OK;
  vsm_scn_disturbance *raw = calloc(m, sizeof *raw);
  vsm_scn_order *ord = calloc(m, sizeof *ord);
  s->dist = calloc(m, sizeof *s->dist);
  if (!raw || !ord || !s->dist) {
    free(raw);
    free(ord);
    return scn_nomem(c);
  }
  size_t k = 0;
  int rc = VSM_OK;
  for (const cJSON *it = arr->child; it; it = it->next, k++) {
    if ((rc = parse_disturbance(c, it, k, s, tab, &raw[k])))
      break;
    ord[k].step = raw[k].step;
    ord[k].k = k;
  }
  if (rc == VSM_OK) {
    qsort(ord, m, sizeof *ord, cmp_order); /* ties broken by file order: stable */
    for (k = 0; k < m; k++)
      s->dist[k] = raw[ord[k].k];
    s->n_dist = m;
  }
  free(raw);
  free(ord);
  return rc;
}

/* One item of an omega_ref schedule; prev is the item before it (NULL for the first). */
static int parse_ref_point(vsm_scn_ctx *c, const cJSON *o, const char *where,
                           const char *prev_where, const vsm_scenario *s,
                           const vsm_scn_ref_point *prev, vsm_scn_ref_point *r) {
  char path[96], g[32], e[32];
  if (!cJSON_IsObject(o))
    return scn_fail(c, "%s must be an object (got %s)", where, type_name(o));
  int rc = check_keys(c, o, where, ref_keys);
  if (rc)
    return rc;
  if ((rc = need_grid_time(c, o, where, "t", s, &r->t, &r->step)))
    return rc;
  if (prev) {
    if (r->step <= prev->step) {
      join_path(path, sizeof path, where, "t");
      return scn_fail(c, "%s must be greater than %s.t = %s (got %s)", path, prev_where,
                      fmt_num(e, prev->t), fmt_num(g, r->t));
    }
    /* The ramp before must be over by this item's t (in steps, within the grid tolerance). */
    if (prev->ramp) {
      double end = (double)prev->step + prev->over / s->dt;
      if (!(end <= (double)r->step + VSM_SCN_GRID_TOL * fmax(1.0, (double)r->step)))
        return scn_fail(c, "%s ramps until t = %.15g but %s starts at t = %s", prev_where,
                        prev->t + prev->over, where, fmt_num(g, r->t));
    }
  }
  const cJSON *value = cJSON_GetObjectItemCaseSensitive(o, "value");
  const cJSON *ramp_to = cJSON_GetObjectItemCaseSensitive(o, "ramp_to");
  const cJSON *over = cJSON_GetObjectItemCaseSensitive(o, "over");
  if (!value == !ramp_to)
    return scn_fail(c, "%s must have exactly one of \"value\" or \"ramp_to\" (got %s)", where,
                    value ? "both" : "neither");
  if (value) {
    if (over) {
      join_path(path, sizeof path, where, "over");
      return scn_fail(c, "%s is not allowed with \"value\"", path);
    }
    r->ramp = 0;
    r->over = 0.0;
    return need_number(c, o, where, "value", &r->value);
  }
  r->ramp = 1;
  if ((rc = need_number(c, o, where, "ramp_to", &r->value)))
    return rc;
  join_path(path, sizeof path, where, "over");
  if (!over)
    return scn_fail(c, "%s is required with \"ramp_to\"", path);
  if ((rc = need_number(c, o, where, "over", &r->over)))
    return rc;
  if (!(r->over > 0.0))
    return scn_fail(c, "%s must be > 0 (got %s)", path, fmt_num(g, r->over));
  return VSM_OK;
}

/* omega_ref: a number (constant reference) or a schedule, one object or a non-empty array of
 * objects in strictly increasing t. Needs dt, t_end and steps. */
static int parse_omega_ref(vsm_scn_ctx *c, const cJSON *root, vsm_scenario *s) {
  const cJSON *v = cJSON_GetObjectItemCaseSensitive(root, "omega_ref");
  s->omega_ref = 0.0;
  if (!v || cJSON_IsNumber(v)) {
    bool present;
    return get_number(c, root, "", "omega_ref", &s->omega_ref, &present);
  }
  if (cJSON_IsObject(v)) {
    s->ref = calloc(1, sizeof *s->ref);
    if (!s->ref)
      return scn_nomem(c);
    int rc = parse_ref_point(c, v, "omega_ref", NULL, s, NULL, &s->ref[0]);
    if (rc == VSM_OK)
      s->n_ref = 1;
    return rc;
  }
  if (!cJSON_IsArray(v))
    return scn_fail(c, "omega_ref must be a number, an object or an array (got %s)",
                    type_name(v));
  size_t m = 0;
  for (const cJSON *it = v->child; it; it = it->next)
    m++;
  if (m == 0)
    return scn_fail(c, "omega_ref must have at least 1 entry (got 0)");
  s->ref = calloc(m, sizeof *s->ref);
  if (!s->ref)
    return scn_nomem(c);
  char where[48], prev_where[48] = "";
  size_t k = 0;
  for (const cJSON *it = v->child; it; it = it->next, k++) {
    snprintf(where, sizeof where, "omega_ref[%zu]", k);
    int rc = parse_ref_point(c, it, where, prev_where, s, k ? &s->ref[k - 1] : NULL,
                             &s->ref[k]);
    if (rc)
      return rc;
    memcpy(prev_where, where, sizeof where);
  }
  s->n_ref = m;
  return VSM_OK;
}

/* A delay in seconds at obj.key: >= 0 and a whole multiple of dt (*present as get_number). */
static int get_delay_time(vsm_scn_ctx *c, const cJSON *o, const char *where, const char *key,
                          double dt, long run_steps, double *sec, long *steps, bool *present) {
  char path[96], g[32], g2[32];
  double v = 0.0;
  int rc = get_number(c, o, where, key, &v, present);
  if (rc || !*present)
    return rc;
  join_path(path, sizeof path, where, key);
  if (!(v >= 0.0))
    return scn_fail(c, "%s must be >= 0 (got %s)", path, fmt_num(g, v));
  const double max_steps = VSM_SCN_MAX_STEPS;
  if (!(v / dt <= max_steps))
    return scn_fail(c, "%s / dt must be at most %g steps (got %g)", path, max_steps, v / dt);
  if ((rc = on_grid(c, path, v, dt, 0, LONG_MAX, steps)))
    return rc;
  /* a delay longer than the run would only ever see the pre-t=0 history (and size the
   * history buffers by it) */
  if (*steps > run_steps)
    return scn_fail(c, "%s must not exceed t_end = %s (got %s)", path,
                    fmt_num(g, (double)run_steps * dt), fmt_num(g2, v));
  *sec = v;
  return VSM_OK;
}

static int parse_link(vsm_scn_ctx *c, const cJSON *o, size_t k, vsm_scenario *s,
                      const vsm_scn_id_entry *tab) {
  char where[48];
  vsm_scn_link_delay *l = &s->delay.links[k];
  snprintf(where, sizeof where, "delay.links[%zu]", k);
  if (!cJSON_IsObject(o))
    return scn_fail(c, "%s must be an object (got %s)", where, type_name(o));
  int rc = check_keys(c, o, where, link_keys);
  if (rc)
    return rc;
  if ((rc = node_ref(c, o, where, "from", tab, s->n, &l->from)))
    return rc;
  if ((rc = node_ref(c, o, where, "to", tab, s->n, &l->to)))
    return rc;
  unsigned a = s->nodes[l->from].id, b = s->nodes[l->to].id;
  if (l->from == l->to)
    return scn_fail(c, "%s is a self loop (from = to = %u)", where, a);
  if (s->K[l->from * s->n + l->to] == 0.0)
    return scn_fail(c, "%s names nodes %u and %u, which are not neighbours", where, a, b);
  bool present;
  if ((rc = get_delay_time(c, o, where, "delay", s->dt, s->steps, &l->delay, &l->steps, &present)))
    return rc;
  if (!present)
    return fail_missing(c, where, "delay");
  for (size_t p = 0; p < k; p++)
    if (s->delay.links[p].from == l->from && s->delay.links[p].to == l->to)
      return scn_fail(c, "%s duplicates delay.links[%zu] (link %u -> %u)", where, p, a, b);
  return VSM_OK;
}

/* delay (optional): the communication delay model. Needs nodes and the coupling matrix. */
static int parse_delay(vsm_scn_ctx *c, const cJSON *root, vsm_scenario *s,
                       const vsm_scn_id_entry *tab) {
  char g[32], g2[32];
  vsm_scn_delay *d = &s->delay;
  d->seed = 1;
  const cJSON *o = cJSON_GetObjectItemCaseSensitive(root, "delay");
  if (!o)
    return VSM_OK;
  if (!cJSON_IsObject(o))
    return scn_fail(c, "delay must be an object (got %s)", type_name(o));
  int rc = check_keys(c, o, "delay", delay_keys);
  if (rc)
    return rc;
  bool present;
  if ((rc = get_delay_time(c, o, "delay", "coupling", s->dt, s->steps, &d->coupling, &d->coupling_steps,
                           &present)))
    return rc;
  if ((rc = get_delay_time(c, o, "delay", "reference", s->dt, s->steps, &d->reference,
                           &d->reference_steps, &present)))
    return rc;

  const cJSON *links = cJSON_GetObjectItemCaseSensitive(o, "links");
  if (links) {
    if (!cJSON_IsArray(links))
      return scn_fail(c, "delay.links must be an array (got %s)", type_name(links));
    size_t m = 0;
    for (const cJSON *it = links->child; it; it = it->next)
      m++;
    if (m > 0) {
      d->links = calloc(m, sizeof *d->links);
      if (!d->links)
        return scn_nomem(c);
    }
    size_t k = 0;
    for (const cJSON *it = links->child; it; it = it->next, k++) {
      if ((rc = parse_link(c, it, k, s, tab)))
        return rc;
      d->n_links = k + 1;
    }
  }

  if ((rc = get_number(c, o, "delay", "jitter", &d->jitter, &present)))
    return rc;
  if (!(d->jitter >= 0.0))
    return scn_fail(c, "delay.jitter must be >= 0 (got %s)", fmt_num(g, d->jitter));
  const double max_steps = VSM_SCN_MAX_STEPS;
  if (!(d->jitter / s->dt <= max_steps))
    return scn_fail(c, "delay.jitter / dt must be at most %g steps (got %g)", max_steps,
                    d->jitter / s->dt);
  if (d->jitter > s->t_end)
    return scn_fail(c, "delay.jitter must not exceed t_end = %s (got %s)", fmt_num(g, s->t_end),
                    fmt_num(g2, d->jitter));
  if ((rc = get_number(c, o, "delay", "loss", &d->loss, &present)))
    return rc;
  if (!(d->loss >= 0.0 && d->loss < 1.0))
    return scn_fail(c, "delay.loss must be in [0, 1) (got %s)", fmt_num(g, d->loss));
  double seed = 1.0;
  if ((rc = get_number(c, o, "delay", "seed", &seed, &present)))
    return rc;
  if (seed != floor(seed) || seed < 0.0)
    return scn_fail(c, "delay.seed must be a non-negative integer (got %s)", fmt_num(g, seed));
  if (seed > VSM_SCN_SEED_MAX)
    return scn_fail(c, "delay.seed must be <= 9007199254740992 (got %s)", fmt_num(g, seed));
  d->seed = (unsigned long long)seed;
  return VSM_OK;
}

/* The top-level scalars: name, dt, t_end, output_interval, controller, omega_ref and
 * allow_imbalance. */
static int parse_header(vsm_scn_ctx *c, const cJSON *root, vsm_scenario *s) {
  char g[32], d[32], q[128];
  int rc;
  bool present;

  const cJSON *name = cJSON_GetObjectItemCaseSensitive(root, "name");
  if (!name)
    return fail_missing(c, "", "name");
  if (!cJSON_IsString(name) || !name->valuestring)
    return scn_fail(c, "name must be a string (got %s)", type_name(name));
  if (name->valuestring[0] == '\0')
    return scn_fail(c, "name must not be empty (got \"\")");
  size_t nl = strlen(name->valuestring);
  s->name = malloc(nl + 1);
  if (!s->name)
    return scn_nomem(c);
  memcpy(s->name, name->valuestring, nl + 1);

  if ((rc = need_number(c, root, "", "dt", &s->dt)))
    return rc;
  if (!(s->dt > 0.0))
    return scn_fail(c, "dt must be > 0 (got %s)", fmt_num(g, s->dt));

  if ((rc = need_number(c, root, "", "t_end", &s->t_end)))
    return rc;
  if (!(s->t_end >= s->dt))
    return scn_fail(c, "t_end must be >= dt = %s (got %s)", fmt_num(d, s->dt),
                    fmt_num(g, s->t_end));
  const double max_steps = VSM_SCN_MAX_STEPS;
  if (!(s->t_end / s->dt <= max_steps))
    return scn_fail(c, "t_end / dt must be at most %g steps (got %g)", max_steps,
                    s->t_end / s->dt);
  if ((rc = on_grid(c, "t_end", s->t_end, s->dt, 1, LONG_MAX, &s->steps)))
    return rc;

  if ((rc = need_number(c, root, "", "output_interval", &s->output_interval)))
    return rc;
  if (!(s->output_interval > 0.0))
    return scn_fail(c, "output_interval must be > 0 (got %s)", fmt_num(g, s->output_interval));
  if (!(s->output_interval / s->dt <= max_steps))
    return scn_fail(c, "output_interval / dt must be at most %g steps (got %g)", max_steps,
                    s->output_interval / s->dt);
  if ((rc = on_grid(c, "output_interval", s->output_interval, s->dt, 1, LONG_MAX,
                    &s->output_every)))
    return rc;

  const cJSON *ctrl = cJSON_GetObjectItemCaseSensitive(root, "controller");
  if (!ctrl)
    return fail_missing(c, "", "controller");
  if ((rc = parse_controller(c, ctrl, "controller", &s->controller)))
    return rc;

  const cJSON *mode = cJSON_GetObjectItemCaseSensitive(root, "coupling_mode");
  s->zoh = false;
  if (mode) {
    if (!cJSON_IsString(mode) || !mode->valuestring)
      return scn_fail(c, "coupling_mode must be a string (got %s)", type_name(mode));
    if (strcmp(mode->valuestring, "zoh") == 0)
      s->zoh = true;
    else if (strcmp(mode->valuestring, "exact") != 0)
      return scn_fail(c, "coupling_mode must be \"exact\" or \"zoh\" (got %s)",
                      fmt_str(q, mode->valuestring));
  }

  const cJSON *route = cJSON_GetObjectItemCaseSensitive(root, "exchange");
  s->route = VSM_ROUTE_AUTO;
  if (route) {
    if (!cJSON_IsString(route) || !route->valuestring)
      return scn_fail(c, "exchange must be a string (got %s)", type_name(route));
    if (vsm_route_parse(route->valuestring, &s->route) != 0)
      return scn_fail(c, "exchange must be \"auto\", \"direct\" or \"relay\" (got %s)",
                      fmt_str(q, route->valuestring));
  }

  if ((rc = parse_omega_ref(c, root, s)))
    return rc;
  s->allow_imbalance = false;
  return get_bool(c, root, "", "allow_imbalance", &s->allow_imbalance, &present);
}

/* Line and column (1-based, bytes) of offset pos in text. */
static void line_col(const char *text, size_t pos, size_t *line, size_t *col) {
  size_t l = 1, start = 0;
  for (size_t i = 0; i < pos; i++)
    if (text[i] == '\n') {
      l++;
      start = i + 1;
    }
  *line = l;
  *col = pos - start + 1;
}

static int syntax_error(vsm_scn_ctx *c, const char *text, size_t len, size_t pos,
                        const char *what) {
  char near[160], snip[40], q[128];
  size_t line, col;
  if (pos > len)
    pos = len;
  line_col(text, pos, &line, &col);
  /* Up to 16 bytes either side of the position, within its line. */
  size_t b = pos - (col - 1), e = pos;
  if (pos - b > 16)
    b = pos - 16;
  while (e < len && e - pos < 16 && text[e] != '\n' && text[e] != '\r' && text[e] != '\0')
    e++;
  while (b < e && (text[b] == ' ' || text[b] == '\t'))
    b++;
  size_t k = e - b < sizeof snip ? e - b : sizeof snip - 1;
  memcpy(snip, text + b, k);
  snip[k] = '\0';
  if (k == 0)
    snprintf(near, sizeof near, "at end of %s", pos >= len ? "input" : "line");
  else
    snprintf(near, sizeof near, "near %s", fmt_str(q, snip));
  return scn_fail(c, "JSON syntax error at line %zu, column %zu (%s)%s", line, col, near, what);
}

static bool all_space(const char *p, size_t n) {
  for (size_t i = 0; i < n; i++)
    if (p[i] != ' ' && p[i] != '\t' && p[i] != '\n' && p[i] != '\r')
      return false;
  return true;
}

static int parse_root(vsm_scn_ctx *c, const cJSON *root, vsm_scenario *s) {
  vsm_scn_id_entry *tab = NULL;
  if (!cJSON_IsObject(root))
    return scn_fail(c, "top level must be a JSON object (got %s)", type_name(root));
  int rc = check_keys(c, root, "", top_keys);
  if (rc == VSM_OK)
    rc = parse_header(c, root, s);
  if (rc == VSM_OK)
    rc = parse_nodes(c, root, s, &tab);
  if (rc == VSM_OK)
    rc = parse_coupling(c, root, s, tab);
  if (rc == VSM_OK && !s->lossy) { /* no phase shift anywhere: no table of zeros (0.1 MB at 118) */
    free(s->phi);
    s->phi = NULL;
  }
  if (rc == VSM_OK)
    rc = parse_disturbances(c, root, s, tab);
  if (rc == VSM_OK)
    rc = parse_delay(c, root, s, tab);
  free(tab);
  /* The power balance (the synchronous frequency Omega of the base powers) needs the
   * equilibrium solver: vsm_plan_build checks it. */
  return rc;
}

/* ------------------------------------------------------------------------------------------ */
/* Public                                                                                     */

int vsm_scenario_parse(const char *text, size_t len, const char *label, vsm_scenario *s,
                       char *err, size_t errlen) {
  vsm_scn_ctx c = {label ? label : "scenario", err, errlen};
  if (err && errlen)
    err[0] = '\0';
  if (!s)
    return scn_fail(&c, "no scenario to fill");
  memset(s, 0, sizeof *s);
  if (!text && len)
    return scn_fail(&c, "no text");
  if (!text || all_space(text, len))
    return scn_fail(&c, "empty file (expected a JSON object)");

  const char *end = NULL;
  cJSON *root = cJSON_ParseWithLengthOpts(text, len, &end, 0);
  if (!root)
    return syntax_error(&c, text, len, end && end >= text ? (size_t)(end - text) : 0, "");
  size_t used = end && end >= text ? (size_t)(end - text) : len;
  if (used < len && !all_space(text + used, len - used)) {
    while (used < len && all_space(text + used, 1))
      used++;
    cJSON_Delete(root);
    return syntax_error(&c, text, len, used, ": unexpected text after the top-level value");
  }

  vsm_scenario tmp;
  memset(&tmp, 0, sizeof tmp);
  int rc = parse_root(&c, root, &tmp);
  cJSON_Delete(root);
  if (rc == VSM_OK) {
    size_t ll = strlen(c.label);
    tmp.path = malloc(ll + 1);
    if (!tmp.path)
      rc = scn_nomem(&c);
    else
      memcpy(tmp.path, c.label, ll + 1);
  }
  if (rc) {
    vsm_scenario_free(&tmp);
    return rc;
  }
  *s = tmp;
  return VSM_OK;
}

int vsm_scenario_load(const char *path, vsm_scenario *s, char *err, size_t errlen) {
  vsm_scn_ctx c = {path ? path : "scenario", err, errlen};
  if (s)
    memset(s, 0, sizeof *s);
  if (err && errlen)
    err[0] = '\0';
  if (!path || !s)
    return scn_fail(&c, "no scenario file given");
  char *buf;
  size_t len;
  vsm_file_failure why;
  switch (vsm_file_read(path, VSM_SCN_MAX_FILE, &buf, &len, &why, NULL, 0)) {
  case VSM_OK: break;
  case VSM_ENOMEM: return scn_nomem(&c);
  case VSM_EINVAL: return scn_fail(&c, "file is larger than 16 MiB");
  default: scn_fail(&c, "cannot read: %s", strerror(why.sys_errno)); return VSM_EIO;
  }
  int rc = vsm_scenario_parse(buf, len, path, s, err, errlen);
  free(buf);
  return rc;
}

void vsm_scenario_free(vsm_scenario *s) {
  if (!s)
    return;
  free(s->path);
  free(s->name);
  free(s->nodes);
  free(s->K);
  free(s->phi);
  free(s->dist);
  free(s->delay.links);
  free(s->ref);
  memset(s, 0, sizeof *s);
}

long vsm_scenario_link_delay_steps(const vsm_scenario *s, size_t from, size_t to) {
  if (!s)
    return 0;
  for (size_t k = 0; k < s->delay.n_links; k++)
    if (s->delay.links[k].from == from && s->delay.links[k].to == to)
      return s->delay.links[k].steps;
  return s->delay.coupling_steps;
}

long vsm_scenario_index_of(const vsm_scenario *s, unsigned id) {
  if (!s || !s->nodes)
    return -1;
  for (size_t i = 0; i < s->n; i++)
    if (s->nodes[i].id == id)
      return (long)i;
  return -1;
}

void vsm_scenario_node_params(const vsm_scenario *s, size_t i, vsm_node_params *p) {
  if (!s || i >= s->n) {
    memset(p, 0, sizeof *p);
    return;
  }
  *p = s->nodes[i].prm;
}
