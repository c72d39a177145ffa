/* vsm-json: print the values at dotted paths of a JSON file, one line per path, so the launch
 * scripts and the tests read summary.json, scenario files and the tools' --json output with one
 * reader (no python, no grep on JSON text):
 *   vsm-json summary.json peak_abs_omega nodes.0.p_m delay.links
 *   vsm-analyze case.json --json | vsm-json - least_damped.damping      (- is stdin)
 * A path component is an object key, or an array index when the value so far is an array
 * ("nodes.0.p_m"), and "*" stands for every element of an array or member of an object: its
 * values print on the path's one line, separated by spaces ("nodes.*.zero_crossings" -> "3 2 3").
 * The empty path is the whole document. Numbers print with %.17g (they read
 * back as the same double), strings raw, null as "null", true/false, objects and arrays as
 * compact JSON (--shortest: numbers as Python's repr writes them, for labels). A path that does not exist prints nothing (or --default's text) and makes the
 * exit status 1, with a message naming the file and the path. Exit 2 on a usage error or a file
 * that cannot be read or is not JSON. */
#include <cjson/cJSON.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_cli.h"
#include "vsm_jsonout.h"
#include "vsm_log.h"

#define MAX_FILE (64u << 20) /* bytes: far above any summary or scenario */

static void usage(FILE *f) {
  fprintf(f,
          "usage: vsm-json [--default TEXT] [--shortest] FILE PATH...\n"
          "Print the value at each dotted PATH of the JSON FILE (- for stdin), one line per\n"
          "PATH.\n"
          "A component is an object key or, inside an array, an index (nodes.0.p_m); \"*\"\n"
          "is every element of an array or member of an object, their values on the path's\n"
          "line separated by spaces (nodes.*.zero_crossings); the empty path is the whole\n"
          "document. Numbers print with %%.17g, strings raw, null as \"null\", true/false,\n"
          "objects and arrays as compact JSON.\n"
          "  -d, --default TEXT  print TEXT for a path that does not exist, and do not count\n"
          "                      it as an error (default: print nothing, exit 1)\n"
          "  -s, --shortest      numbers in the fewest digits that read back the same, as\n"
          "                      Python's repr writes them (3.0, 0.1, 1e-05), e.g. for labels\n"
          "  -h, --help          this text\n"
          "Exit status: 0 every path found, 1 a path does not exist, 2 usage error or FILE\n"
          "unreadable or not JSON.\n");
}

/* The whole file as a NUL-terminated string, NULL with a message on failure. */
static char *slurp(const char *path) {
  FILE *f = strcmp(path, "-") ? fopen(path, "rb") : stdin;
  if (!f) {
    VSM_ERROR("%s: cannot read", path);
    return NULL;
  }
  size_t cap = 1 << 16, n = 0;
  char *buf = malloc(cap);
  while (buf) {
    n += fread(buf + n, 1, cap - 1 - n, f);
    if (n < cap - 1 || ferror(f))
      break;
    if (cap >= MAX_FILE) {
      VSM_ERROR("%s: larger than %u MB", path, MAX_FILE >> 20);
      free(buf);
      buf = NULL;
      break;
    }
    char *nb = realloc(buf, cap * 2);
    if (!nb) {
      free(buf);
      buf = NULL;
      break;
    }
    buf = nb;
    cap *= 2;
  }
  if (buf && ferror(f)) {
    VSM_ERROR("%s: read error", path);
    free(buf);
    buf = NULL;
  }
  if (f != stdin)
    fclose(f);
  if (buf)
    buf[n] = 0;
  return buf;
}

/* The values at toks[0..ntok) below cur, appended to out (at most cap); -1 if the path does
 * not exist (below any element, for a "*" component), -2 if more than cap values match. */
static int collect(const cJSON *cur, char **toks, int ntok, const cJSON **out, int *nout, int cap) {
  for (int k = 0; k < ntok; k++) {
    const char *tok = toks[k];
    if (!strcmp(tok, "*") && (cJSON_IsArray(cur) || cJSON_IsObject(cur))) {
      const cJSON *e;
      cJSON_ArrayForEach(e, cur) {
        int rc = collect(e, toks + k + 1, ntok - k - 1, out, nout, cap);
        if (rc != 0)
          return rc;
      }
      return 0;
    }
    char *end;
    long idx = strtol(tok, &end, 10);
    if (*end == 0 && cJSON_IsArray(cur))
      cur = idx >= 0 && idx < cJSON_GetArraySize(cur) ? cJSON_GetArrayItem(cur, (int)idx) : NULL;
    else
      cur = cJSON_GetObjectItemCaseSensitive(cur, tok);
    if (!cur)
      return -1;
  }
  if (*nout >= cap)
    return -2;
  out[(*nout)++] = cur;
  return 0;
}

static int shortest; /* --shortest */

/* x in the fewest digits that read back as x, in Python's repr style: fixed notation for
 * decimal exponents in [-4, 16), with ".0" if there is no fraction (3.0, 0.1, 1e-05, 1e+16) */
static void print_shortest(double x) {
  if (!isfinite(x)) { /* cJSON never holds these; for completeness */
    printf("%s", isnan(x) ? "nan" : x > 0 ? "inf" : "-inf");
    return;
  }
  char e[40];
  for (int p = 1; p <= 17; p++) {
    snprintf(e, sizeof e, "%.*e", p - 1, x);
    if (strtod(e, NULL) == x || p == 17) {
      int exp = atoi(strchr(e, 'e') + 1);
      if (exp >= -4 && exp < 16) {
        int dec = p - 1 - exp > 0 ? p - 1 - exp : 0;
        printf("%.*f%s", dec, x, dec ? "" : ".0");
      } else {
        char *m = strchr(e, 'e');
        *m = 0;
        printf("%se%c%02d", e, exp < 0 ? '-' : '+', exp < 0 ? -exp : exp);
      }
      return;
    }
  }
}

static int print_value(const cJSON *v) {
  if (cJSON_IsNumber(v) && shortest)
    print_shortest(v->valuedouble);
  else if (cJSON_IsNumber(v))
    printf("%.17g", v->valuedouble);
  else if (cJSON_IsString(v))
    printf("%s", v->valuestring);
  else if (cJSON_IsNull(v))
    printf("null");
  else if (cJSON_IsBool(v))
    printf("%s", cJSON_IsTrue(v) ? "true" : "false");
  else {
    char *t = vsm_json_print((cJSON *)v, 0); /* our own parse: its numbers become their exact text */
    if (!t)
      return -1;
    printf("%s", t);
    free(t);
  }
  return 0;
}

/* Print root[path] as one line; 0 ok, 1 no such path (nothing printed), 2 failure. */
static int print_path(const char *file, const cJSON *root, const char *path, const char *dflt) {
  enum { MAX_TOK = 64, MAX_VAL = 1 << 16 };
  static const cJSON *vals[MAX_VAL];
  char *copy = strdup(path), *save = NULL, *toks[MAX_TOK];
  int ntok = 0, nval = 0, rc;
  if (!copy)
    return 2;
  for (char *tok = strtok_r(copy, ".", &save); tok; tok = strtok_r(NULL, ".", &save)) {
    if (ntok == MAX_TOK) {
      VSM_ERROR("%s: path %s has more than %d components", file, path, MAX_TOK);
      free(copy);
      return 2;
    }
    toks[ntok++] = tok;
  }
  rc = collect(root, toks, ntok, vals, &nval, MAX_VAL);
  free(copy);
  if (rc == -2) {
    VSM_ERROR("%s: more than %d values at %s", file, MAX_VAL, path);
    return 2;
  }
  if (rc == -1) {
    if (dflt) {
      printf("%s\n", dflt);
      return 0;
    }
    VSM_ERROR("%s: no value at %s", file, path);
    return 1;
  }
  for (int k = 0; k < nval; k++) {
    if (k)
      putchar(' ');
    if (print_value(vals[k]) != 0) {
      VSM_ERROR("out of memory");
      return 2;
    }
  }
  putchar('\n');
  return 0;
}

int main(int argc, char **argv) {
  vsm_log_init("vsm-json", VSM_LOG_INFO);
  static const struct option opts[] = {{"default", required_argument, NULL, 'd'},
                                       {"shortest", no_argument, NULL, 's'},
                                       {"help", no_argument, NULL, 'h'},
                                       {NULL, 0, NULL, 0}};
  const char *dflt = NULL;
  int c;
  char err[1024];
  /* "+": options only before FILE, so a path may start with '-' */
  while ((c = vsm_cli_options(argc, argv, "+:d:sh", opts, err, sizeof err)) != -1) {
    switch (c) {
    case 'd': dflt = optarg; break;
    case 's': shortest = 1; break;
    case 'h': usage(stdout); return 0;
    default: VSM_ERROR("%s", err); return 2; /* '?': a usage error */
    }
  }
  if (vsm_cli_operands(argc, 2, -1, "FILE and at least one PATH", err, sizeof err) != 0) {
    VSM_ERROR("%s", err);
    return 2;
  }
  const char *file = argv[optind];
  char *text = slurp(file);
  if (!text)
    return 2;
  cJSON *root = cJSON_Parse(text);
  free(text);
  if (!root) {
    VSM_ERROR("%s: not JSON", file);
    return 2;
  }
  int rc = 0;
  for (int k = optind + 1; k < argc && rc != 2; k++) {
    int r = print_path(file, root, argv[k], dflt);
    if (r > rc)
      rc = r;
  }
  cJSON_Delete(root);
  if (fflush(stdout) != 0) {
    VSM_ERROR("cannot write the output");
    rc = 2;
  }
  return rc;
}
