/* vsm_log: a level-checked logger to stderr, every line prefixed with the process name
 * ("node-3: ", "vsm-coordinator: "). Data (CSV, JSON) never goes through it. */
#ifndef VSM_LOG_H
#define VSM_LOG_H

typedef enum { VSM_LOG_ERROR = 0, VSM_LOG_WARN = 1, VSM_LOG_INFO = 2, VSM_LOG_DEBUG = 3 } vsm_log_level;

void vsm_log_init(const char *name, vsm_log_level level);
void vsm_log_set_level(vsm_log_level level);
vsm_log_level vsm_log_get_level(void);
const char *vsm_log_name(void);
void vsm_log(vsm_log_level level, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

#define VSM_ERROR(...) vsm_log(VSM_LOG_ERROR, __VA_ARGS__)
#define VSM_WARN(...) vsm_log(VSM_LOG_WARN, __VA_ARGS__)
#define VSM_INFO(...) vsm_log(VSM_LOG_INFO, __VA_ARGS__)
#define VSM_DEBUG(...) vsm_log(VSM_LOG_DEBUG, __VA_ARGS__)

#endif
