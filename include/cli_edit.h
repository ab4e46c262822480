/*
 * cli_edit.h - impactctl's commands that change stored runs:
 *
 *   delete RUN --yes      the run and everything of it, in one transaction;
 *                         refused, naming them, while runs reprocessed from
 *                         it exist; without --yes it says what it would delete
 *   annotate RUN [--wheel ID] [--notes TEXT]
 *                         fix a mistyped wheel or the notes; the old value is
 *                         kept in the run's history (show prints it)
 *
 * Exit status: 0, 1 when the store refused or failed, 2 for bad usage.
 * They compute nothing; the store does the work (store.h).
 */
#ifndef IMPACTD_CLI_EDIT_H
#define IMPACTD_CLI_EDIT_H

#include "cli.h"

extern const struct cli_cmd cli_edit_cmds[];	/* ends with a NULL name */

#endif
