/* vsm-report: the paper's headline claims next to what a natural and a PI run produced
 * (peak frequency deviation, settling, ringing, final angular separation, residual control
 * effort), read from the two runs' summary.json. Exit 2 if a summary cannot be read. */
#include <cjson/cJSON.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_file.h"
#include "vsm_log.h"
#include "vsm_status.h"

#define REPORT_MAX_FILE (1024u * 1024u * 1024u) /* largest summary.json read, bytes */

static cJSON *load(const char *dir) {
  char path[4096];
  snprintf(path, sizeof path, "%s/summary.json", dir);
  char *text, reason[64];
  vsm_file_failure why;
  if (vsm_file_read(path, REPORT_MAX_FILE, &text, NULL, &why, reason, sizeof reason) != VSM_OK) {
    if (why.step == VSM_FILE_OPEN) {
      VSM_ERROR("%s: cannot read", path);
      return NULL;
    }
    if (why.step != VSM_FILE_READ) {
      VSM_ERROR("%s: %s", path, reason);
      return NULL;
    }
  }
  cJSON *j = text ? cJSON_Parse(text) : NULL; /* opened but unreadable (a directory): no summary */
  free(text);
  if (!j || !cJSON_IsArray(cJSON_GetObjectItem(j, "nodes")) ||
      cJSON_GetArraySize(cJSON_GetObjectItem(j, "nodes")) < 2)
    VSM_ERROR("%s: not a vsmsync summary with at least 2 nodes", path);
  return j;
}

static double num(const cJSON *o, const char *k) {
  const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, k);
  return cJSON_IsNumber(v) ? v->valuedouble : NAN;
}

static double node_num(const cJSON *j, int i, const char *k) {
  return num(cJSON_GetArrayItem(cJSON_GetObjectItem(j, "nodes"), i), k);
}

static double max_abs_u(const cJSON *j) {
  double m = 0.0;
  const cJSON *n;
  cJSON_ArrayForEach(n, cJSON_GetObjectItem(j, "nodes")) m = fmax(m, fabs(num(n, "u")));
  return m;
}

static unsigned crossings(const cJSON *j) {
  unsigned c = 0;
  const cJSON *n;
  cJSON_ArrayForEach(n, cJSON_GetObjectItem(j, "nodes")) c += (unsigned)num(n, "zero_crossings");
  return c;
}

int main(int argc, char **argv) {
  vsm_log_init("vsm-report", VSM_LOG_INFO);
  if (argc == 2 && !strcmp(argv[1], "--help")) {
    printf("usage: vsm-report NATURAL_DIR PI_DIR\n"
           "Print the paper's claims next to the two runs' summary.json figures.\n");
    return 0;
  }
  if (argc != 3) {
    VSM_ERROR("usage: vsm-report NATURAL_DIR PI_DIR (see --help)");
    return 2;
  }
  cJSON *nat = load(argv[1]), *pi = load(argv[2]);
  if (!nat || !pi || !cJSON_GetObjectItem(nat, "nodes") || !cJSON_GetObjectItem(pi, "nodes")) {
    cJSON_Delete(nat);
    cJSON_Delete(pi);
    return 2;
  }
  double sep_n = node_num(nat, 0, "theta_rel_final") - node_num(nat, 1, "theta_rel_final");
  double sep_p = node_num(pi, 0, "theta_rel_final") - node_num(pi, 1, "theta_rel_final");
  double pk_n = num(nat, "peak_abs_omega"), pk_p = num(pi, "peak_abs_omega");
  printf("Key metrics against the paper's claims\n");
  printf("%-34s %-22s %12s %12s\n", "metric", "paper (natural / PI)", "natural", "PI");
  printf("%-34s %-22s %12.4f %12.4f\n", "peak |omega| after step (rad/s)", "~0.15 / < 0.08", pk_n, pk_p);
  printf("%-34s %-22s %12.3f %12.3f\n", "settling, 2% band (s)", "> 10 / < 5", num(nat, "settling_time"),
         num(pi, "settling_time"));
  printf("%-34s %-22s %12u %12u\n", "zero crossings, all nodes", "ringing / none", crossings(nat),
         crossings(pi));
  printf("%-34s %-22s %12.4f %12.4f\n", "max |theta_rel| (rad)", "large / smaller",
         num(nat, "max_abs_theta_rel"), num(pi, "max_abs_theta_rel"));
  printf("%-34s %-22s %12.4f %12.4f\n", "final theta_1 - theta_2 (rad)", "~0.120 / ~0.120", sep_n, sep_p);
  printf("%-34s %-22s %12s %12.2e\n", "max |u| at t_end (pu)", "- / ~1e-6", "-", max_abs_u(pi));
  printf("PI peak reduction: %.1f%% (paper: nearly 50%%)\n", 100.0 * (1.0 - pk_p / pk_n));
  cJSON_Delete(nat);
  cJSON_Delete(pi);
  return 0;
}
