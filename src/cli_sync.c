/*
 * cli_sync.c - impactctl sync (see cli_sync.h).
 */
#include "cli_sync.h"
#include "log.h"
#include "pgstore.h"
#include "store.h"

#include <stdio.h>
#include <string.h>
#include <unistd.h>

enum { OPT_TO = 256, OPT_STAND };

static int cmd_sync(const struct cli_ctx *ctx, int argc, char **argv)
{
	static const struct option opts[] = {
		{ "to", required_argument, NULL, OPT_TO }, { "stand", required_argument, NULL, OPT_STAND },
		{ 0 }
	};
	const char *to = NULL;
	char stand[64] = "";
	struct pgstore_push_result res;
	struct cli_args a;
	struct pgstore *p;
	struct store *st;
	int opt, rc;

	cli_args_init(&a, &cli_sync_cmds[0], argc, argv);
	while ((opt = cli_getopt(&a, "", opts)) > 0) {
		if (opt == OPT_TO)
			to = optarg;
		else if (opt == OPT_STAND)
			snprintf(stand, sizeof(stand), "%s", optarg);
	}
	if (opt < 0 || cli_positionals(&a, 0, "") < 0 || cli_need_db(ctx, a.cmd) < 0)
		return 2;
	if (to == NULL || !pgstore_is_url(to)) {
		log_err("sync: --to postgresql://HOST/DB is needed (the central store)");
		return 2;
	}
	if (pgstore_is_url(ctx->db)) {
		log_err("sync: --db names the stand's own store, a SQLite file");
		return 2;
	}
	if (stand[0] == '\0' && ctx->stand && ctx->stand[0])
		snprintf(stand, sizeof(stand), "%s", ctx->stand);
	if (stand[0] == '\0' && gethostname(stand, sizeof(stand)) != 0)
		stand[0] = '\0';
	stand[sizeof(stand) - 1] = '\0';
	if (store_open(&st, ctx->db, STORE_RO) < 0)
		return 1;
	if ((rc = pgstore_open(&p, to)) == 0) {
		rc = pgstore_push(p, st, stand, &res);
		pgstore_close(p);
		printf("%d run%s pushed, %d already there\n", res.pushed, res.pushed == 1 ? "" : "s",
		       res.present);
	}
	store_close(st);
	if (fflush(stdout) != 0)
		return 1;
	return rc < 0 ? 1 : 0;
}

const struct cli_cmd cli_sync_cmds[] = {
	{ "sync", "--to postgresql://HOST/DB [--stand NAME]", "push the runs the workshop's central store "
	  "lacks, each in one transaction (again: nothing more)", cmd_sync },
	{ NULL, NULL, NULL, NULL }
};
