/* test_fuzz_case_regress: the case-reader inputs kept from fuzzing (tests/data/fuzz/case_corpus:
 * hand-made seed-* files and a minimised corpus; tests/data/fuzz/case_crashers: inputs that once
 * crashed or broke a contract) and the fuzzer's seeds that are repository files (the .m files of
 * cases/ and tests/data/grid/, which the build copies into <build>/fuzz-seeds/case) replayed under the
 * normal build, so a fixed bug stays fixed without clang or libFuzzer.
 *
 * Every file goes through vsm_matpower_load(), which must return VSM_OK (no message) or
 * VSM_EINVAL / VSM_EIO with one line starting "<path>:", and through the fuzz target's whole
 * check (tests/fuzz/fuzz_case.c, included here: parse, CSV, network, reduction with and without
 * the power flow), which must report no broken contract. Needs VSM_SOURCE_DIR and VSM_BUILD_DIR
 * (ctest sets them; defaults "." and "build"). */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "../fuzz/fuzz_case.c"
#include "vsm_test.h"

#define MAX_INPUT (1u << 20)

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

/* Every file of base/sub (named sub/<file> in messages); returns how many. */
static size_t replay_dir(const char *base, const char *sub, int required) {
  char dir[2048];
  snprintf(dir, sizeof dir, "%s/%s", base, sub);
  DIR *d = opendir(dir);
  if (required)
    CHECK(d != NULL, "%s: cannot open (set VSM_SOURCE_DIR and VSM_BUILD_DIR)", dir);
  if (!d)
    return 0;
  char *names[4096];
  size_t n = 0;
  struct dirent *de;
  while ((de = readdir(d)) != NULL && n < 4096) {
    if (de->d_name[0] == '.')
      continue;
    names[n] = malloc(strlen(de->d_name) + 1);
    if (names[n])
      strcpy(names[n++], de->d_name);
  }
  closedir(d);
  qsort(names, n, sizeof *names, cmp_name);
  if (required)
    CHECK(n > 0, "%s: no inputs", dir);
  for (size_t k = 0; k < n; k++) {
    char path[4200];
    snprintf(path, sizeof path, "%s/%s", dir, names[k]);
    struct stat st;
    if (stat(path, &st) != 0 || !S_ISREG(st.st_mode) || st.st_size > (off_t)MAX_INPUT) {
      free(names[k]);
      continue;
    }
    /* the loader's contract */
    vsm_matpower cs;
    char err[1024] = "";
    int rc = vsm_matpower_load(path, &cs, err, sizeof err);
    if (rc == VSM_OK) {
      CHECK(err[0] == 0, "%s/%s: message on success", sub, names[k]);
      vsm_matpower_free(&cs);
    } else {
      size_t l = strlen(path);
      CHECK((rc == VSM_EINVAL || rc == VSM_EIO) && strncmp(err, path, l) == 0 && err[l] == ':' &&
                !strchr(err, '\n'),
            "%s/%s: rc %d, message '%s'", sub, names[k], rc, err);
    }
    /* the fuzz target's whole check */
    FILE *f = fopen(path, "rb");
    unsigned char *buf = malloc(MAX_INPUT + 1);
    size_t len = f && buf ? fread(buf, 1, MAX_INPUT, f) : 0;
    if (f)
      fclose(f);
    char why[1024] = "";
    CHECK(buf && !vsm_fuzz_case_one(buf, len, why, sizeof why), "%s/%s: contract broken: %s",
          sub, names[k], why);
    free(buf);
    free(names[k]);
  }
  return n;
}

int main(void) {
  char kept[2048];
  snprintf(kept, sizeof kept, "%s/tests/data/fuzz", source_dir());
  size_t nc = replay_dir(kept, "case_corpus", 1);
  size_t nx = replay_dir(kept, "case_crashers", 0);
  size_t ns = replay_dir(build_dir(), "fuzz-seeds/case", 1);
  printf("case fuzz regress: %zu corpus inputs, %zu crashers, %zu case files\n", nc, nx, ns);
  return vsm_test_done();
}
