/*
 * cli_reprocess.h - impactctl reprocess: stored records analysed again.
 *
 *   reprocess RUN [--set SECTION.KEY=VALUE]... [--json]
 *   reprocess --wheel ID --all [--since DATE] [--set ...]... [--quiet] [--json|--csv]
 *
 * One run: its records judged and averaged again with its own
 * configuration and the overrides (reprocess.h), stored as a new run
 * linked to it, whose summary is printed. --all: the same for every
 * original run of the wheel (not those that are themselves reprocessed),
 * since DATE, oldest first, with a progress line on a terminal; a run
 * that fails is named and the others go on; one row per run (parent, new
 * run, result). Exit status: 0, 1 when a run failed, 2 for bad usage or an
 * override the records cannot take. It computes nothing itself.
 */
#ifndef IMPACTD_CLI_REPROCESS_H
#define IMPACTD_CLI_REPROCESS_H

#include "cli.h"

/* The command's handler, for cmd's table entry (cli_query.c). */
int cli_reprocess(const struct cli_ctx *ctx, int argc, char **argv, const struct cli_cmd *cmd);

#endif
