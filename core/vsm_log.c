/* vsm_log: stderr logger with a process-name prefix; see vsm_log.h. */
#include "vsm_log.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

static char log_name[64] = "vsm";
static vsm_log_level log_level = VSM_LOG_INFO;

void vsm_log_init(const char *name, vsm_log_level level) {
  snprintf(log_name, sizeof log_name, "%s", name);
  log_level = level;
}

void vsm_log_set_level(vsm_log_level level) { log_level = level; }
vsm_log_level vsm_log_get_level(void) { return log_level; }
const char *vsm_log_name(void) { return log_name; }

void vsm_log(vsm_log_level level, const char *fmt, ...) {
  static const char *tag[] = {"error: ", "warning: ", "", ""};
  if (level > log_level)
    return;
  char line[1024];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(line, sizeof line, fmt, ap);
  va_end(ap);
  fprintf(stderr, "%s: %s%s\n", log_name, tag[level], line);
}
