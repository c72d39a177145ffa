/* vsm_file: the whole-file reader and the file:line messages; see vsm_file.h. */
#include "vsm_file.h"

#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsm_status.h"

static int fail(vsm_file_failure *why, vsm_file_step step, int sys_errno, char *err,
                size_t errlen, size_t max_bytes) {
  if (why) {
    why->step = step;
    why->sys_errno = sys_errno;
  }
  if (err && errlen) {
    switch (step) {
    case VSM_FILE_OPEN:
      snprintf(err, errlen, "cannot read: %s", sys_errno ? strerror(sys_errno) : "open failed");
      break;
    case VSM_FILE_READ: snprintf(err, errlen, "cannot read: read error"); break;
    case VSM_FILE_TOO_LARGE: snprintf(err, errlen, "larger than %zu bytes", max_bytes); break;
    case VSM_FILE_NOMEM: snprintf(err, errlen, "out of memory"); break;
    }
  }
  return step == VSM_FILE_TOO_LARGE ? VSM_EINVAL
         : step == VSM_FILE_NOMEM   ? VSM_ENOMEM
                                    : VSM_EIO;
}

int vsm_file_read(const char *path, size_t max_bytes, char **out, size_t *len,
                  vsm_file_failure *why, char *err, size_t errlen) {
  *out = NULL;
  if (len)
    *len = 0;
  errno = 0;
  FILE *f = fopen(path, "rb");
  if (!f)
    return fail(why, VSM_FILE_OPEN, errno, err, errlen, max_bytes);
  /* Read until end of file or one byte past max_bytes (which is enough to refuse it). */
  size_t cap = 1u << 16, n = 0;
  char *buf = malloc(cap);
  if (!buf) {
    fclose(f);
    return fail(why, VSM_FILE_NOMEM, 0, err, errlen, max_bytes);
  }
  for (;;) {
    if (n + 1 == cap) { /* keep one byte for the NUL */
      char *q = cap <= (size_t)-1 / 2 ? realloc(buf, cap * 2) : NULL;
      if (!q) {
        free(buf);
        fclose(f);
        return fail(why, VSM_FILE_NOMEM, 0, err, errlen, max_bytes);
      }
      buf = q;
      cap *= 2;
    }
    size_t want = cap - n - 1, got = fread(buf + n, 1, want, f);
    n += got;
    if (n > max_bytes) {
      free(buf);
      fclose(f);
      return fail(why, VSM_FILE_TOO_LARGE, 0, err, errlen, max_bytes);
    }
    if (got < want) {
      if (ferror(f)) {
        int e = errno;
        free(buf);
        fclose(f);
        return fail(why, VSM_FILE_READ, e, err, errlen, max_bytes);
      }
      break; /* end of file */
    }
  }
  fclose(f);
  buf[n] = 0;
  *out = buf;
  if (len)
    *len = n;
  return VSM_OK;
}

int vsm_file_text(const char *path, size_t max_bytes, char **out, size_t *len, char *err,
                  size_t errlen) {
  char why[256];
  if (vsm_file_read(path, max_bytes, out, len, NULL, why, sizeof why) == VSM_OK)
    return VSM_OK;
  vsm_file_say(err, errlen, path, 0, "%s", why);
  return VSM_EIO;
}

void vsm_file_say(char *err, size_t errlen, const char *label, int line, const char *fmt, ...) {
  if (!err || errlen == 0)
    return;
  int k = line > 0 ? snprintf(err, errlen, "%s:%d: ", label, line)
                   : snprintf(err, errlen, "%s: ", label);
  if (k < 0 || (size_t)k >= errlen)
    return;
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(err + k, errlen - (size_t)k, fmt, ap);
  va_end(ap);
  for (char *p = err; *p; p++) /* one line, whatever the input held */
    if ((unsigned char)*p < 0x20 || *p == 0x7f)
      *p = '?';
}
