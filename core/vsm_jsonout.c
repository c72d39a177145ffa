/* vsm_jsonout: exact numbers in printed JSON; see vsm_jsonout.h. */
#include "vsm_jsonout.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

char *vsm_json_number_text(double d, char *buf, size_t len) {
  snprintf(buf, len, "%1.15g", d); /* cJSON's first try */
  if (strtod(buf, NULL) != d)
    snprintf(buf, len, "%1.17g", d); /* and its second, which always reads back */
  return buf;
}

/* item, and everything under it, with exact numbers: 0, or -1 when memory is short */
static int exact_numbers(cJSON *item) {
  if (cJSON_IsNumber(item) && isfinite(item->valuedouble)) { /* NaN, infinities: cJSON's null */
    char buf[40];
    char *text = strdup(vsm_json_number_text(item->valuedouble, buf, sizeof buf));
    if (!text)
      return -1;
    item->type = cJSON_Raw | (item->type & cJSON_StringIsConst); /* printed as it is, freed by cJSON_Delete */
    item->valuestring = text;
  }
  for (cJSON *it = item->child; it; it = it->next)
    if (exact_numbers(it) != 0)
      return -1;
  return 0;
}

char *vsm_json_print(cJSON *item, int formatted) {
  if (!item || exact_numbers(item) != 0)
    return NULL;
  return formatted ? cJSON_Print(item) : cJSON_PrintUnformatted(item);
}
