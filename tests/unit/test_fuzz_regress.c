/* test_fuzz_regress: the inputs kept from fuzzing (tests/data/fuzz/corpus: a minimised corpus;
 * tests/data/fuzz/crashers: inputs that once crashed or broke a contract) and the fuzzer's
 * seeds that are repository files (the .json files of scenarios/ and tests/data/scenarios/,
 * which the build copies into <build>/fuzz-seeds/scenario) replayed under the normal build, so a fixed
 * bug stays fixed without clang or libFuzzer.
 *
 * Every file goes through vsm_scenario_load(), which must return VSM_OK (and no message) or
 * VSM_EINVAL / VSM_EIO with one non-empty line starting "<path>:"; then through the fuzz
 * target's whole check (tests/fuzz/fuzz_scenario.c, included here: parse, plan and
 * equilibrium, links, events.csv round trip and replay), which must report no broken
 * contract. Crashes show up as this program crashing (run it under -fsanitize=address,
 * undefined to see memory errors). Needs VSM_SOURCE_DIR and VSM_BUILD_DIR (ctest sets them;
 * defaults "." and "build"). */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "../fuzz/fuzz_scenario.c"
#include "vsm_scenario.h"
#include "vsm_status.h"
#include "vsm_test.h"

#define MAX_INPUT (1u << 20) /* kept inputs are small; refuse to replay anything bigger */

static const char *source_dir(void) {
  const char *d = getenv("VSM_SOURCE_DIR");
  return d && d[0] ? d : ".";
}

static const char *build_dir(void) {
  const char *d = getenv("VSM_BUILD_DIR");
  return d && d[0] ? d : "build";
}

static int cmp_name(const void *a, const void *b) {
  return strcmp(*(char *const *)a, *(char *const *)b);
}

/* Sorted names of the regular files in dir (no dot files); NULL-terminated, caller frees.
 * *ok is 0 when the directory cannot be opened. */
static char **list_dir(const char *dir, size_t *count, int *ok) {
  *count = 0;
  *ok = 0;
  DIR *d = opendir(dir);
  if (!d)
    return NULL;
  *ok = 1;
  size_t n = 0, cap = 64;
  char **v = malloc(cap * sizeof *v);
  struct dirent *de;
  while (v && (de = readdir(d)) != NULL) {
    if (de->d_name[0] == '.')
      continue;
    char path[4096];
    struct stat st;
    snprintf(path, sizeof path, "%s/%s", dir, de->d_name);
    if (stat(path, &st) != 0 || !S_ISREG(st.st_mode))
      continue;
    if (n + 1 >= cap) {
      char **nv = realloc(v, 2 * cap * sizeof *v);
      if (!nv)
        break;
      v = nv;
      cap *= 2;
    }
    v[n] = malloc(strlen(de->d_name) + 1);
    if (!v[n])
      break;
    strcpy(v[n++], de->d_name);
  }
  closedir(d);
  if (!v)
    return NULL;
  v[n] = NULL;
  qsort(v, n, sizeof *v, cmp_name);
  *count = n;
  return v;
}

static void free_list(char **v) {
  if (!v)
    return;
  for (size_t i = 0; v[i]; i++)
    free(v[i]);
  free(v);
}

static unsigned char *read_all(const char *path, size_t *len) {
  *len = 0;
  FILE *f = fopen(path, "rb");
  if (!f)
    return NULL;
  unsigned char *buf = malloc(MAX_INPUT + 1);
  size_t got = buf ? fread(buf, 1, MAX_INPUT + 1, f) : 0;
  fclose(f);
  if (!buf || got > MAX_INPUT) {
    free(buf);
    return NULL;
  }
  *len = got;
  return buf;
}

/* The loader's contract for one file. */
static void check_loader(const char *path, const char *name) {
  vsm_scenario s;
  char err[1024];
  memset(err, 'x', sizeof err);
  int rc = vsm_scenario_load(path, &s, err, sizeof err);
  CHECK(memchr(err, '\0', sizeof err) != NULL, "%s: message not terminated", name);
  err[sizeof err - 1] = '\0';
  CHECK(rc == VSM_OK || rc == VSM_EINVAL || rc == VSM_EIO, "%s: load returned %d (%s)", name, rc,
        err);
  if (rc == VSM_OK) {
    CHECK(err[0] == '\0', "%s: message on success: %s", name, err);
    CHECK(s.path && strcmp(s.path, path) == 0, "%s: path not kept", name);
    CHECK(s.n >= 2 && s.steps >= 1, "%s: accepted with n %zu, steps %ld", name, s.n, s.steps);
    vsm_scenario_free(&s);
    return;
  }
  size_t lp = strlen(path);
  CHECK(err[0] != '\0', "%s: rc %d without a message", name, rc);
  CHECK(strncmp(err, path, lp) == 0 && err[lp] == ':' && err[lp + 1] == ' ',
        "%s: message not prefixed with the path: %s", name, err);
  int one_line = 1;
  for (const char *p = err; *p; p++)
    if ((unsigned char)*p < 0x20 || *p == 0x7f)
      one_line = 0;
  CHECK(one_line, "%s: message is not one line: %s", name, err);
  CHECK(err[0] && err[lp] == ':' && err[lp + 2] != '\0', "%s: empty message after the label",
        name);
  vsm_scenario_free(&s); /* zeroed after a failure: freeing must be harmless */
}

/* Every file of base/sub (named sub/<file> in messages); returns how many. */
static size_t replay_dir(const char *base, const char *sub, int required) {
  char dir[2048];
  snprintf(dir, sizeof dir, "%s/%s", base, sub);
  size_t n = 0;
  int ok = 0;
  char **names = list_dir(dir, &n, &ok);
  if (required)
    CHECK(ok && n > 0, "%s: no inputs (set VSM_SOURCE_DIR and VSM_BUILD_DIR)", dir);
  for (size_t i = 0; names && names[i]; i++) {
    char path[4096], label[2300];
    snprintf(path, sizeof path, "%s/%s", dir, names[i]);
    snprintf(label, sizeof label, "%s/%s", sub, names[i]);
    check_loader(path, label);
    size_t len = 0;
    unsigned char *buf = read_all(path, &len);
    CHECK(buf != NULL, "%s: cannot read (or larger than %u bytes)", label, MAX_INPUT);
    if (buf) {
      char why[1024] = "";
      int bad = vsm_fuzz_one(buf, len, why, sizeof why);
      CHECK(!bad, "%s: fuzz contract broken: %s", label, why);
      free(buf);
    }
  }
  free_list(names);
  return n;
}

/* The loader on something that opens but cannot be read (a directory): VSM_EIO, one line. */
static void test_unreadable(void) {
  char dir[2048];
  snprintf(dir, sizeof dir, "%s/tests/data/fuzz/corpus", source_dir());
  vsm_scenario s;
  char err[1024] = "";
  int rc = vsm_scenario_load(dir, &s, err, sizeof err);
  CHECK(rc == VSM_EIO || rc == VSM_EINVAL, "directory: load returned %d (%s)", rc, err);
  CHECK(strncmp(err, dir, strlen(dir)) == 0 && err[strlen(dir)] == ':',
        "directory: message not prefixed: %s", err);
  char missing[2100];
  snprintf(missing, sizeof missing, "%s/no-such-file.json", dir);
  rc = vsm_scenario_load(missing, &s, err, sizeof err);
  CHECK(rc == VSM_EIO, "missing file: load returned %d (%s)", rc, err);
  CHECK(strncmp(err, missing, strlen(missing)) == 0 && err[strlen(missing)] == ':',
        "missing file: message not prefixed: %s", err);
}

int main(void) {
  char kept[2048];
  snprintf(kept, sizeof kept, "%s/tests/data/fuzz", source_dir());
  size_t nc = replay_dir(kept, "corpus", 1);
  size_t nx = replay_dir(kept, "crashers", 0);
  size_t ns = replay_dir(build_dir(), "fuzz-seeds/scenario", 1);
  test_unreadable();
  printf("fuzz regress: %zu corpus inputs, %zu crashers, %zu scenario files\n", nc, nx, ns);
  return vsm_test_done();
}
