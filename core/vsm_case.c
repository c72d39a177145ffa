/* vsm_case: the MATPOWER case reader, the dynamic-data CSV reader and the case-to-network
 * step; see vsm_case.h. The file is read completely (structure, column counts) before the
 * network is checked (bus numbers, statuses, dynamic data, connectivity); the first problem
 * found is the one reported, with its line. */
#include "vsm_case.h"
#include "vsm_file.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_status.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define CASE_MAX_FILE (64u * 1024u * 1024u) /* largest case file read, bytes */
#define CASE_BUS_COLS 13
#define CASE_GEN_COLS 10
#define CASE_BRANCH_COLS 13
#define CASE_DYN_COLS 3
#define CASE_PF_TOL 1e-10 /* pu, Newton-Raphson convergence */
#define CASE_PF_MAXIT 30
#define CASE_RECIPROCITY_TOL 1e-9 /* relative |Yred_ij - Yred_ji| accepted as symmetric */

#if defined(__GNUC__)
#define CASE_PRINTF(a, b) __attribute__((format(printf, a, b)))
#else
#define CASE_PRINTF(a, b)
#endif

static void CASE_PRINTF(5, 6)
    say(char *err, size_t errlen, const char *label, int line, const char *fmt, ...) {
  if (!err || errlen == 0)
    return;
  int k = line > 0 ? snprintf(err, errlen, "%s:%d: ", label, line)
                   : snprintf(err, errlen, "%s: ", label);
  if (k < 0 || (size_t)k >= errlen)
    return;
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(err + k, errlen - (size_t)k, fmt, ap);
  va_end(ap);
  for (char *p = err; *p; p++) /* one line, whatever the input held */
    if ((unsigned char)*p < 0x20 || *p == 0x7f)
      *p = '?';
}

static void CASE_PRINTF(3, 4) note_f(vsm_case_note_fn fn, void *ctx, const char *fmt, ...) {
  if (!fn)
    return;
  char line[512];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(line, sizeof line, fmt, ap);
  va_end(ap);
  fn(ctx, line);
}

static char *dupstr(const char *s) {
  size_t n = strlen(s) + 1;
  char *d = malloc(n);
  if (d)
    memcpy(d, s, n);
  return d;
}

/* A case or dynamic-data file's text, or NULL with the reason in err ("FILE: ..."). */
static char *case_text(const char *path, size_t *len, char *err, size_t errlen) {
  char why[256], *text;
  if (vsm_file_read(path, CASE_MAX_FILE, &text, len, NULL, why, sizeof why) != VSM_OK)
    say(err, errlen, path, 0, "%s", why);
  return text;
}

/* ------------------------------------------------------------------------------------------ */
/* The MATLAB subset                                                                          */

typedef struct {
  const char *s; /* NUL-terminated */
  size_t n, i;
  int line;
  const char *label;
  char *err;
  size_t errlen;
} cur;

static int at(const cur *c, size_t k) { return c->i + k < c->n ? (unsigned char)c->s[c->i + k] : 0; }

/* Skip blanks, comments and continuations; newlines too when nl is set. */
static void skip(cur *c, int nl) {
  while (c->i < c->n) {
    int ch = at(c, 0);
    if (ch == ' ' || ch == '\t' || ch == '\r' || ch == '\f' || ch == '\v') {
      c->i++;
    } else if (ch == '%' || ch == '#') {
      while (c->i < c->n && at(c, 0) != '\n')
        c->i++;
    } else if (ch == '.' && at(c, 1) == '.' && at(c, 2) == '.') {
      while (c->i < c->n && at(c, 0) != '\n')
        c->i++;
      if (c->i < c->n) {
        c->i++;
        c->line++;
      }
    } else if (ch == '\n' && nl) {
      c->i++;
      c->line++;
    } else {
      break;
    }
  }
}

/* A short quote of the text at the cursor for messages. */
static const char *quote(const cur *c, char *buf, size_t cap) {
  size_t k = 0;
  while (k + 1 < cap && k < 12 && c->i + k < c->n && c->s[c->i + k] != '\n' &&
         c->s[c->i + k] != '\0')
    k++;
  for (size_t j = 0; j < k; j++) {
    unsigned char ch = (unsigned char)c->s[c->i + j];
    buf[j] = (ch < 0x20 || ch >= 0x7f) ? '?' : (char)ch;
  }
  buf[k] = 0;
  return buf;
}

static int is_ident0(int ch) { return isalpha(ch) || ch == '_'; }
static int is_ident(int ch) { return isalnum(ch) || ch == '_'; }

/* A number at the cursor (strtod, then a delimiter must follow). */
static int number(cur *c, double *v) {
  const char *p = c->s + c->i;
  char *end;
  errno = 0;
  double x = strtod(p, &end);
  if (end == p || (size_t)(end - c->s) > c->n)
    return -1;
  int nx = (size_t)(end - c->s) < c->n ? (unsigned char)*end : 0;
  if (is_ident(nx) || nx == '.' || nx == '\'' || nx == '"')
    return -1;
  if (errno == ERANGE && fabs(x) < 1.0)
    x = 0.0; /* underflow: as MATLAB, a tiny number */
  c->i = (size_t)(end - c->s);
  *v = x;
  return 0;
}

typedef struct {
  double *v;
  size_t n, cap;
  int *rl;
  size_t nr, rcap;
} grow;

static int grow_val(grow *g, double v) {
  if (g->n == g->cap) {
    size_t nc = g->cap ? 2 * g->cap : 256;
    double *q = realloc(g->v, nc * sizeof *q);
    if (!q)
      return -1;
    g->v = q;
    g->cap = nc;
  }
  g->v[g->n++] = v;
  return 0;
}

static int grow_row(grow *g, int line) {
  if (g->nr == g->rcap) {
    size_t nc = g->rcap ? 2 * g->rcap : 64;
    int *q = realloc(g->rl, nc * sizeof *q);
    if (!q)
      return -1;
    g->rl = q;
    g->rcap = nc;
  }
  g->rl[g->nr++] = line;
  return 0;
}

/* A matrix "[ ... ]" at the cursor (on '['). */
/* need > 0: every row must have at least (exact: exactly) need entries. */
static int matrix(cur *c, const char *name, vsm_case_matrix *m, size_t need, int exact) {
  int open_line = c->line;
  c->i++; /* '[' */
  grow g = {0};
  size_t in_row = 0, cols = 0;
  int row_line = 0, rc = VSM_EINVAL;
  char q[16];
  for (;;) {
    skip(c, 0);
    int ch = at(c, 0);
    if (c->i >= c->n) {
      say(c->err, c->errlen, c->label, open_line, "mpc.%s: no closing ']'", name);
      goto fail;
    }
    if (ch == ';' || ch == '\n' || ch == ']') {
      if (in_row) {
        if (need && (in_row < need || (exact && in_row != need))) {
          say(c->err, c->errlen, c->label, row_line, "mpc.%s row has %zu columns, expected %s%zu",
              name, in_row, exact ? "" : "at least ", need);
          goto fail;
        }
        if (g.nr == 0) {
          cols = in_row;
        } else if (in_row != cols) {
          say(c->err, c->errlen, c->label, row_line,
              "mpc.%s row has %zu columns, the rows above have %zu", name, in_row, cols);
          goto fail;
        }
        if (grow_row(&g, row_line) != 0) {
          rc = VSM_ENOMEM;
          goto fail;
        }
        in_row = 0;
      }
      c->i++;
      if (ch == '\n')
        c->line++;
      if (ch == ']')
        break;
      continue;
    }
    if (ch == ',') {
      c->i++;
      continue;
    }
    double v;
    if (number(c, &v) != 0) {
      if (strncmp(c->s + c->i, "mpc.", 4) == 0) /* the next statement: ']' forgotten */
        say(c->err, c->errlen, c->label, open_line, "mpc.%s: no closing ']' before line %d",
            name, c->line);
      else
        say(c->err, c->errlen, c->label, c->line, "mpc.%s: expected a number, got '%s'", name,
            quote(c, q, sizeof q));
      goto fail;
    }
    if (in_row == 0)
      row_line = c->line;
    in_row++;
    if (grow_val(&g, v) != 0) {
      rc = VSM_ENOMEM;
      goto fail;
    }
  }
  m->present = true;
  m->line = open_line;
  m->rows = g.nr;
  m->cols = g.nr ? cols : 0;
  m->v = g.v;
  m->row_line = g.rl;
  return VSM_OK;
fail:
  free(g.v);
  free(g.rl);
  return rc;
}

/* Skip a cell array "{ ... }" (strings and comments inside are respected). */
static int cell(cur *c, const char *name) {
  int open_line = c->line, depth = 0;
  while (c->i < c->n) {
    int ch = at(c, 0);
    if (ch == '{') {
      depth++;
    } else if (ch == '}') {
      if (--depth == 0) {
        c->i++;
        return VSM_OK;
      }
    } else if (ch == '\'') {
      c->i++;
      while (c->i < c->n && at(c, 0) != '\'' && at(c, 0) != '\n')
        c->i++;
      if (at(c, 0) != '\'')
        break;
    } else if (ch == '%' || (ch == '.' && at(c, 1) == '.' && at(c, 2) == '.')) {
      skip(c, 0);
      continue;
    } else if (ch == '\n') {
      c->line++;
    }
    c->i++;
  }
  say(c->err, c->errlen, c->label, open_line, "mpc.%s: no closing '}'", name);
  return VSM_EINVAL;
}

/* A string 'text' at the cursor; copies at most cap-1 characters. */
static int string(cur *c, const char *name, char *out, size_t cap) {
  int line = c->line;
  c->i++;
  size_t k = 0;
  for (;;) {
    int ch = at(c, 0);
    if (c->i >= c->n || ch == '\n') {
      say(c->err, c->errlen, c->label, line, "mpc.%s: unterminated string", name);
      return VSM_EINVAL;
    }
    c->i++;
    if (ch == '\'') {
      if (at(c, 0) != '\'')
        break;
      c->i++; /* '' is a quote */
    }
    if (k + 1 < cap)
      out[k++] = (char)ch;
  }
  out[k] = 0;
  return VSM_OK;
}

void vsm_case_free(vsm_case *c) {
  if (!c)
    return;
  free(c->path);
  vsm_case_matrix *ms[] = {&c->bus, &c->gen, &c->branch, &c->gen_dyn};
  for (size_t k = 0; k < 4; k++) {
    free(ms[k]->v);
    free(ms[k]->row_line);
  }
  memset(c, 0, sizeof *c);
}

static int check_cols(const vsm_case *c, const vsm_case_matrix *m, const char *name,
                      size_t need, int exact, char *err, size_t errlen) {
  if (!m->present)
    return VSM_OK;
  if (m->rows == 0) {
    say(err, errlen, c->path, m->line, "mpc.%s has no rows", name);
    return VSM_EINVAL;
  }
  if (m->cols < need || (exact && m->cols != need)) {
    say(err, errlen, c->path, m->row_line[0], "mpc.%s row has %zu columns, expected %s%zu", name,
        m->cols, exact ? "" : "at least ", need);
    return VSM_EINVAL;
  }
  return VSM_OK;
}

int vsm_case_parse(const char *text, size_t len, const char *label, vsm_case *c, char *err,
                   size_t errlen) {
  memset(c, 0, sizeof *c);
  if (err && errlen)
    err[0] = 0;
  if (!label)
    label = "case";
  char *buf = malloc(len + 1);
  if (!buf) {
    say(err, errlen, label, 0, "out of memory");
    return VSM_ENOMEM;
  }
  memcpy(buf, text, len);
  buf[len] = 0;
  c->path = dupstr(label);
  if (!c->path) {
    free(buf);
    say(err, errlen, label, 0, "out of memory");
    return VSM_ENOMEM;
  }
  c->ref_freq = 60.0;
  int ref_freq_line = 0, version_line = 0;
  cur k = {buf, len, 0, 1, label, err, errlen};
  int rc = VSM_EINVAL;
  char q[16];
  for (;;) {
    rc = VSM_EINVAL;
    skip(&k, 1);
    if (k.i >= k.n)
      break;
    if (at(&k, 0) == ';' || at(&k, 0) == ',') {
      k.i++;
      continue;
    }
    if (strncmp(buf + k.i, "function", 8) == 0 && !is_ident(at(&k, 8))) {
      while (k.i < k.n && at(&k, 0) != '\n')
        k.i++;
      continue;
    }
    if (!(strncmp(buf + k.i, "mpc.", 4) == 0 && is_ident0(at(&k, 4)))) {
      say(err, errlen, label, k.line, "expected 'mpc.<field> = ...', got '%s'",
          quote(&k, q, sizeof q));
      goto fail;
    }
    k.i += 4;
    char name[64];
    size_t nl = 0;
    while (is_ident(at(&k, 0))) {
      if (nl + 1 < sizeof name)
        name[nl++] = (char)at(&k, 0);
      k.i++;
    }
    name[nl] = 0;
    int line = k.line;
    skip(&k, 0);
    if (at(&k, 0) != '=') {
      say(err, errlen, label, k.line, "mpc.%s: expected '=', got '%s'", name,
          quote(&k, q, sizeof q));
      goto fail;
    }
    k.i++;
    skip(&k, 0);
    vsm_case_matrix *m = strcmp(name, "bus") == 0      ? &c->bus
                         : strcmp(name, "gen") == 0    ? &c->gen
                         : strcmp(name, "branch") == 0 ? &c->branch
                         : strcmp(name, "gen_dyn") == 0 ? &c->gen_dyn
                                                        : NULL;
    int *scalar_line = strcmp(name, "baseMVA") == 0    ? &c->baseMVA_line
                       : strcmp(name, "ref_freq") == 0 ? &ref_freq_line
                                                       : NULL;
    int ch = at(&k, 0);
    if (m) {
      if (m->present) {
        say(err, errlen, label, line, "mpc.%s given twice (first at line %d)", name, m->line);
        goto fail;
      }
      if (ch != '[') {
        say(err, errlen, label, line, "mpc.%s must be a matrix [ ... ]", name);
        goto fail;
      }
      size_t need = m == &c->bus      ? CASE_BUS_COLS
                    : m == &c->gen    ? CASE_GEN_COLS
                    : m == &c->branch ? CASE_BRANCH_COLS
                                      : CASE_DYN_COLS;
      if ((rc = matrix(&k, name, m, need, m == &c->gen_dyn)) != VSM_OK)
        goto fail;
      rc = VSM_EINVAL;
    } else if (scalar_line) {
      if (*scalar_line) {
        say(err, errlen, label, line, "mpc.%s given twice (first at line %d)", name,
            *scalar_line);
        goto fail;
      }
      double v;
      if (number(&k, &v) != 0) {
        say(err, errlen, label, line, "mpc.%s must be a number, got '%s'", name,
            quote(&k, q, sizeof q));
        goto fail;
      }
      if (!isfinite(v) || !(v > 0.0)) {
        say(err, errlen, label, line, "mpc.%s must be > 0 (got %g)", name, v);
        goto fail;
      }
      *scalar_line = line;
      if (scalar_line == &c->baseMVA_line)
        c->baseMVA = v;
      else
        c->ref_freq = v;
    } else if (strcmp(name, "version") == 0) {
      char ver[32];
      if (version_line) {
        say(err, errlen, label, line, "mpc.version given twice (first at line %d)",
            version_line);
        goto fail;
      }
      version_line = line;
      if (ch == '\'') {
        if ((rc = string(&k, name, ver, sizeof ver)) != VSM_OK)
          goto fail;
      } else {
        double v;
        if (number(&k, &v) != 0) {
          say(err, errlen, label, line, "mpc.version must be '2'");
          goto fail;
        }
        snprintf(ver, sizeof ver, "%g", v);
      }
      if (strcmp(ver, "2") != 0) {
        say(err, errlen, label, line,
            "MATPOWER case format version '%s' is not supported (only version 2)", ver);
        goto fail;
      }
    } else { /* another field: read its value and drop it */
      if (ch == '[') {
        vsm_case_matrix tmp = {0};
        if ((rc = matrix(&k, name, &tmp, 0, 0)) != VSM_OK)
          goto fail;
        free(tmp.v);
        free(tmp.row_line);
      } else if (ch == '{') {
        if ((rc = cell(&k, name)) != VSM_OK)
          goto fail;
      } else if (ch == '\'') {
        char tmp[2];
        if ((rc = string(&k, name, tmp, sizeof tmp)) != VSM_OK)
          goto fail;
      } else {
        double v;
        if (number(&k, &v) != 0) {
          say(err, errlen, label, line, "mpc.%s: unsupported value '%s'", name,
              quote(&k, q, sizeof q));
          goto fail;
        }
      }
      rc = VSM_EINVAL;
    }
    skip(&k, 0);
    ch = at(&k, 0);
    if (k.i < k.n && ch != ';' && ch != ',' && ch != '\n') {
      say(err, errlen, label, k.line, "mpc.%s: expected ';' or a new line, got '%s'", name,
          quote(&k, q, sizeof q));
      goto fail;
    }
  }
  if (len > 0 && buf[len - 1] == '\n')
    k.line--; /* "end of file" is on the last line, not after it */
  c->lines = k.line;
  const struct {
    const vsm_case_matrix *m;
    const char *name;
  } need[] = {{&c->bus, "bus"}, {&c->gen, "gen"}, {&c->branch, "branch"}};
  if (!c->baseMVA_line) {
    say(err, errlen, label, k.line, "end of file: no mpc.baseMVA");
    goto fail;
  }
  for (size_t j = 0; j < 3; j++)
    if (!need[j].m->present) {
      say(err, errlen, label, k.line, "end of file: no mpc.%s matrix", need[j].name);
      goto fail;
    }
  if (check_cols(c, &c->bus, "bus", CASE_BUS_COLS, 0, err, errlen) ||
      check_cols(c, &c->gen, "gen", CASE_GEN_COLS, 0, err, errlen) ||
      check_cols(c, &c->branch, "branch", CASE_BRANCH_COLS, 0, err, errlen) ||
      check_cols(c, &c->gen_dyn, "gen_dyn", CASE_DYN_COLS, 1, err, errlen))
    goto fail;
  if (c->gen_dyn.present && c->gen_dyn.rows != c->gen.rows) {
    say(err, errlen, label, c->gen_dyn.line,
        "mpc.gen_dyn has %zu rows, expected one per mpc.gen row (%zu)", c->gen_dyn.rows,
        c->gen.rows);
    goto fail;
  }
  free(buf);
  return VSM_OK;
fail:
  if (rc == VSM_ENOMEM)
    say(err, errlen, label, 0, "out of memory");
  else
    rc = VSM_EINVAL; /* a sub-reader's VSM_OK must not leak out of a failure */
  free(buf);
  vsm_case_free(c);
  return rc;
}

int vsm_case_load(const char *path, vsm_case *c, char *err, size_t errlen) {
  memset(c, 0, sizeof *c);
  size_t len = 0;
  char *text = case_text(path, &len, err, errlen);
  if (!text)
    return VSM_EIO;
  int rc = vsm_case_parse(text, len, path, c, err, errlen);
  free(text);
  return rc;
}


/* ------------------------------------------------------------------------------------------ */
/* Dynamic data CSV                                                                           */

void vsm_case_dyn_free(vsm_case_dyn *d) {
  if (!d)
    return;
  free(d->path);
  free(d->bus);
  free(d->xd);
  free(d->H);
  free(d->D);
  free(d->line);
  memset(d, 0, sizeof *d);
}

/* A whole-string number: finite, nothing but blanks around it. */
static int field_num(const char *s, double *v) {
  while (*s == ' ' || *s == '\t')
    s++;
  char *end;
  errno = 0;
  double x = strtod(s, &end);
  if (end == s)
    return -1;
  while (*end == ' ' || *end == '\t' || *end == '\r')
    end++;
  if (*end || !isfinite(x))
    return -1;
  *v = x;
  return 0;
}

int vsm_case_dyn_parse(const char *text, size_t len, const char *label, vsm_case_dyn *d,
                       char *err, size_t errlen) {
  static const char *names[4] = {"bus", "xd_prime", "H", "D"};
  memset(d, 0, sizeof *d);
  if (err && errlen)
    err[0] = 0;
  if (!label)
    label = "dyn.csv";
  size_t cap = 16;
  d->path = dupstr(label);
  d->bus = malloc(cap * sizeof *d->bus);
  d->xd = malloc(cap * sizeof *d->xd);
  d->H = malloc(cap * sizeof *d->H);
  d->D = malloc(cap * sizeof *d->D);
  d->line = malloc(cap * sizeof *d->line);
  char row[1024];
  int rc = VSM_ENOMEM, lineno = 0, header_seen = 0;
  if (!d->path || !d->bus || !d->xd || !d->H || !d->D || !d->line)
    goto fail;
  rc = VSM_EINVAL;
  for (size_t i = 0; i < len;) {
    size_t j = i;
    while (j < len && text[j] != '\n')
      j++;
    lineno++;
    size_t l = j - i;
    if (l >= sizeof row) {
      say(err, errlen, label, lineno, "line longer than %zu characters", sizeof row - 1);
      goto fail;
    }
    memcpy(row, text + i, l);
    row[l] = 0;
    i = j + 1;
    if (memchr(row, '\0', l)) {
      say(err, errlen, label, lineno, "NUL character");
      goto fail;
    }
    char *p = row;
    while (*p == ' ' || *p == '\t' || *p == '\r')
      p++;
    if (*p == 0 || *p == '#')
      continue;
    char *f[5];
    int nf = 0;
    for (char *s = p;; s++) {
      if (nf < 5)
        f[nf] = s;
      nf++;
      s = strchr(s, ',');
      if (!s)
        break;
      *s = 0;
    }
    double v[4];
    int numeric = nf == 4;
    for (int k = 0; numeric && k < 4; k++)
      numeric = field_num(f[k], &v[k]) == 0;
    if (!numeric && !header_seen && d->n == 0 && nf == 4) {
      int ok = 1;
      for (int k = 0; k < 4; k++) {
        char *a = f[k], *b;
        while (*a == ' ' || *a == '\t')
          a++;
        b = a + strlen(a);
        while (b > a && (b[-1] == ' ' || b[-1] == '\t' || b[-1] == '\r'))
          *--b = 0;
        ok = ok && strcmp(a, names[k]) == 0;
      }
      if (ok) {
        header_seen = 1;
        continue;
      }
    }
    if (nf != 4) {
      say(err, errlen, label, lineno, "row has %d fields, expected 4 (bus,xd_prime,H,D)", nf);
      goto fail;
    }
    for (int k = 0; k < 4; k++)
      if (field_num(f[k], &v[k]) != 0) {
        say(err, errlen, label, lineno, "%s is not a finite number", names[k]);
        goto fail;
      }
    if (!(v[0] >= 1.0 && v[0] <= 4294967295.0 && v[0] == floor(v[0]))) {
      say(err, errlen, label, lineno, "bus must be a positive integer (got %g)", v[0]);
      goto fail;
    }
    for (size_t k = 0; k < d->n; k++)
      if (d->bus[k] == (unsigned)v[0]) {
        say(err, errlen, label, lineno, "bus %u given twice (first at line %d)", d->bus[k],
            d->line[k]);
        goto fail;
      }
    if (d->n == cap) {
      cap *= 2;
      rc = VSM_ENOMEM;
      void *a = realloc(d->bus, cap * sizeof *d->bus);
      if (!a)
        goto fail;
      d->bus = a;
      if (!(a = realloc(d->xd, cap * sizeof *d->xd)))
        goto fail;
      d->xd = a;
      if (!(a = realloc(d->H, cap * sizeof *d->H)))
        goto fail;
      d->H = a;
      if (!(a = realloc(d->D, cap * sizeof *d->D)))
        goto fail;
      d->D = a;
      if (!(a = realloc(d->line, cap * sizeof *d->line)))
        goto fail;
      d->line = a;
      rc = VSM_EINVAL;
    }
    d->bus[d->n] = (unsigned)v[0];
    d->xd[d->n] = v[1];
    d->H[d->n] = v[2];
    d->D[d->n] = v[3];
    d->line[d->n] = lineno;
    d->n++;
  }
  if (d->n == 0) {
    say(err, errlen, label, lineno, "no data rows (expected bus,xd_prime,H,D)");
    goto fail;
  }
  return VSM_OK;
fail:
  if (rc == VSM_ENOMEM)
    say(err, errlen, label, 0, "out of memory");
  vsm_case_dyn_free(d);
  return rc;
}

int vsm_case_dyn_load(const char *path, vsm_case_dyn *d, char *err, size_t errlen) {
  memset(d, 0, sizeof *d);
  size_t len = 0;
  char *text = case_text(path, &len, err, errlen);
  if (!text)
    return VSM_EIO;
  int rc = vsm_case_dyn_parse(text, len, path, d, err, errlen);
  free(text);
  return rc;
}

/* ------------------------------------------------------------------------------------------ */
/* The network                                                                                */

/* MATPOWER columns (0-based) */
enum { BUS_I = 0, BUS_TYPE = 1, PD = 2, QD = 3, GS = 4, BS = 5, VM = 7, VA = 8 };
enum { GEN_BUS = 0, PG = 1, QG = 2, VG = 5, GEN_STATUS = 7 };
enum { F_BUS = 0, T_BUS = 1, BR_R = 2, BR_X = 3, BR_B = 4, TAP = 8, SHIFT = 9, BR_STATUS = 10 };

typedef struct {
  unsigned id;
  size_t row;
} id_row;

static int cmp_id(const void *a, const void *b) {
  unsigned x = ((const id_row *)a)->id, y = ((const id_row *)b)->id;
  return x < y ? -1 : x > y;
}

static long find_row(const id_row *map, size_t n, double id) {
  if (!(id >= 1.0 && id <= 4294967295.0 && id == floor(id)))
    return -1;
  id_row key = {(unsigned)id, 0};
  const id_row *r = bsearch(&key, map, n, sizeof *map, cmp_id);
  return r ? (long)r->row : -1;
}

void vsm_case_net_free(vsm_case_net *net) {
  if (!net)
    return;
  free(net->g.bus);
  free(net->g.br);
  free(net->g.gen);
  free(net->bus_id);
  free(net->bus_line);
  free(net->gen_line);
  free(net->gen_row);
  memset(net, 0, sizeof *net);
}

#define ROW(m, r) ((m)->v + (r) * (m)->cols)

int vsm_case_network(const vsm_case *c, const vsm_case_dyn *dyn, vsm_case_net *net,
                     vsm_case_note_fn note, void *nctx, char *err, size_t errlen) {
  memset(net, 0, sizeof *net);
  if (err && errlen)
    err[0] = 0;
  const char *L = c->path ? c->path : "case";
  const vsm_case_matrix *B = &c->bus, *G = &c->gen, *R = &c->branch, *Y = &c->gen_dyn;
  size_t nbr = B->rows, ngr = G->rows, nlr = R->rows;
  int rc = VSM_ENOMEM;
  id_row *map = malloc((nbr ? nbr : 1) * sizeof *map);
  long *idx = malloc((nbr ? nbr : 1) * sizeof *idx); /* bus row -> network index, -1 isolated */
  long *gen_at = malloc((nbr ? nbr : 1) * sizeof *gen_at); /* bus row -> gen row, -1 */
  net->g.bus = malloc((nbr ? nbr : 1) * sizeof *net->g.bus);
  net->bus_id = malloc((nbr ? nbr : 1) * sizeof *net->bus_id);
  net->bus_line = malloc((nbr ? nbr : 1) * sizeof *net->bus_line);
  net->g.br = malloc((nlr ? nlr : 1) * sizeof *net->g.br);
  net->g.gen = malloc((ngr ? ngr : 1) * sizeof *net->g.gen);
  net->gen_line = malloc((ngr ? ngr : 1) * sizeof *net->gen_line);
  net->gen_row = malloc((ngr ? ngr : 1) * sizeof *net->gen_row);
  if (!map || !idx || !gen_at || !net->g.bus || !net->bus_id || !net->bus_line || !net->g.br ||
      !net->g.gen || !net->gen_line || !net->gen_row) {
    say(err, errlen, L, 0, "out of memory");
    goto fail;
  }
  rc = VSM_EINVAL;
  if (!B->present || !G->present || !R->present || B->cols < CASE_BUS_COLS ||
      G->cols < CASE_GEN_COLS || R->cols < CASE_BRANCH_COLS || !(c->baseMVA > 0.0) ||
      !isfinite(c->baseMVA) || !(c->ref_freq > 0.0) || !isfinite(c->ref_freq)) {
    say(err, errlen, L, 0, "incomplete case (mpc.baseMVA, mpc.bus, mpc.gen, mpc.branch)");
    goto fail;
  }
  net->g.baseMVA = c->baseMVA;
  /* buses */
  for (size_t r = 0; r < nbr; r++) {
    const double *b = ROW(B, r);
    int line = B->row_line[r];
    if (!(b[BUS_I] >= 1.0 && b[BUS_I] <= 4294967295.0 && b[BUS_I] == floor(b[BUS_I]))) {
      say(err, errlen, L, line, "mpc.bus: bus number must be a positive integer (got %g)",
          b[BUS_I]);
      goto fail;
    }
    map[r].id = (unsigned)b[BUS_I];
    map[r].row = r;
    double t = b[BUS_TYPE];
    if (!(t == 1.0 || t == 2.0 || t == 3.0 || t == 4.0)) {
      say(err, errlen, L, line, "mpc.bus: bus %u type must be 1, 2, 3 or 4 (got %g)", map[r].id,
          t);
      goto fail;
    }
    const int cols[] = {PD, QD, GS, BS, VM, VA};
    const char *names[] = {"Pd", "Qd", "Gs", "Bs", "Vm", "Va"};
    for (size_t k = 0; k < 6; k++)
      if (!isfinite(b[cols[k]])) {
        say(err, errlen, L, line, "mpc.bus: bus %u %s must be finite (got %g)", map[r].id,
            names[k], b[cols[k]]);
        goto fail;
      }
    if (t != 4.0 && !(b[VM] > 0.0)) {
      say(err, errlen, L, line, "mpc.bus: bus %u Vm must be > 0 (got %g)", map[r].id, b[VM]);
      goto fail;
    }
  }
  qsort(map, nbr, sizeof *map, cmp_id);
  for (size_t r = 1; r < nbr; r++)
    if (map[r].id == map[r - 1].id) {
      size_t a = map[r - 1].row < map[r].row ? map[r - 1].row : map[r].row;
      size_t z = map[r - 1].row < map[r].row ? map[r].row : map[r - 1].row;
      say(err, errlen, L, B->row_line[z], "mpc.bus: bus number %u given twice (first at line %d)",
          map[r].id, B->row_line[a]);
      goto fail;
    }
  size_t nb = 0, nref = 0;
  for (size_t r = 0; r < nbr; r++) {
    const double *b = ROW(B, r);
    gen_at[r] = -1;
    if (b[BUS_TYPE] == 4.0) {
      idx[r] = -1;
      note_f(note, nctx, "%s:%d: bus %u is isolated (type 4): skipped", L, B->row_line[r],
             (unsigned)b[BUS_I]);
      continue;
    }
    idx[r] = (long)nb;
    vsm_grid_bus *gb = &net->g.bus[nb];
    gb->type = (int)b[BUS_TYPE];
    if (gb->type == VSM_GRID_REF && nref++ > 0) {
      note_f(note, nctx, "%s:%d: bus %u is a second reference bus: treated as PV", L,
             B->row_line[r], (unsigned)b[BUS_I]);
      gb->type = VSM_GRID_PV;
    }
    gb->Pd = b[PD];
    gb->Qd = b[QD];
    gb->Gs = b[GS];
    gb->Bs = b[BS];
    gb->Vm = b[VM];
    gb->Va = b[VA] * M_PI / 180.0;
    net->bus_id[nb] = (unsigned)b[BUS_I];
    net->bus_line[nb] = B->row_line[r];
    nb++;
  }
  net->g.nb = nb;
  if (nb == 0) {
    say(err, errlen, L, B->line, "mpc.bus: no bus in service");
    goto fail;
  }
  if (nref == 0) {
    say(err, errlen, L, B->line, "mpc.bus: no reference bus (type 3)");
    goto fail;
  }
  /* branches */
  size_t nl = 0;
  for (size_t r = 0; r < nlr; r++) {
    const double *b = ROW(R, r);
    int line = R->row_line[r];
    long rf = find_row(map, nbr, b[F_BUS]), rt = find_row(map, nbr, b[T_BUS]);
    if (rf < 0 || rt < 0) {
      say(err, errlen, L, line, "mpc.branch: branch to unknown bus %g", rf < 0 ? b[F_BUS] : b[T_BUS]);
      goto fail;
    }
    const int cols[] = {BR_R, BR_X, BR_B, TAP, SHIFT, BR_STATUS};
    const char *names[] = {"r", "x", "b", "ratio", "angle", "status"};
    for (size_t k = 0; k < 6; k++)
      if (!isfinite(b[cols[k]])) {
        say(err, errlen, L, line, "mpc.branch: %s must be finite (got %g)", names[k],
            b[cols[k]]);
        goto fail;
      }
    unsigned fi = (unsigned)b[F_BUS], ti = (unsigned)b[T_BUS];
    if (b[BR_STATUS] == 0.0) {
      note_f(note, nctx, "%s:%d: branch %u-%u is out of service: skipped", L, line, fi, ti);
      continue;
    }
    if (idx[rf] < 0 || idx[rt] < 0) {
      note_f(note, nctx, "%s:%d: branch %u-%u touches an isolated bus: skipped", L, line, fi, ti);
      continue;
    }
    if (rf == rt) {
      say(err, errlen, L, line, "mpc.branch: branch from bus %u to itself", fi);
      goto fail;
    }
    if (b[BR_R] == 0.0 && b[BR_X] == 0.0) {
      say(err, errlen, L, line, "mpc.branch: branch %u-%u has zero impedance (r = x = 0)", fi, ti);
      goto fail;
    }
    if (b[TAP] < 0.0) {
      say(err, errlen, L, line, "mpc.branch: branch %u-%u tap ratio must be >= 0 (got %g)", fi,
          ti, b[TAP]);
      goto fail;
    }
    vsm_grid_branch *gb = &net->g.br[nl++];
    gb->f = (size_t)idx[rf];
    gb->t = (size_t)idx[rt];
    gb->r = b[BR_R];
    gb->x = b[BR_X];
    gb->b = b[BR_B];
    gb->ratio = b[TAP];
    gb->shift = b[SHIFT] * M_PI / 180.0;
  }
  net->g.nl = nl;
  /* generators */
  if (dyn && Y->present)
    note_f(note, nctx, "%s: dynamic data from %s, not from mpc.gen_dyn", L,
           dyn->path ? dyn->path : "--dyn");
  if (!dyn && !Y->present) {
    say(err, errlen, L, G->line, "no mpc.gen_dyn matrix [x'_d H D] and no dynamic-data file");
    goto fail;
  }
  size_t ng = 0;
  for (size_t r = 0; r < ngr; r++) {
    const double *gr = ROW(G, r);
    int line = G->row_line[r];
    long br = find_row(map, nbr, gr[GEN_BUS]);
    if (br < 0) {
      say(err, errlen, L, line, "mpc.gen: generator at unknown bus %g", gr[GEN_BUS]);
      goto fail;
    }
    unsigned bus = (unsigned)gr[GEN_BUS];
    const int cols[] = {PG, QG, VG, GEN_STATUS};
    const char *names[] = {"Pg", "Qg", "Vg", "status"};
    for (size_t k = 0; k < 4; k++)
      if (!isfinite(gr[cols[k]])) {
        say(err, errlen, L, line, "mpc.gen: generator on bus %u %s must be finite (got %g)", bus,
            names[k], gr[cols[k]]);
        goto fail;
      }
    if (!(gr[GEN_STATUS] > 0.0)) {
      note_f(note, nctx, "%s:%d: generator on bus %u is out of service: skipped", L, line, bus);
      continue;
    }
    if (idx[br] < 0) {
      note_f(note, nctx, "%s:%d: generator on isolated bus %u: skipped", L, line, bus);
      continue;
    }
    if (gen_at[br] >= 0) {
      say(err, errlen, L, line,
          "mpc.gen: a second generator on bus %u (first at line %d): node ids are bus "
          "numbers, so one generator per bus",
          bus, G->row_line[gen_at[br]]);
      goto fail;
    }
    if (!(gr[VG] > 0.0)) {
      say(err, errlen, L, line, "mpc.gen: generator on bus %u Vg must be > 0 (got %g)", bus,
          gr[VG]);
      goto fail;
    }
    gen_at[br] = (long)r;
    double xd, H, D;
    const char *dl = L;
    int dline;
    if (dyn) {
      size_t k = 0;
      while (k < dyn->n && dyn->bus[k] != bus)
        k++;
      if (k == dyn->n) {
        say(err, errlen, dyn->path ? dyn->path : "--dyn", 0,
            "no row for the generator on bus %u (%s:%d)", bus, L, line);
        goto fail;
      }
      xd = dyn->xd[k];
      H = dyn->H[k];
      D = dyn->D[k];
      dl = dyn->path ? dyn->path : "--dyn";
      dline = dyn->line[k];
    } else {
      const double *d = ROW(Y, r);
      xd = d[0];
      H = d[1];
      D = d[2];
      dline = Y->row_line[r];
    }
    if (!(xd > 0.0) || !isfinite(xd)) {
      say(err, errlen, dl, dline, "generator on bus %u: x'_d must be > 0 (got %g)", bus, xd);
      goto fail;
    }
    if (!(H > 0.0) || !isfinite(H)) {
      say(err, errlen, dl, dline, "generator on bus %u: H must be > 0 (got %g)", bus, H);
      goto fail;
    }
    if (!(D >= 0.0) || !isfinite(D)) {
      say(err, errlen, dl, dline, "generator on bus %u: D must be >= 0 (got %g)", bus, D);
      goto fail;
    }
    vsm_grid_gen *gg = &net->g.gen[ng];
    gg->bus = (size_t)idx[br];
    gg->Pg = gr[PG];
    gg->Qg = gr[QG];
    gg->Vg = gr[VG];
    gg->xd = xd;
    gg->H = H;
    gg->D = D;
    net->gen_line[ng] = line;
    net->gen_row[ng] = r;
    ng++;
  }
  net->g.ng = ng;
  if (dyn)
    for (size_t k = 0; k < dyn->n; k++) {
      long br = find_row(map, nbr, (double)dyn->bus[k]);
      if (br < 0 || gen_at[br] < 0)
        note_f(note, nctx, "%s:%d: bus %u has no generator in service: row ignored",
               dyn->path ? dyn->path : "--dyn", dyn->line[k], dyn->bus[k]);
    }
  if (ng < 2) {
    say(err, errlen, L, G->line, "mpc.gen: %zu generator(s) in service, a scenario needs at least 2",
        ng);
    goto fail;
  }
  for (size_t i = 0; i < nb; i++)
    if (net->g.bus[i].type == VSM_GRID_PV) {
      int has = 0;
      for (size_t k = 0; k < ng; k++)
        has |= net->g.gen[k].bus == i;
      if (!has)
        note_f(note, nctx, "%s:%d: PV bus %u has no generator in service: treated as PQ", L,
               net->bus_line[i], net->bus_id[i]);
    }
  size_t lost = 0;
  int isl = vsm_grid_islanded(&net->g, &lost);
  if (isl == VSM_ENOMEM) {
    rc = VSM_ENOMEM;
    say(err, errlen, L, 0, "out of memory");
    goto fail;
  }
  if (isl) {
    say(err, errlen, L, net->bus_line[lost],
        "islanded network: bus %u is not connected to bus %u", net->bus_id[lost],
        net->bus_id[0]);
    goto fail;
  }
  free(map);
  free(idx);
  free(gen_at);
  return VSM_OK;
fail:
  if (rc != VSM_ENOMEM)
    rc = VSM_EINVAL;
  free(map);
  free(idx);
  free(gen_at);
  vsm_case_net_free(net);
  return rc;
}

/* ------------------------------------------------------------------------------------------ */
/* The swing network                                                                          */

void vsm_case_swing_free(vsm_case_swing *sw) {
  if (!sw)
    return;
  free(sw->id);
  free(sw->E);
  free(sw->Yred);
  free(sw->K);
  free(sw->phi);
  free(sw->P);
  free(sw->M);
  free(sw->D);
  memset(sw, 0, sizeof *sw);
}

int vsm_case_swing_build(const vsm_case *c, vsm_case_net *net, bool solve_pf,
                         vsm_case_swing *sw, vsm_case_note_fn note, void *nctx, char *err,
                         size_t errlen) {
  memset(sw, 0, sizeof *sw);
  if (err && errlen)
    err[0] = 0;
  const char *L = c->path ? c->path : "case";
  vsm_grid *g = &net->g;
  size_t nb = g->nb, ng = g->ng;
  int rc = VSM_ENOMEM;
  double complex *Y = malloc(nb * nb * sizeof *Y);
  sw->n = ng;
  sw->id = malloc(ng * sizeof *sw->id);
  sw->E = malloc(ng * sizeof *sw->E);
  sw->Yred = malloc(ng * ng * sizeof *sw->Yred);
  sw->K = malloc(ng * ng * sizeof *sw->K);
  sw->phi = malloc(ng * ng * sizeof *sw->phi);
  sw->P = malloc(ng * sizeof *sw->P);
  sw->M = malloc(ng * sizeof *sw->M);
  sw->D = malloc(ng * sizeof *sw->D);
  if (!Y || !sw->id || !sw->E || !sw->Yred || !sw->K || !sw->phi || !sw->P || !sw->M || !sw->D) {
    say(err, errlen, L, 0, "out of memory");
    goto fail;
  }
  rc = VSM_EINVAL;
  size_t bad = 0;
  if (vsm_grid_ybus(g, Y, &bad) != VSM_OK) {
    say(err, errlen, L, c->branch.line, "mpc.branch: branch %zu cannot enter Ybus", bad + 1);
    goto fail;
  }
  size_t worst = 0;
  sw->mismatch_case = vsm_grid_mismatch(g, Y, &worst);
  sw->mismatch_bus = net->bus_id[worst];
  sw->mismatch = sw->mismatch_case;
  sw->pf_iterations = -1;
  if (solve_pf) {
    note_f(note, nctx, "%s: power flow: Newton-Raphson from the case's Vm, Va; Q limits ignored",
           L);
    vsm_grid_pf_info info;
    rc = vsm_grid_powerflow(g, Y, CASE_PF_TOL, CASE_PF_MAXIT, &info);
    if (rc == VSM_ENOMEM) {
      say(err, errlen, L, 0, "out of memory");
      goto fail;
    }
    if (rc != VSM_OK) {
      if (rc == VSM_EINVAL)
        say(err, errlen, L, c->bus.line,
            "power flow: the reference bus has no generator in service");
      else
        say(err, errlen, L, c->bus.line,
            "power flow did not converge (mismatch %.3g pu after %d iterations)", info.mismatch,
            info.iterations);
      rc = VSM_EINVAL;
      goto fail;
    }
    sw->pf_iterations = info.iterations;
    sw->mismatch = vsm_grid_mismatch(g, Y, &worst);
    rc = VSM_EINVAL;
  } else if (!(sw->mismatch_case <= VSM_CASE_MAX_MISMATCH)) {
    say(err, errlen, L, net->bus_line[worst],
        "the case's power flow solution has a bus power mismatch of %.3g pu at bus %u, above "
        "%g pu (solve the power flow first: --solve-pf)",
        sw->mismatch_case, sw->mismatch_bus, VSM_CASE_MAX_MISMATCH);
    goto fail;
  }
  rc = vsm_grid_reduce(g, Y, sw->E, sw->Yred);
  if (rc == VSM_ENOMEM) {
    say(err, errlen, L, 0, "out of memory");
    goto fail;
  }
  if (rc != VSM_OK) {
    say(err, errlen, L, c->bus.line,
        "singular reduction: the bus admittance matrix with loads and x'_d cannot be factorised");
    rc = VSM_EINVAL;
    goto fail;
  }
  for (size_t i = 0; i < ng; i++) {
    sw->id[i] = net->bus_id[g->gen[i].bus];
    for (size_t j = 0; j < i; j++) {
      double complex a = sw->Yred[i * ng + j], b = sw->Yred[j * ng + i];
      if (!(cabs(a - b) <= CASE_RECIPROCITY_TOL * fmax(cabs(a), cabs(b)))) {
        int line = c->branch.line;
        for (size_t r = 0; r < c->branch.rows; r++)
          if (ROW(&c->branch, r)[SHIFT] != 0.0 && ROW(&c->branch, r)[BR_STATUS] != 0.0) {
            line = c->branch.row_line[r];
            break;
          }
        say(err, errlen, L, line,
            "the reduced network is not reciprocal (phase shifter?): Y_red between buses %u "
            "and %u differs by direction, and scenario edges are symmetric",
            sw->id[j], sw->id[i]);
        goto fail;
      }
    }
  }
  vsm_grid_swing(g, c->ref_freq, sw->E, sw->Yred, sw->K, sw->phi, sw->P, sw->M, sw->D);
  for (size_t k = 0; k < ng * ng; k++)
    if (!isfinite(sw->K[k]) || !isfinite(sw->phi[k])) {
      say(err, errlen, L, c->bus.line, "singular reduction: non-finite reduced admittance");
      goto fail;
    }
  /* The scenario's coupling K sin(. - phi) holds |phi| < pi/2 only (a transfer admittance
   * with a positive imaginary part, as a reduced network of inductive lines has). */
  for (size_t i = 0; i < ng; i++)
    for (size_t j = i + 1; j < ng; j++)
      if (sw->K[i * ng + j] > 0.0 && !(fabs(sw->phi[i * ng + j]) < M_PI / 2.0)) {
        say(err, errlen, L, c->bus.line,
            "the reduced network couples buses %u and %u with phi = %.6g rad, outside "
            "(-pi/2, pi/2) (a capacitive transfer admittance), which a scenario cannot hold",
            sw->id[i], sw->id[j], sw->phi[i * ng + j]);
        goto fail;
      }
  for (size_t i = 0; i < ng; i++)
    if (!isfinite(sw->P[i]) || !isfinite(creal(sw->E[i])) || !isfinite(cimag(sw->E[i]))) {
      say(err, errlen, L, net->gen_line[i], "generator on bus %u: non-finite EMF or power",
          sw->id[i]);
      goto fail;
    }
  free(Y);
  return VSM_OK;
fail:
  if (rc != VSM_ENOMEM)
    rc = VSM_EINVAL; /* a sub-step's VSM_OK must not leak out of a failure */
  free(Y);
  vsm_case_swing_free(sw);
  return rc;
}
