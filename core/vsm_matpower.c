/* vsm_matpower: the MATPOWER case reader; see vsm_matpower.h. A cursor walks the text once,
 * statement by statement; matrices grow as they are read, and their column counts are checked
 * row by row, so an error names the row's line. */
#include "vsm_matpower.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_file.h"
#include "vsm_status.h"

#define MATPOWER_MAX_FILE (64u * 1024u * 1024u) /* largest case file read, bytes */

typedef struct {
  const char *s; /* NUL-terminated */
  size_t n, i;
  int line;
  const char *label;
  char *err;
  size_t errlen;
} cur;

static int at(const cur *c, size_t k) {
  return c->i + k < c->n ? (unsigned char)c->s[c->i + k] : 0;
}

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
static int matrix(cur *c, const char *name, vsm_matpower_matrix *m, size_t need, int exact) {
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
      vsm_file_say(c->err, c->errlen, c->label, open_line, "mpc.%s: no closing ']'", name);
      goto fail;
    }
    if (ch == ';' || ch == '\n' || ch == ']') {
      if (in_row) {
        if (need && (in_row < need || (exact && in_row != need))) {
          vsm_file_say(c->err, c->errlen, c->label, row_line,
                       "mpc.%s row has %zu columns, expected %s%zu", name, in_row,
                       exact ? "" : "at least ", need);
          goto fail;
        }
        if (g.nr == 0) {
          cols = in_row;
        } else if (in_row != cols) {
          vsm_file_say(c->err, c->errlen, c->label, row_line,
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
        vsm_file_say(c->err, c->errlen, c->label, open_line,
                     "mpc.%s: no closing ']' before line %d", name, c->line);
      else
        vsm_file_say(c->err, c->errlen, c->label, c->line, "mpc.%s: expected a number, got '%s'",
                     name, quote(c, q, sizeof q));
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
  vsm_file_say(c->err, c->errlen, c->label, open_line, "mpc.%s: no closing '}'", name);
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
      vsm_file_say(c->err, c->errlen, c->label, line, "mpc.%s: unterminated string", name);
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

void vsm_matpower_free(vsm_matpower *c) {
  if (!c)
    return;
  free(c->path);
  vsm_matpower_matrix *ms[] = {&c->bus, &c->gen, &c->branch, &c->gen_dyn};
  for (size_t k = 0; k < 4; k++) {
    free(ms[k]->v);
    free(ms[k]->row_line);
  }
  memset(c, 0, sizeof *c);
}

static int check_cols(const vsm_matpower *c, const vsm_matpower_matrix *m, const char *name,
                      size_t need, int exact, char *err, size_t errlen) {
  if (!m->present)
    return VSM_OK;
  if (m->rows == 0) {
    vsm_file_say(err, errlen, c->path, m->line, "mpc.%s has no rows", name);
    return VSM_EINVAL;
  }
  if (m->cols < need || (exact && m->cols != need)) {
    vsm_file_say(err, errlen, c->path, m->row_line[0], "mpc.%s row has %zu columns, expected %s%zu",
                 name, m->cols, exact ? "" : "at least ", need);
    return VSM_EINVAL;
  }
  return VSM_OK;
}

int vsm_matpower_parse(const char *text, size_t len, const char *label, vsm_matpower *c, char *err,
                   size_t errlen) {
  memset(c, 0, sizeof *c);
  if (err && errlen)
    err[0] = 0;
  if (!label)
    label = "case";
  char *buf = malloc(len + 1);
  if (!buf) {
    vsm_file_say(err, errlen, label, 0, "out of memory");
    return VSM_ENOMEM;
  }
  memcpy(buf, text, len);
  buf[len] = 0;
  c->path = strdup(label);
  if (!c->path) {
    free(buf);
    vsm_file_say(err, errlen, label, 0, "out of memory");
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
      vsm_file_say(err, errlen, label, k.line, "expected 'mpc.<field> = ...', got '%s'",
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
      vsm_file_say(err, errlen, label, k.line, "mpc.%s: expected '=', got '%s'", name,
          quote(&k, q, sizeof q));
      goto fail;
    }
    k.i++;
    skip(&k, 0);
    vsm_matpower_matrix *m = strcmp(name, "bus") == 0      ? &c->bus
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
        vsm_file_say(err, errlen, label, line, "mpc.%s given twice (first at line %d)", name,
                     m->line);
        goto fail;
      }
      if (ch != '[') {
        vsm_file_say(err, errlen, label, line, "mpc.%s must be a matrix [ ... ]", name);
        goto fail;
      }
      size_t need = m == &c->bus      ? VSM_MATPOWER_BUS_COLS
                    : m == &c->gen    ? VSM_MATPOWER_GEN_COLS
                    : m == &c->branch ? VSM_MATPOWER_BRANCH_COLS
                                      : VSM_MATPOWER_GEN_DYN_COLS;
      if ((rc = matrix(&k, name, m, need, m == &c->gen_dyn)) != VSM_OK)
        goto fail;
      rc = VSM_EINVAL;
    } else if (scalar_line) {
      if (*scalar_line) {
        vsm_file_say(err, errlen, label, line, "mpc.%s given twice (first at line %d)", name,
            *scalar_line);
        goto fail;
      }
      double v;
      if (number(&k, &v) != 0) {
        vsm_file_say(err, errlen, label, line, "mpc.%s must be a number, got '%s'", name,
            quote(&k, q, sizeof q));
        goto fail;
      }
      if (!isfinite(v) || !(v > 0.0)) {
        vsm_file_say(err, errlen, label, line, "mpc.%s must be > 0 (got %g)", name, v);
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
        vsm_file_say(err, errlen, label, line, "mpc.version given twice (first at line %d)",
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
          vsm_file_say(err, errlen, label, line, "mpc.version must be '2'");
          goto fail;
        }
        snprintf(ver, sizeof ver, "%g", v);
      }
      if (strcmp(ver, "2") != 0) {
        vsm_file_say(err, errlen, label, line,
            "MATPOWER case format version '%s' is not supported (only version 2)", ver);
        goto fail;
      }
    } else { /* another field: read its value and drop it */
      if (ch == '[') {
        vsm_matpower_matrix tmp = {0};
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
          vsm_file_say(err, errlen, label, line, "mpc.%s: unsupported value '%s'", name,
              quote(&k, q, sizeof q));
          goto fail;
        }
      }
      rc = VSM_EINVAL;
    }
    skip(&k, 0);
    ch = at(&k, 0);
    if (k.i < k.n && ch != ';' && ch != ',' && ch != '\n') {
      vsm_file_say(err, errlen, label, k.line, "mpc.%s: expected ';' or a new line, got '%s'", name,
          quote(&k, q, sizeof q));
      goto fail;
    }
  }
  if (len > 0 && buf[len - 1] == '\n')
    k.line--; /* "end of file" is on the last line, not after it */
  c->lines = k.line;
  const struct {
    const vsm_matpower_matrix *m;
    const char *name;
  } need[] = {{&c->bus, "bus"}, {&c->gen, "gen"}, {&c->branch, "branch"}};
  if (!c->baseMVA_line) {
    vsm_file_say(err, errlen, label, k.line, "end of file: no mpc.baseMVA");
    goto fail;
  }
  for (size_t j = 0; j < 3; j++)
    if (!need[j].m->present) {
      vsm_file_say(err, errlen, label, k.line, "end of file: no mpc.%s matrix", need[j].name);
      goto fail;
    }
  if (check_cols(c, &c->bus, "bus", VSM_MATPOWER_BUS_COLS, 0, err, errlen) ||
      check_cols(c, &c->gen, "gen", VSM_MATPOWER_GEN_COLS, 0, err, errlen) ||
      check_cols(c, &c->branch, "branch", VSM_MATPOWER_BRANCH_COLS, 0, err, errlen) ||
      check_cols(c, &c->gen_dyn, "gen_dyn", VSM_MATPOWER_GEN_DYN_COLS, 1, err, errlen))
    goto fail;
  if (c->gen_dyn.present && c->gen_dyn.rows != c->gen.rows) {
    vsm_file_say(err, errlen, label, c->gen_dyn.line,
        "mpc.gen_dyn has %zu rows, expected one per mpc.gen row (%zu)", c->gen_dyn.rows,
        c->gen.rows);
    goto fail;
  }
  free(buf);
  return VSM_OK;
fail:
  if (rc == VSM_ENOMEM)
    vsm_file_say(err, errlen, label, 0, "out of memory");
  else
    rc = VSM_EINVAL; /* a sub-reader's VSM_OK must not leak out of a failure */
  free(buf);
  vsm_matpower_free(c);
  return rc;
}

int vsm_matpower_load(const char *path, vsm_matpower *c, char *err, size_t errlen) {
  memset(c, 0, sizeof *c);
  size_t len = 0;
  char *text;
  if (vsm_file_text(path, MATPOWER_MAX_FILE, &text, &len, err, errlen) != VSM_OK)
    return VSM_EIO;
  int rc = vsm_matpower_parse(text, len, path, c, err, errlen);
  free(text);
  return rc;
}
