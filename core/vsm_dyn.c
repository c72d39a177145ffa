/* vsm_dyn: the dynamic-data CSV reader and the estimating rules; see vsm_dyn.h. Line by line:
 * a row is split at its commas, and the first row that is not four numbers may be the header. */
#include "vsm_dyn.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_file.h"
#include "vsm_status.h"

#define DYN_MAX_FILE (64u * 1024u * 1024u) /* largest dynamic-data file read, bytes */

void vsm_dyn_free(vsm_dyn *d) {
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

int vsm_dyn_parse(const char *text, size_t len, const char *label, vsm_dyn *d,
                       char *err, size_t errlen) {
  static const char *names[4] = {"bus", "xd_prime", "H", "D"};
  memset(d, 0, sizeof *d);
  if (err && errlen)
    err[0] = 0;
  if (!label)
    label = "dyn.csv";
  size_t cap = 16;
  d->path = strdup(label);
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
      vsm_file_say(err, errlen, label, lineno, "line longer than %zu characters", sizeof row - 1);
      goto fail;
    }
    memcpy(row, text + i, l);
    row[l] = 0;
    i = j + 1;
    if (memchr(row, '\0', l)) {
      vsm_file_say(err, errlen, label, lineno, "NUL character");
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
      vsm_file_say(err, errlen, label, lineno, "row has %d fields, expected 4 (bus,xd_prime,H,D)",
                   nf);
      goto fail;
    }
    for (int k = 0; k < 4; k++)
      if (field_num(f[k], &v[k]) != 0) {
        vsm_file_say(err, errlen, label, lineno, "%s is not a finite number", names[k]);
        goto fail;
      }
    if (!(v[0] >= 1.0 && v[0] <= 4294967295.0 && v[0] == floor(v[0]))) {
      vsm_file_say(err, errlen, label, lineno, "bus must be a positive integer (got %g)", v[0]);
      goto fail;
    }
    for (size_t k = 0; k < d->n; k++)
      if (d->bus[k] == (unsigned)v[0]) {
        vsm_file_say(err, errlen, label, lineno, "bus %u given twice (first at line %d)", d->bus[k],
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
    vsm_file_say(err, errlen, label, lineno, "no data rows (expected bus,xd_prime,H,D)");
    goto fail;
  }
  return VSM_OK;
fail:
  if (rc == VSM_ENOMEM)
    vsm_file_say(err, errlen, label, 0, "out of memory");
  vsm_dyn_free(d);
  return rc;
}

int vsm_dyn_load(const char *path, vsm_dyn *d, char *err, size_t errlen) {
  memset(d, 0, sizeof *d);
  size_t len = 0;
  char *text;
  if (vsm_file_text(path, DYN_MAX_FILE, &text, &len, err, errlen) != VSM_OK)
    return VSM_EIO;
  int rc = vsm_dyn_parse(text, len, path, d, err, errlen);
  free(text);
  return rc;
}

int vsm_dyn_rule_parse(const char *name, vsm_dyn_rule *rule) {
  if (name && strcmp(name, "none") == 0) {
    *rule = VSM_DYN_RULE_NONE;
    return VSM_OK;
  }
  if (name && strcmp(name, "nishikawa-motter") == 0) {
    *rule = VSM_DYN_RULE_NISHIKAWA_MOTTER;
    return VSM_OK;
  }
  return VSM_EINVAL;
}

const char *vsm_dyn_rule_name(vsm_dyn_rule rule) {
  switch (rule) {
  case VSM_DYN_RULE_NONE: return "none";
  case VSM_DYN_RULE_NISHIKAWA_MOTTER: return "nishikawa-motter";
  }
  return "?";
}

int vsm_dyn_estimate(vsm_dyn_rule rule, double Pg, double *xd, double *H, double *D) {
  if (rule != VSM_DYN_RULE_NISHIKAWA_MOTTER || !isfinite(Pg))
    return VSM_EINVAL;
  double a = fabs(Pg);
  /* At Pg = 0 the power law is infinite and the min() gives 1 pu; said explicitly rather than
   * left to pow(0, -1.3) = inf. */
  *xd = a > 0.0 ? fmin(1.0, 92.8 * pow(a, -1.3)) : 1.0;
  *H = fmax(0.1, 0.04 * a);
  *D = 50.0;
  return VSM_OK;
}
