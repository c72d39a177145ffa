/* vsm_status: text for the status codes. */
#include "vsm_status.h"

const char *vsm_strstatus(int status) {
  switch (status) {
  case VSM_OK: return "ok";
  case VSM_EINVAL: return "invalid argument";
  case VSM_ENOMEM: return "out of memory";
  case VSM_ENOSYNC: return "no synchronous equilibrium";
  case VSM_ENOCONV: return "solver did not converge";
  case VSM_EIO: return "input/output error";
  case VSM_ETIMEOUT: return "timed out";
  case VSM_EDDS: return "DDS error";
  case VSM_EREJECT: return "rejected";
  case VSM_EINTR: return "interrupted";
  case VSM_ELOST: return "peer lost";
  case VSM_EUNSTABLE: return "diverged";
  default: return "unknown status";
  }
}
