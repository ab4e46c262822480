/*
 * cli.c - what impactctl's commands share (see cli.h).
 */
#include "cli.h"
#include "log.h"
#include "pgstore.h"
#include "quantity.h"
#include "store.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

void cli_usage(FILE *f, const struct cli_cmd *cmd)
{
	fprintf(f, "usage: impactctl %s %s\n  %s\n", cmd->name, cmd->usage, cmd->help);
}

void cli_args_init(struct cli_args *a, const struct cli_cmd *cmd, int argc, char **argv)
{
	*a = (struct cli_args){ .cmd = cmd, .argc = argc, .argv = argv, .fmt = REPORT_TABLE };
	optind = 0;		/* glibc: start afresh at argv[1] */
	opterr = 0;		/* the messages are ours, naming the command */
}

int cli_getopt(struct cli_args *a, const char *shorts, const struct option *opts)
{
	char spec[32];
	int opt;

	snprintf(spec, sizeof(spec), ":%s", shorts);	/* ':' : a missing value is ':' */
	for (;;) {
		opt = getopt_long(a->argc, a->argv, spec, opts, NULL);
		if (opt == 'j' || opt == 'c') {
			a->fmt = opt == 'j' ? REPORT_JSON : REPORT_CSV;
			continue;
		}
		break;
	}
	if (opt == -1) {
		a->next = optind;
		return 0;
	}
	if (opt == '?' || opt == ':') {
		const char *bad = a->argv[optind - 1];

		if (opt == '?' && (strcmp(bad, "--help") == 0 || strcmp(bad, "-h") == 0)) {
			cli_usage(stdout, a->cmd);	/* every command's --help */
			exit(0);
		}
		if (opt == ':')
			log_err("%s: %s needs a value", a->cmd->name, bad);
		else
			log_err("%s does not apply to %s (usage: impactctl %s %s)", bad, a->cmd->name,
				a->cmd->name, a->cmd->usage);
		return -1;
	}
	return opt;
}

int cli_positionals(const struct cli_args *a, int n, const char *names)
{
	int have = a->argc - a->next;

	if (have < n) {
		log_err("%s: needs %s", a->cmd->name, names);
		return -1;
	}
	if (have > n) {
		log_err("unexpected argument '%s'", a->argv[a->next + n]);
		return -1;
	}
	return 0;
}

int cli_need_db(const struct cli_ctx *ctx, const struct cli_cmd *cmd)
{
	if (ctx->db)
		return 0;
	log_err("%s: --db FILE is required (impactctl --db FILE %s ...)", cmd->name, cmd->name);
	return -1;
}

int cli_parse_run(const char *s, int64_t *out)
{
	char *end;
	long long v;

	errno = 0;
	v = strtoll(s, &end, 10);
	if (errno || end == s || *end || v <= 0) {
		log_err("'%s' is not a run id (a positive whole number)", s);
		return -1;
	}
	*out = v;
	return 0;
}

int cli_parse_num(const char *opt, const char *s, double *v)
{
	char *end;

	*v = strtod(s, &end);
	if (end == s || *end || !isfinite(*v)) {
		log_err("%s %s: not a number", opt, s);
		return -1;
	}
	return 0;
}

int cli_parse_tolerance(const char *s, double *tol)
{
	if (cli_parse_num("--tolerance", s, tol) < 0 || !(*tol > 0 && *tol < 100)) {
		log_err("--tolerance %s: must be a percentage between 0 and 100", s);
		return -1;
	}
	return 0;
}

int cli_parse_limit(const char *opt, const char *s, double *pct)
{
	if (cli_parse_num(opt, s, pct) < 0 || !(*pct >= 0 && *pct <= 1000)) {
		log_err("%s %s: must be a percentage from 0 to 1000", opt, s);
		return -1;
	}
	return 0;
}

int cli_parse_band(const char *s, double *lo, double *hi)
{
	const char *p = s;
	char *end;

	*lo = strtod(p, &end);
	if (end == p || *end != ':')
		goto bad;
	p = end + 1;
	*hi = strtod(p, &end);
	if (end == p || *end || !isfinite(*lo) || !isfinite(*hi) || *lo < 0 || *hi <= *lo)
		goto bad;
	return 0;
bad:
	log_err("--band %s: expected LO:HI in Hz with 0 <= LO < HI", s);
	return -1;
}

/*
 * YYYY-MM-DD or YYYY-MM-DDTHH:MM:SSZ, into a started_at bound: a bare date
 * is the start of that day (since) or its end (until).
 */
int cli_parse_date(const char *opt, const char *s, int end_of_day, char *out, size_t len)
{
	int y, mo, d, h = 0, mi = 0, se = 0, n = 0;
	size_t l = strlen(s);

	if (l == 10 && sscanf(s, "%4d-%2d-%2d%n", &y, &mo, &d, &n) == 3 && n == 10) {
		if (end_of_day)
			h = 23, mi = 59, se = 59;
	} else if (!(l == 20 && sscanf(s, "%4d-%2d-%2dT%2d:%2d:%2dZ%n", &y, &mo, &d, &h, &mi, &se, &n) == 6 &&
		     n == 20)) {
		log_err("%s %s: expected YYYY-MM-DD or YYYY-MM-DDTHH:MM:SSZ (UTC)", opt, s);
		return -1;
	}
	if (mo < 1 || mo > 12 || d < 1 || d > 31 || h > 23 || mi > 59 || se > 60) {
		log_err("%s %s: not a valid date", opt, s);
		return -1;
	}
	if (y < 0 || y > 9999 || len < 21)
		return -1;
	snprintf(out, len, "%04d-%02d-%02dT%02d:%02d:%02dZ", y % 10000, mo % 100, d % 100, h % 100,
		 mi % 100, se % 100);
	return 0;
}

int cli_parse_quantity(const char *s)
{
	char names[256];
	size_t n = 0;

	if (quantity_find(s))
		return 0;
	names[0] = '\0';
	for (int i = 0; i < QUANTITY_COUNT; i++)
		n += (size_t)snprintf(names + n, sizeof(names) - n, "%s%s", i ? ", " : "",
				      quantity_get((enum quantity_id)i)->name);
	log_err("--quantity %s: unknown (%s)", s, names);
	return -1;
}

/*
 * The runs of scope from the central store at url into a new SQLite file
 * in a temporary directory (its path into path [len]), opened in *st.
 * 0, or -1 after saying why.
 */
static int fetch_central(const char *url, const struct pgstore_scope *scope, struct store **st,
			 char *path, size_t len)
{
	char dir[] = "/tmp/impactctl-XXXXXX";
	struct pgstore *p;
	int rc;

	if (mkdtemp(dir) == NULL) {
		log_err("cannot make a temporary directory for the central store's runs: %s", strerror(errno));
		return -1;
	}
	snprintf(path, len, "%s/central.db", dir);
	if (pgstore_open(&p, url) < 0) {
		rmdir(dir);
		return -1;
	}
	rc = store_open(st, path, STORE_SCRATCH);
	if (rc == 0 && (rc = pgstore_fetch(p, scope, *st)) < 0) {
		store_close(*st);
		*st = NULL;
	}
	pgstore_close(p);
	if (rc < 0) {
		unlink(path);
		rmdir(dir);
		return -1;
	}
	return 0;
}

/* The temporary copy's files and directory. */
static void drop_central(const char *path)
{
	char side[1100], dir[1100];

	unlink(path);
	snprintf(side, sizeof(side), "%s-wal", path);
	unlink(side);
	snprintf(side, sizeof(side), "%s-shm", path);
	unlink(side);
	snprintf(dir, sizeof(dir), "%s", path);
	*strrchr(dir, '/') = '\0';
	rmdir(dir);
}

int cli_query(const struct cli_ctx *ctx, const struct pgstore_scope *scope, cli_query_fn fn,
	      const void *arg)
{
	static const struct pgstore_scope runs_only = { .all = true };
	char central[1100] = "";
	struct store *st;
	int rc;

	if (pgstore_is_url(ctx->db)) {
		if (fetch_central(ctx->db, scope ? scope : &runs_only, &st, central, sizeof(central)) < 0)
			return 1;
		rc = fn(st, arg);
		store_close(st);
		drop_central(central);
		goto out;
	}
	if (store_open(&st, ctx->db, STORE_RO) < 0) {
		if (ctx->db_default)
			log_err("(%s: [store] db of %s; --db FILE for another)", ctx->db, ctx->from);
		return 1;
	}
	rc = fn(st, arg);
	store_close(st);
out:
	if (fflush(stdout) != 0) {
		log_err("cannot write the output");
		return 1;
	}
	return rc != 0 ? 1 : 0;	/* a failure, or (> 0) what a check found */
}
