/*
 * cli_model.h - impactctl's commands on the wheel model: model (its
 * frequencies, receptances and sweeps, as text or figures) and compare (a
 * stored run against its predictions).
 */
#ifndef IMPACTD_CLI_MODEL_H
#define IMPACTD_CLI_MODEL_H

#include "cli.h"

extern const struct cli_cmd cli_model_cmds[];	/* ends with a NULL name */

#endif
