/*
 * cli_check.h - impactctl check: a stored run against a golden file, for CI.
 *
 *   check RUN --against FILE.json [--tolerance PCT] [--max-shift PCT]
 *         [--max-damping-change PCT] [--junit FILE] [--json|--csv]
 *
 * FILE.json is a run's peaks or modes as impactctl peaks|modes --json
 * wrote them. Each of its modes is paired with the run's (check.h); one
 * row per mode, and exit 1 naming each that moved more than --max-shift
 * (1 % unless given) or, when given, whose damping changed more than
 * --max-damping-change, or that the run lacks. Exit 2 for bad usage or a
 * file that is no run's peaks or modes.
 */
#ifndef IMPACTD_CLI_CHECK_H
#define IMPACTD_CLI_CHECK_H

#include "cli.h"

extern const struct cli_cmd cli_check_cmds[];	/* ends with a NULL name */

#endif
