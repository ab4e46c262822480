/*
 * cli_edit.c - impactctl delete and annotate (see cli_edit.h).
 */
#include "cli_edit.h"
#include "log.h"
#include "store.h"
#include "text.h"

#include <errno.h>
#include <stdbool.h>
#include <stdio.h>
#include <string.h>

enum { OPT_YES = 256, OPT_WHEEL, OPT_NOTES };

/* The one positional run id of a, opened read-write. 0, 1 (store) or 2 (usage). */
static int open_run(const struct cli_ctx *ctx, const struct cli_args *a, int64_t *run,
		    struct store **st)
{
	if (cli_positionals(a, 1, "a run id") < 0 || cli_parse_run(a->argv[a->next], run) < 0 ||
	    cli_need_db(ctx, a->cmd) < 0)
		return 2;
	return store_open(st, ctx->db, STORE_RW) < 0 ? 1 : 0;
}

static int cmd_delete(const struct cli_ctx *ctx, int argc, char **argv)
{
	static const struct option opts[] = { { "yes", no_argument, NULL, OPT_YES }, CLI_OPT_JSON, { 0 } };
	int64_t run, kids[STORE_MAX_CHILDREN];
	struct store_run r;
	struct store *st;
	struct cli_args a;
	bool yes = false;
	size_t nkids;
	int opt, rc;

	cli_args_init(&a, &cli_edit_cmds[0], argc, argv);
	while ((opt = cli_getopt(&a, "", opts)) > 0)
		yes |= opt == OPT_YES;
	if (opt < 0)
		return 2;
	if ((rc = open_run(ctx, &a, &run, &st)) != 0)
		return rc;
	if ((rc = store_get_run(st, run, &r)) == 0 && !yes) {
		log_err("delete %lld: run %lld of wheel %s (%s, %lld accepted hits) would be deleted "
			"with everything of it: say --yes", (long long)run, (long long)run,
			r.wheel[0] ? r.wheel : "-", r.stored_at, (long long)r.accepted);
		store_close(st);
		return 2;
	}
	if (rc == 0 && (rc = store_delete_run(st, run, kids, &nkids)) == -EEXIST) {
		char list[STORE_MAX_CHILDREN * 22] = "";
		size_t len = 0;

		for (size_t i = 0; i < nkids && i < STORE_MAX_CHILDREN; i++)
			len += (size_t)snprintf(list + len, sizeof(list) - len, "%s%lld", i ? ", " : "",
						(long long)kids[i]);
		log_err("delete %lld: refused: run%s %s%s %s reprocessed from it (delete %s first)",
			(long long)run, nkids == 1 ? "" : "s", list, nkids > STORE_MAX_CHILDREN ? ", ..." : "",
			nkids == 1 ? "was" : "were", nkids == 1 ? "it" : "them");
	}
	store_close(st);
	if (rc < 0)
		return 1;
	if (a.fmt == REPORT_JSON)
		printf("{\"deleted\": %lld}\n", (long long)run);
	else
		printf("run %lld deleted\n", (long long)run);
	return 0;
}

static int cmd_annotate(const struct cli_ctx *ctx, int argc, char **argv)
{
	static const struct option opts[] = {
		{ "wheel", required_argument, NULL, OPT_WHEEL }, { "notes", required_argument, NULL, OPT_NOTES },
		CLI_OPT_JSON, { 0 }
	};
	const char *wheel = NULL, *notes = NULL;
	struct store_run before;
	struct store *st;
	struct cli_args a;
	char why[96];
	int64_t run;
	int opt, rc;

	cli_args_init(&a, &cli_edit_cmds[1], argc, argv);
	while ((opt = cli_getopt(&a, "", opts)) > 0) {
		if (opt == OPT_WHEEL)
			wheel = optarg;
		else if (opt == OPT_NOTES)
			notes = optarg;
	}
	if (opt < 0)
		return 2;
	if (wheel == NULL && notes == NULL) {
		log_err("annotate: say what to change: --wheel ID and/or --notes TEXT");
		return 2;
	}
	if (wheel && wheel[0] == '\0') {
		log_err("annotate: --wheel: a run needs a wheel id");
		return 2;
	}
	if (wheel && text_check(wheel, TEXT_WHEEL_MAX, why, sizeof(why)) < 0) {
		log_err("annotate: --wheel: %s", why);
		return 2;
	}
	if (notes && text_check(notes, TEXT_NOTE_MAX, why, sizeof(why)) < 0) {
		log_err("annotate: --notes: %s", why);
		return 2;
	}
	if ((rc = open_run(ctx, &a, &run, &st)) != 0)
		return rc;
	if ((rc = store_get_run(st, run, &before)) == 0 && wheel)
		rc = store_annotate_run(st, run, "wheel", wheel);
	if (rc == 0 && notes)
		rc = store_annotate_run(st, run, "notes", notes);
	store_close(st);
	if (rc < 0)
		return 1;
	if (a.fmt == REPORT_JSON) {
		printf("{\"run\": %lld, \"changed\": [%s%s%s]}\n", (long long)run, wheel ? "\"wheel\"" : "",
		       wheel && notes ? ", " : "", notes ? "\"notes\"" : "");
		return 0;
	}
	if (wheel)
		printf("run %lld: wheel %s -> %s\n", (long long)run, before.wheel[0] ? before.wheel : "-",
		       wheel);
	if (notes)
		printf("run %lld: notes changed (%zu -> %zu characters)\n", (long long)run,
		       strlen(before.notes), strlen(notes));
	printf("the old value%s kept in its history: impactctl show %lld\n", wheel && notes ? "s are" : " is",
	       (long long)run);
	return 0;
}

const struct cli_cmd cli_edit_cmds[] = {
	{ "delete", "RUN --yes [--json]", "delete a run and everything of it (refused while runs "
	  "reprocessed from it exist)", cmd_delete },
	{ "annotate", "RUN [--wheel ID] [--notes TEXT] [--json]", "fix a run's wheel id or notes; "
	  "the old value is kept in its history", cmd_annotate },
	{ NULL, NULL, NULL, NULL }
};
