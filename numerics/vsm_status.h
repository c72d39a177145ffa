/* vsm_status: the integer status codes every vsmsync library returns.
 *
 * Libraries never print or exit: they return 0 (VSM_OK) or a negative code, and the mains turn
 * the code into a message with vsm_strstatus() and an exit status. */
#ifndef VSM_STATUS_H
#define VSM_STATUS_H

enum {
  VSM_OK = 0,
  VSM_EINVAL = -1,   /* invalid argument or input */
  VSM_ENOMEM = -2,   /* allocation failed */
  VSM_ENOSYNC = -3,  /* no synchronous equilibrium exists (power too large for the coupling) */
  VSM_ENOCONV = -4,  /* iterative solver did not converge */
  VSM_EIO = -5,      /* file could not be read or written */
  VSM_ETIMEOUT = -6, /* a wait passed its deadline */
  VSM_EDDS = -7,     /* the DDS layer failed */
  VSM_EREJECT = -8,  /* a peer refused the request */
  VSM_EINTR = -9,    /* interrupted by a signal */
  VSM_ELOST = -10,   /* a peer was lost */
  VSM_EUNSTABLE = -11 /* the run diverged (lost synchronism or non-finite states) */
};

/* Human-readable text for a status code (never NULL). */
const char *vsm_strstatus(int status);

#endif
