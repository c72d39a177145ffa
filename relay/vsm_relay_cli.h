/* vsm_relay_cli: the relay's command line, `vsm-relay [flags]` (usage in vsm_relay_cli.c).
 * vsm-relay's main is this function; vsm-node --spawn calls it in the forked child of a SPEC
 * line whose ID is "relay", so that the relay shares the spawner's loaded libraries as the
 * nodes do (its RSS: bench/README.md). argv[0] names the program. Returns the exit status. */
#ifndef VSM_RELAY_CLI_H
#define VSM_RELAY_CLI_H

int vsm_relay_main(int argc, char **argv);

#endif
