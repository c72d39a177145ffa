/* vsm-scenario: derive a scenario from another by setting keys, and validate the result, so
 * studies (delay sweeps, controller comparisons) never hand-edit JSON:
 *   vsm-scenario IN.json --set delay.coupling=0.05 --set controller='"none"' [--out OUT.json]
 * A value is JSON (numbers, true/false, null, "strings", objects, arrays); a bare word that is
 * not valid JSON is taken as a string. Path components are object keys or array indices
 * (nodes.0.Kp); missing objects are created. The result must be a valid scenario. */
#include <cjson/cJSON.h>
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_file.h"
#include "vsm_jsonout.h"
#include "vsm_cli.h"
#include "vsm_log.h"
#include "vsm_scenario.h"
#include "vsm_status.h"

/* Set root[path] = value; returns 0 or -1 with a message. */
static int set_path(cJSON *root, const char *assign) {
  const char *eq = strchr(assign, '=');
  if (!eq || eq == assign) {
    VSM_ERROR("--set takes KEY=VALUE (got '%s')", assign);
    return -1;
  }
  char path[512];
  size_t plen = (size_t)(eq - assign);
  if (plen >= sizeof path) {
    VSM_ERROR("--set key too long");
    return -1;
  }
  memcpy(path, assign, plen);
  path[plen] = 0;
  cJSON *val = cJSON_Parse(eq + 1);
  if (!val)
    val = cJSON_CreateString(eq + 1);
  cJSON *cur = root;
  char *save = NULL;
  char *tok = strtok_r(path, ".", &save);
  while (tok) {
    char *next = strtok_r(NULL, ".", &save);
    char *end;
    long idx = strtol(tok, &end, 10);
    int is_index = *end == 0 && cJSON_IsArray(cur);
    if (!next) {
      if (is_index) {
        if (idx < 0 || idx >= cJSON_GetArraySize(cur)) {
          VSM_ERROR("--set %s: index %ld out of range", assign, idx);
          cJSON_Delete(val);
          return -1;
        }
        cJSON_ReplaceItemInArray(cur, (int)idx, val);
      } else if (cJSON_IsObject(cur)) {
        if (cJSON_GetObjectItemCaseSensitive(cur, tok))
          cJSON_ReplaceItemInObjectCaseSensitive(cur, tok, val);
        else
          cJSON_AddItemToObject(cur, tok, val);
      } else {
        VSM_ERROR("--set %s: '%s' is inside a value that is not an object or array", assign, tok);
        cJSON_Delete(val);
        return -1;
      }
      return 0;
    }
    cJSON *child = is_index ? cJSON_GetArrayItem(cur, (int)idx)
                            : (cJSON_IsObject(cur) ? cJSON_GetObjectItemCaseSensitive(cur, tok) : NULL);
    if (!child && cJSON_IsObject(cur))
      child = cJSON_AddObjectToObject(cur, tok);
    if (!child) {
      VSM_ERROR("--set %s: no '%s' here", assign, tok);
      cJSON_Delete(val);
      return -1;
    }
    cur = child;
    tok = next;
  }
  cJSON_Delete(val);
  return 0;
}

int main(int argc, char **argv) {
  vsm_log_init("vsm-scenario", VSM_LOG_INFO);
  static const struct option opts[] = {{"set", required_argument, NULL, 's'},
                                       {"out", required_argument, NULL, 'o'},
                                       {"help", no_argument, NULL, 'h'},
                                       {NULL, 0, NULL, 0}};
  const char *out = NULL;
  const char *sets[256];
  int nset = 0, c;
  char err[1024];
  while ((c = vsm_cli_options(argc, argv, ":s:o:h", opts, err, sizeof err)) != -1) {
    switch (c) {
    case 's':
      if (nset == 256) {
        VSM_ERROR("at most 256 --set");
        return 2;
      }
      sets[nset++] = optarg;
      break;
    case 'o': out = optarg; break;
    case 'h':
      printf("usage: vsm-scenario IN.json [--set KEY=VALUE]... [--out OUT.json]\n"
             "Write IN with the keys set (dotted paths, JSON values; a bare word is a string)\n"
             "to OUT (default stdout), after checking that the result is a valid scenario.\n"
             "Example: vsm-scenario paper_pi.json --set delay.coupling=0.05 --set controller=none\n");
      return 0;
    default: VSM_ERROR("%s", err); return 2; /* '?': a usage error */
    }
  }
  if (vsm_cli_operands(argc, 1, 1, "exactly one IN.json argument", err, sizeof err) != 0) {
    VSM_ERROR("%s", err);
    return 2;
  }
  const char *in = argv[optind];
  char why[256];
  char *text;
  if (vsm_file_read(in, 16u << 20, &text, NULL, NULL, why, sizeof why) != VSM_OK) { /* the loader's limit */
    VSM_ERROR("%s: %s", in, why);
    return 2;
  }
  cJSON *root = cJSON_Parse(text);
  free(text);
  if (!cJSON_IsObject(root)) {
    VSM_ERROR("%s: not a JSON object (check it with vsm-coordinator --check)", in);
    cJSON_Delete(root);
    return 2;
  }
  for (int k = 0; k < nset; k++)
    if (set_path(root, sets[k]) != 0) {
      cJSON_Delete(root);
      return 2;
    }
  char *res = vsm_json_print(root, 1);
  cJSON_Delete(root);
  vsm_scenario s = {0};
  char label[600];
  snprintf(label, sizeof label, "%s (modified)", in);
  if (!res || vsm_scenario_parse(res, strlen(res), label, &s, err, sizeof err) != VSM_OK) {
    VSM_ERROR("%s", res ? err : "out of memory");
    free(res);
    return 2;
  }
  vsm_scenario_free(&s);
  FILE *f = out ? fopen(out, "w") : stdout;
  int rc = 0;
  if (!f || fputs(res, f) < 0 || fputc('\n', f) < 0 || (out && fclose(f) != 0)) {
    VSM_ERROR("%s: cannot write", out ? out : "stdout");
    rc = 1;
  }
  free(res);
  return rc;
}
