/*
 * cli_query.h - impactctl's commands on stored runs (--db FILE): runs,
 * show, impacts, peaks, spectrum, diff, trend, export, plot, reprocess.
 * They read the store, but reprocess, which stores a new run.
 */
#ifndef IMPACTD_CLI_QUERY_H
#define IMPACTD_CLI_QUERY_H

#include "cli.h"

extern const struct cli_cmd cli_query_cmds[];	/* ends with a NULL name */

#endif
