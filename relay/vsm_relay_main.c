/* vsm-relay: the relay of a dense run (relay/vsm_relay.h, flags in vsm_relay_cli.c). */
#include "vsm_relay_cli.h"

int main(int argc, char **argv) { return vsm_relay_main(argc, argv); }
