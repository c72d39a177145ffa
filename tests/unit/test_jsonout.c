/* test_jsonout: printed JSON holds every number exactly (core/vsm_jsonout.c). cJSON alone
 * prints 0.1 + 0.2 as 0.3, a number one ulp away; vsm_json_print gives 15 digits when they read
 * back as the same double and 17 otherwise, which is cJSON's own text wherever cJSON was exact,
 * leaves NaN and infinities cJSON's null, and prints a tree the same way twice. */
#include <cjson/cJSON.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_jsonout.h"
#include "vsm_test.h"

/* the value of a printed lone number, read as cJSON reads it */
static double reread(const char *text) {
  cJSON *j = cJSON_Parse(text);
  const double v = j && cJSON_IsNumber(j) ? j->valuedouble : NAN;
  cJSON_Delete(j);
  return v;
}

static char *print_one(double d) {
  cJSON *n = cJSON_CreateNumber(d);
  char *t = vsm_json_print(n, 0);
  cJSON_Delete(n);
  return t;
}

int main(void) {
  /* the defect: cJSON's own print of 0.1 + 0.2 is one ulp off */
  const double third = 0.1 + 0.2;
  cJSON *n = cJSON_CreateNumber(third);
  char *plain = cJSON_PrintUnformatted(n);
  cJSON_Delete(n);
  const int cjson_off = plain && reread(plain) != third;
  cJSON_free(plain);
  char *t = print_one(third);
  CHECK(t && strcmp(t, "0.30000000000000004") == 0, "0.1 + 0.2 prints as 0.30000000000000004 (got %s)", t ? t : "NULL");
  CHECK(t && reread(t) == third, "and reads back as the same double%s", cjson_off ? " (cJSON alone: not)" : "");
  cJSON_free(t);

  struct {
    double d;
    const char *want;
  } cases[] = {{0.1, "0.1"},       {0.001, "0.001"},    {-2.5, "-2.5"},   {1.0 / 3.0, "0.33333333333333331"},
               {1e-300, "1e-300"},  {5e-324, "4.94065645841247e-324"}, {7, "7"},  {-0.0, "-0"},
               {2.5e9, "2500000000"}, {3e15, "3e+15"},  {1e20, "1e+20"},  {NAN, "null"},
               {INFINITY, "null"}};
  for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
    t = print_one(cases[k].d);
    CHECK(t && strcmp(t, cases[k].want) == 0, "%.17g prints as %s (got %s)", cases[k].d, cases[k].want, t ? t : "NULL");
    cJSON_free(t);
  }

  /* many doubles over many magnitudes: exact, and cJSON's own text wherever that is exact */
  uint64_t x = 0x9E3779B97F4A7C15ull;
  int inexact = 0, differ = 0, cjson_inexact = 0;
  for (int k = 0; k < 200000; k++) {
    x ^= x << 13, x ^= x >> 7, x ^= x << 17;
    double d;
    if (k % 2) {
      memcpy(&d, &x, sizeof d); /* any bit pattern */
      if (!isfinite(d))
        continue;
    } else {
      d = ((double)(x >> 11) / 9007199254740992.0 - 0.5) * pow(10.0, (double)((int)(x % 41) - 20));
    }
    t = print_one(d);
    cJSON *c = cJSON_CreateNumber(d);
    char *own = cJSON_PrintUnformatted(c);
    cJSON_Delete(c);
    if (!t || reread(t) != d)
      inexact++;
    if (own && reread(own) != d)
      cjson_inexact++;
    else if (!own || !t || strcmp(own, t) != 0)
      differ++;
    cJSON_free(own);
    cJSON_free(t);
  }
  CHECK(inexact == 0, "200000 doubles read back exactly (%d did not)", inexact);
  CHECK(differ == 0, "the same text as cJSON's wherever cJSON's is exact (%d differ)", differ);
  printf("  (cJSON alone was inexact for %d of them)\n", cjson_inexact);

  /* a tree: nested numbers exact, ints and strings as they were, the same text twice */
  cJSON *j = cJSON_CreateObject();
  cJSON_AddNumberToObject(j, "id", 7);
  cJSON_AddNumberToObject(j, "x", third);
  cJSON_AddStringToObject(j, "s", "0.3");
  cJSON *arr = cJSON_AddArrayToObject(j, "a");
  cJSON_AddItemToArray(arr, cJSON_CreateNumber(1.0 / 3.0));
  cJSON *inner = cJSON_CreateObject();
  cJSON_AddNumberToObject(inner, "y", 2.0 / 3.0);
  cJSON_AddNullToObject(inner, "z");
  cJSON_AddItemToArray(arr, inner);
  char *once = vsm_json_print(j, 0), *twice = vsm_json_print(j, 0);
  const char *want = "{\"id\":7,\"x\":0.30000000000000004,\"s\":\"0.3\",\"a\":[0.33333333333333331,{\"y\":0.66666666666666663,\"z\":null}]}";
  CHECK(once && strcmp(once, want) == 0, "a tree: %s (got %s)", want, once ? once : "NULL");
  CHECK(once && twice && strcmp(once, twice) == 0, "printed the same way twice");
  char *fmt = vsm_json_print(j, 1);
  cJSON *back = fmt ? cJSON_Parse(fmt) : NULL;
  const cJSON *bx = cJSON_GetObjectItemCaseSensitive(back, "x");
  CHECK(cJSON_IsNumber(bx) && bx->valuedouble == third, "formatted, it parses back to the same numbers");
  cJSON_Delete(back);
  cJSON_free(fmt);
  cJSON_free(once);
  cJSON_free(twice);
  cJSON_Delete(j);
  CHECK(vsm_json_print(NULL, 1) == NULL, "NULL prints as NULL");
  return vsm_test_done();
}
