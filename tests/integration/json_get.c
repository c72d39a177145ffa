/* json_get: print the value at a dotted path of a JSON file (test helper, so the integration
 * scripts need no python). `json_get summary.json nodes.0.p_m` prints the number with %.17g,
 * strings raw, null as "null". Exit 1 if the path does not exist, 2 on unreadable JSON. */
#include <cjson/cJSON.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int main(int argc, char **argv) {
  if (argc != 3) {
    fprintf(stderr, "usage: json_get FILE PATH\n");
    return 2;
  }
  FILE *f = fopen(argv[1], "rb");
  if (!f) {
    fprintf(stderr, "json_get: %s: cannot read\n", argv[1]);
    return 2;
  }
  static char buf[1 << 22];
  size_t n = fread(buf, 1, sizeof buf - 1, f);
  fclose(f);
  buf[n] = 0;
  cJSON *root = cJSON_Parse(buf), *cur = root;
  if (!root) {
    fprintf(stderr, "json_get: %s: not JSON\n", argv[1]);
    return 2;
  }
  char path[1024];
  snprintf(path, sizeof path, "%s", argv[2]);
  for (char *tok = strtok(path, "."); tok && cur; tok = strtok(NULL, ".")) {
    char *end;
    long idx = strtol(tok, &end, 10);
    cur = (*end == 0 && cJSON_IsArray(cur)) ? cJSON_GetArrayItem(cur, (int)idx)
                                            : cJSON_GetObjectItemCaseSensitive(cur, tok);
  }
  int rc = 0;
  if (!cur)
    rc = 1;
  else if (cJSON_IsNumber(cur))
    printf("%.17g\n", cur->valuedouble);
  else if (cJSON_IsString(cur))
    printf("%s\n", cur->valuestring);
  else if (cJSON_IsNull(cur))
    printf("null\n");
  else if (cJSON_IsBool(cur))
    printf("%s\n", cJSON_IsTrue(cur) ? "true" : "false");
  else {
    char *t = cJSON_PrintUnformatted(cur);
    printf("%s\n", t);
    free(t);
  }
  cJSON_Delete(root);
  return rc;
}
