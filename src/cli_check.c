/*
 * cli_check.c - impactctl check (see cli_check.h).
 */
#include "cli_check.h"
#include "pgstore.h"
#include "check.h"
#include "log.h"
#include "store.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>

enum { OPT_AGAINST = 256, OPT_TOLERANCE, OPT_MAX_SHIFT, OPT_MAX_DAMPING, OPT_JUNIT };

struct req {
	int64_t run;
	const char *against, *junit;
	struct check_limits lim;
	enum report_fmt fmt;
	int bad_file;			/* set when the golden file is refused: exit 2 */
};

static int do_check(struct store *st, const void *arg)
{
	static struct check_result res;
	struct req *q = (struct req *)arg;
	char name[64];
	int rc;

	if ((rc = store_get_run(st, q->run, &(struct store_run){ 0 })) < 0)
		return rc;
	if ((rc = check_against_file(st, q->run, q->against, &q->lim, &res)) < 0) {
		q->bad_file = rc == -EINVAL;
		return rc;
	}
	check_report(&res, q->fmt, stdout);
	check_log_failures(&res);
	snprintf(name, sizeof(name), "impactctl check %lld", (long long)q->run);
	if (q->junit && (rc = check_write_junit(q->junit, name, &res)) < 0)
		return rc;
	if (q->fmt == REPORT_TABLE)
		printf("%zu of %zu %s of %s within the limits\n", res.n - res.failed, res.n, res.what,
		       q->against);
	return res.failed ? 1 : 0;
}

static int cmd_check(const struct cli_ctx *ctx, int argc, char **argv)
{
	static const struct option opts[] = {
		{ "against", required_argument, NULL, OPT_AGAINST },
		{ "tolerance", required_argument, NULL, OPT_TOLERANCE },
		{ "max-shift", required_argument, NULL, OPT_MAX_SHIFT },
		{ "max-damping-change", required_argument, NULL, OPT_MAX_DAMPING },
		{ "junit", required_argument, NULL, OPT_JUNIT }, CLI_OPT_JSON, CLI_OPT_CSV, { 0 }
	};
	struct req q = { .lim = { .tol = 0.05, .max_shift = 1, .max_damping = NAN } };
	struct cli_args a;
	double tol;
	int opt, rc;

	cli_args_init(&a, &cli_check_cmds[0], argc, argv);
	while ((opt = cli_getopt(&a, "", opts)) > 0) {
		switch (opt) {
		case OPT_AGAINST: q.against = optarg; break;
		case OPT_JUNIT: q.junit = optarg; break;
		case OPT_TOLERANCE:
			if (cli_parse_tolerance(optarg, &tol) < 0)
				return 2;
			q.lim.tol = tol / 100;
			break;
		case OPT_MAX_SHIFT:
			if (cli_parse_limit("--max-shift", optarg, &q.lim.max_shift) < 0)
				return 2;
			break;
		case OPT_MAX_DAMPING:
			if (cli_parse_limit("--max-damping-change", optarg, &q.lim.max_damping) < 0)
				return 2;
			break;
		}
	}
	if (opt < 0 || cli_positionals(&a, 1, "a run id") < 0 ||
	    cli_parse_run(argv[a.next], &q.run) < 0 || cli_need_db(ctx, a.cmd) < 0)
		return 2;
	if (q.against == NULL) {
		log_err("check: --against FILE.json is needed (a run's peaks or modes, as impactctl "
			"peaks|modes RUN --json wrote them)");
		return 2;
	}
	q.fmt = a.fmt;
	{
		struct pgstore_scope sc = { .runs = &q.run, .nruns = 1, .details = true };

		rc = cli_query(ctx, &sc, do_check, &q);
	}
	return q.bad_file ? 2 : rc;
}

const struct cli_cmd cli_check_cmds[] = {
	{ "check", "RUN --against FILE.json [--tolerance PCT] [--max-shift PCT] "
	  "[--max-damping-change PCT] [--junit FILE] [--json|--csv]", "a run against a golden run's "
	  "peaks or modes (exported with --json): exit 1 naming each mode that moved", cmd_check },
	{ NULL, NULL, NULL, NULL }
};
