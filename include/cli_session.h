/*
 * cli_session.h - impactctl's commands for the daemon's sessions, through
 * its control socket (ctlclient.h): start, status, watch, stop, abort,
 * accept-last, reject-last. status and watch print for people, and the
 * daemon's JSON lines with --json; the others print the daemon's reply.
 */
#ifndef IMPACTD_CLI_SESSION_H
#define IMPACTD_CLI_SESSION_H

#include "cli.h"

extern const struct cli_cmd cli_session_cmds[];	/* ends with a NULL name */

/*
 * A command impactctl does not know, sent to the daemon as it is (a newer
 * daemon may know it): argv[0] is its name, and it takes no argument.
 */
int cli_session_forward(const struct cli_ctx *ctx, int argc, char **argv);

#endif
