/* vsm_cli: flag values (issue 20's weak points): a tiny or subnormal number within the range
 * is a value like any other (strtod's underflow ERANGE is not an error), one beyond the range
 * or beyond a double is refused; --out refuses a tab or a newline. */
#include <float.h>
#include <string.h>

#include "vsm_cli.h"
#include "vsm_test.h"

int main(void) {
  double v = -1;
  CHECK(vsm_cli_double("1e-310", -1e300, 1e300, &v) == 0 && v == 1e-310, "1e-310 accepted (got %g)", v);
  CHECK(vsm_cli_double("-4.9e-324", -1e300, 1e300, &v) == 0 && v < 0 && v > -1e-323,
        "the smallest subnormal accepted (got %g)", v);
  CHECK(vsm_cli_double("2.2250738585072014e-308", -1e300, 1e300, &v) == 0 && v == DBL_MIN,
        "DBL_MIN accepted (got %g)", v);
  CHECK(vsm_cli_double("1e-400", -1e300, 1e300, &v) == 0 && v == 0.0,
        "1e-400 (below every double) is read as 0 (got %g)", v);
  CHECK(vsm_cli_double("1e-310", 0.0, 1e300, &v) == 0, "1e-310 in [0, 1e300]");
  CHECK(vsm_cli_double("1e-310", 1e-300, 1.0, &v) != 0, "1e-310 below a range that starts at 1e-300");
  CHECK(vsm_cli_double("-1e-310", 0.0, 1.0, &v) != 0, "-1e-310 below 0");
  CHECK(vsm_cli_double("1e301", -1e300, 1e300, &v) != 0, "1e301 beyond 1e300");
  CHECK(vsm_cli_double("1e400", -1e300, 1e300, &v) != 0, "1e400 (overflow) refused");
  CHECK(vsm_cli_double("-1e400", -1e300, 1e300, &v) != 0, "-1e400 (overflow) refused");
  CHECK(vsm_cli_double("inf", -1e300, 1e300, &v) != 0, "inf refused");
  CHECK(vsm_cli_double("nan", -1e300, 1e300, &v) != 0, "nan refused");
  CHECK(vsm_cli_double("1e-3x", -1e300, 1e300, &v) != 0, "trailing garbage refused");
  CHECK(vsm_cli_double("", -1e300, 1e300, &v) != 0, "empty refused");
  CHECK(vsm_cli_double("2.5", -1e300, 1e300, &v) == 0 && v == 2.5, "2.5");

  char err[256];
  CHECK(vsm_cli_out_dir("out/my run", err, sizeof err) == 0, "a space is fine");
  CHECK(vsm_cli_out_dir("out/a\tb", err, sizeof err) != 0 && strstr(err, "--out") &&
            strstr(err, "tab"),
        "a tab refused, naming --out (%s)", err);
  CHECK(vsm_cli_out_dir("out/a\nb", err, sizeof err) != 0 && strstr(err, "--out") &&
            strstr(err, "newline"),
        "a newline refused, naming --out (%s)", err);
  return vsm_test_done();
}
