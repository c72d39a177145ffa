/* vsm_jsonout: JSON text with every number exactly the double it was made from, the one way
 * the programs print JSON (summary.json, vsm-analyze --json, vsm-metrics, vsm-grid, vsm-scenario,
 * vsm-json).
 *
 * cJSON (1.7.15) prints a number with 15 significant digits ("%1.15g") whenever those read back
 * within one DBL_EPSILON (relative) of it, not only when they read back as it, and with 17
 * otherwise: 0.1 + 0.2 (0.30000000000000004) comes out as 0.3, one ulp off. Here a number gets
 * the same two tries, with an exact test: its 15 digits when they read back as the same double,
 * else its 17 (which always do). So the text is cJSON's wherever cJSON was exact. NaN and
 * infinities stay cJSON's null. */
#ifndef VSM_JSONOUT_H
#define VSM_JSONOUT_H

#include <cjson/cJSON.h>
#include <stddef.h>

/* The exact text of a finite d ("%1.15g" if it reads back as d, else "%1.17g") into buf (at
 * least 32 bytes); returns buf. */
char *vsm_json_number_text(double d, char *buf, size_t len);

/* cJSON_Print (formatted) or cJSON_PrintUnformatted of item with exact numbers: malloc'd (free
 * with cJSON_free), NULL when memory is short. The tree's finite numbers become raw items
 * holding their exact text (item is changed; it prints the same way again). */
char *vsm_json_print(cJSON *item, int formatted);

#endif
