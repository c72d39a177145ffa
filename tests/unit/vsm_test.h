/* vsm_test: a minimal check harness for the unit tests. CHECK records a failure with its
 * location and goes on; vsm_test_done() prints "N passed, M failed" and returns the exit code. */
#ifndef VSM_TEST_H
#define VSM_TEST_H

#include <math.h>
#include <stdio.h>

static int vsm_test_passed, vsm_test_failed;

#define CHECK(cond, ...)                                                                      \
  do {                                                                                        \
    if (cond) {                                                                               \
      vsm_test_passed++;                                                                      \
    } else {                                                                                  \
      vsm_test_failed++;                                                                      \
      fprintf(stderr, "%s:%d: check failed: %s: ", __FILE__, __LINE__, #cond);                \
      fprintf(stderr, __VA_ARGS__);                                                           \
      fputc('\n', stderr);                                                                    \
    }                                                                                         \
  } while (0)

#define CHECK_NEAR(a, b, tol, what)                                                           \
  CHECK(fabs((double)(a) - (double)(b)) <= (tol), "%s: %.17g vs %.17g (tol %g)", what,       \
        (double)(a), (double)(b), (double)(tol))

static inline int vsm_test_done(void) {
  printf("%d passed, %d failed\n", vsm_test_passed, vsm_test_failed);
  return vsm_test_failed ? 1 : 0;
}

#endif
