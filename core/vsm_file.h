/* vsm_file: reading a whole text file into memory, the one reader every input goes through
 * (scenarios, MATPOWER cases, dynamic-data CSVs, vsm-scenario's and vsm-report's inputs),
 * and the one-line messages that name a place in such a file ("case39.m:57: ...").
 *
 * A file is read whole or not at all: larger than the caller's limit is an error, never a
 * silent truncation. The reader says which step failed and the errno it saw, so each caller
 * keeps its own wording; err gets a ready-made reason for those that take it as it is. */
#ifndef VSM_FILE_H
#define VSM_FILE_H

#include <stddef.h>

#if defined(__GNUC__)
#define VSM_FILE_PRINTF(a, b) __attribute__((format(printf, a, b)))
#else
#define VSM_FILE_PRINTF(a, b)
#endif

/* The step a read failed at. */
typedef enum {
  VSM_FILE_OPEN = 1,  /* fopen failed */
  VSM_FILE_READ,      /* the file opened but a read failed (e.g. it is a directory) */
  VSM_FILE_TOO_LARGE, /* more than max_bytes */
  VSM_FILE_NOMEM      /* the buffer could not be allocated */
} vsm_file_step;

typedef struct {
  vsm_file_step step;
  int sys_errno; /* errno when the step failed (0: none was set) */
} vsm_file_failure;

/* The whole file at path, NUL-terminated, in *out (the caller frees it), its length in *len
 * (may be NULL). VSM_OK; or VSM_EIO (cannot open or read), VSM_EINVAL (larger than max_bytes)
 * or VSM_ENOMEM, with *out NULL, the step in *why (may be NULL) and the reason in err (may be
 * NULL): "cannot read: <strerror>", "cannot read: read error", "larger than N bytes" or
 * "out of memory". */
int vsm_file_read(const char *path, size_t max_bytes, char **out, size_t *len,
                  vsm_file_failure *why, char *err, size_t errlen);

/* vsm_file_read() for the readers that name the file in every message: on failure err gets
 * "<path>: <reason>" (vsm_file_say) and the status is VSM_EIO, whatever the step. */
int vsm_file_text(const char *path, size_t max_bytes, char **out, size_t *len, char *err,
                  size_t errlen);

/* "<label>:<line>: <message>" into err (line <= 0: "<label>: <message>"), made one line:
 * control characters, which the input may have put in label or message, become '?'. */
void VSM_FILE_PRINTF(5, 6) vsm_file_say(char *err, size_t errlen, const char *label, int line,
                                        const char *fmt, ...);

#endif
