/*
 * cli_reprocess.c - impactctl reprocess: a run's stored records analysed
 * again, or every original run of a wheel (see cli_reprocess.h).
 */
#include "cli_reprocess.h"
#include "cfg.h"
#include "log.h"
#include "progress.h"
#include "report.h"
#include "reprocess.h"
#include "store.h"
#include "vec.h"

#include <errno.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

enum { OPT_SET = 256, OPT_WHEEL, OPT_SINCE, OPT_ALL, OPT_QUIET };

/* What the command was asked. */
struct req {
	char **sets;
	size_t nsets;
	const char *wheel;
	char since[32];
	bool all, quiet;
	enum report_fmt fmt;
};

/*
 * Run run of st again with its own configuration and the overrides, into
 * *id. 0, -EINVAL (a key the records cannot take: usage), or < 0.
 */
static int again(struct store *st, int64_t run, const struct req *q, int64_t *id)
{
	static struct cfg parent_cfg, cfg;
	static char text[16384];
	int rc;

	rc = store_get_config(st, run, text, sizeof(text));
	if (rc < 0 || cfg_load_text(&parent_cfg, text, "the run's configuration") < 0)
		return rc < 0 ? rc : -EPROTO;
	cfg = parent_cfg;
	for (size_t i = 0; i < q->nsets; i++)
		if (cfg_set(&cfg, q->sets[i]) < 0)
			return -EINVAL;
	return reprocess_run(st, run, &cfg, &parent_cfg, id);
}

/* One run, its new run's summary printed. */
static int one(const char *db, int64_t run, const struct req *q)
{
	struct store *st;
	int64_t id = 0;
	int rc;

	if (store_open(&st, db, STORE_RW) < 0)
		return 1;
	rc = again(st, run, q, &id);
	if (rc == 0)
		rc = report_summary(st, id, q->fmt == REPORT_JSON ? REPORT_JSON : REPORT_TABLE, stdout);
	store_close(st);
	return rc == -EINVAL ? 2 : rc < 0 ? 1 : 0;
}

/* The one positional run id; 0 or -1 (logged). */
static int one_run_arg(const struct cli_args *a, int64_t *run)
{
	if (cli_positionals(a, 1, "a run id") < 0)
		return -1;
	return cli_parse_run(a->argv[a->next], run);
}

/* The original runs (no parent) of the wheel, since the date, oldest first. */
struct list {
	int64_t *id;
	size_t n, cap;
	long frames;
};

static int take(void *arg, const struct store_run *r)
{
	struct list *l = arg;

	if (r->parent_id != 0)
		return 0;
	if (vec_grow(&l->id, &l->cap, l->n, sizeof(*l->id), 64) < 0)
		return -ENOMEM;
	l->id[l->n++] = r->id;
	l->frames += (long)r->frames;
	return 0;
}

/* Every original run of the wheel: one row each, parent and new run. */
static int all(const char *db, const struct req *q)
{
	static const struct report_col cols[] = {
		{ "parent", REPORT_INT, "%6lld", NULL, NULL, 0 },
		{ "run", REPORT_INT, "%6lld", NULL, NULL, 0 },
		{ "result", REPORT_STR, "%-8s", NULL, NULL, 0 },
	};
	struct store_filter f = { .wheel = q->wheel, .since = q->since[0] ? q->since : NULL };
	struct list l = { 0 };
	struct report_rows rr;
	struct progress pr;
	struct store *st;
	int64_t *made;
	int rc, failed = 0;

	if (store_open(&st, db, STORE_RW) < 0)
		return 1;
	if ((rc = store_foreach_run(st, &f, take, &l)) < 0 ||
	    (made = calloc(l.n ? l.n : 1, sizeof(*made))) == NULL) {
		store_close(st);
		free(l.id);
		return 1;
	}
	progress_begin(&pr, q->quiet);
	for (size_t i = 0; i < l.n; i++) {
		struct progress_state s = { .done = i, .total = l.n, .fraction = (double)i / (double)l.n };

		progress_update(&pr, &s);
		if ((rc = again(st, l.id[i], q, &made[i])) < 0) {
			log_err("run %lld: not reprocessed", (long long)l.id[i]);
			made[i] = 0;
			failed++;
			if (rc == -EINVAL)
				break;	/* a key the records cannot take: the same for every run */
		}
	}
	progress_end(&pr);
	report_rows_begin(&rr, stdout, q->fmt, cols, REPORT_N(cols));
	for (size_t i = 0; i < l.n; i++) {
		struct report_val v[] = {
			REPORT_INTV(l.id[i]), made[i] ? REPORT_INTV(made[i]) : REPORT_NULLV,
			REPORT_STRV(made[i] ? "stored" : "failed"),
		};

		report_row(&rr, v);
	}
	report_rows_end(&rr, "no run of this wheel");
	store_close(st);
	free(l.id);
	free(made);
	return rc == -EINVAL ? 2 : failed ? 1 : 0;
}

int cli_reprocess(const struct cli_ctx *ctx, int argc, char **argv, const struct cli_cmd *cmd)
{
	static const struct option opts[] = {
		{ "set", required_argument, NULL, OPT_SET }, { "wheel", required_argument, NULL, OPT_WHEEL },
		{ "since", required_argument, NULL, OPT_SINCE }, { "all", no_argument, NULL, OPT_ALL },
		{ "quiet", no_argument, NULL, OPT_QUIET }, CLI_OPT_JSON, CLI_OPT_CSV, { 0 }
	};
	struct req q = { .sets = calloc((size_t)argc, sizeof(char *)) };	/* one per argument at most */
	struct cli_args a;
	int64_t run;
	int opt, rc = 2;

	if (q.sets == NULL)
		return 1;
	cli_args_init(&a, cmd, argc, argv);
	while ((opt = cli_getopt(&a, "", opts)) > 0) {
		switch (opt) {
		case OPT_SET: q.sets[q.nsets++] = optarg; break;
		case OPT_WHEEL: q.wheel = optarg; break;
		case OPT_ALL: q.all = true; break;
		case OPT_QUIET: q.quiet = true; break;
		case OPT_SINCE:
			if (cli_parse_date("--since", optarg, 0, q.since, sizeof(q.since)) < 0)
				opt = -1;
			break;
		}
		if (opt < 0)
			break;
	}
	q.fmt = a.fmt;
	if (opt == 0 && cli_need_db(ctx, a.cmd) == 0) {
		if (q.all && q.wheel == NULL)
			log_err("reprocess --all: needs --wheel ID (the wheel whose runs to analyse again)");
		else if (q.all && cli_positionals(&a, 0, "") == 0)
			rc = all(ctx->db, &q);
		else if (!q.all && (q.wheel || q.since[0]))
			log_err("reprocess: --wheel and --since go with --all");
		else if (!q.all && one_run_arg(&a, &run) == 0)
			rc = one(ctx->db, run, &q);
	}
	free(q.sets);
	return rc;
}
