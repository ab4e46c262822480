/*
 * cli_sync.h - impactctl sync: a stand's runs into the workshop's central
 * store.
 *
 *   impactctl --db LOCAL.db sync --to postgresql://HOST/DB [--stand NAME]
 *
 * Pushes every run of LOCAL.db (read only) that the central store lacks,
 * each in one transaction (pgstore_push): running it again adds nothing,
 * and after an interruption it goes on where it stopped. A run stored
 * without a stand takes NAME (default: [store] stand of the system
 * configuration, else the host name). Prints how many runs went and how
 * many were there; exit 1 when the central store cannot be reached or a
 * run could not be pushed, 2 for bad usage. Credentials come from libpq's
 * files (PGPASSFILE, a service file), never from the URL.
 */
#ifndef IMPACTD_CLI_SYNC_H
#define IMPACTD_CLI_SYNC_H

#include "cli.h"

extern const struct cli_cmd cli_sync_cmds[];	/* ends with a NULL name */

#endif
