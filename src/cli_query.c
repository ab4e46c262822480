/*
 * cli_query.c - the commands on stored runs (see cli_query.h).
 *
 * Each command parses its own options, then opens the store (read-only,
 * but for reprocess) and hands the work to report.c, history.c, export.c,
 * plot.c or reprocess.c.
 */
#include "cli_query.h"
#include "pgstore.h"
#include "check.h"
#include "cli_reprocess.h"
#include "cfg.h"
#include "export.h"
#include "history.h"
#include "log.h"
#include "plot.h"
#include "store.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

enum {
	OPT_WHEEL = 256, OPT_SINCE, OPT_UNTIL, OPT_SOURCE, OPT_CHANNEL, OPT_QUANTITY, OPT_BAND,
	OPT_TOLERANCE, OPT_NEAR, OPT_FORMAT, OPT_LOG, OPT_STABILITY, OPT_MAX_SHIFT, OPT_MAX_DAMPING,
	OPT_JUNIT, OPT_LABELS, OPT_PHASE,
};

#define O_WHEEL { "wheel", required_argument, NULL, OPT_WHEEL }
#define O_CHANNEL { "channel", required_argument, NULL, OPT_CHANNEL }
#define O_QUANTITY { "quantity", required_argument, NULL, OPT_QUANTITY }
#define O_TOLERANCE { "tolerance", required_argument, NULL, OPT_TOLERANCE }
#define O_OUTPUT { "output", required_argument, NULL, 'o' }

/* The one positional run id of a command; 0 or -1 (logged). */
static int one_run(const struct cli_args *a, int64_t *run)
{
	if (cli_positionals(a, 1, "a run id") < 0)
		return -1;
	return cli_parse_run(a->argv[a->next], run);
}

/* ---- runs ---------------------------------------------------------------- */

struct runs_args {
	struct store_filter f;
	char since[32], until[32];
	enum report_fmt fmt;
};

static int do_runs(struct store *st, const void *arg)
{
	const struct runs_args *r = arg;

	return report_runs(st, &r->f, r->fmt, stdout);
}

static int cmd_runs(const struct cli_ctx *ctx, int argc, char **argv)
{
	static const struct option opts[] = {
		O_WHEEL, { "since", required_argument, NULL, OPT_SINCE },
		{ "until", required_argument, NULL, OPT_UNTIL },
		{ "source", required_argument, NULL, OPT_SOURCE }, CLI_OPT_JSON, CLI_OPT_CSV, { 0 }
	};
	static struct runs_args r;
	struct cli_args a;
	int opt;

	memset(&r, 0, sizeof(r));
	cli_args_init(&a, &cli_query_cmds[0], argc, argv);
	while ((opt = cli_getopt(&a, "", opts)) > 0) {
		switch (opt) {
		case OPT_WHEEL: r.f.wheel = optarg; break;
		case OPT_SOURCE: r.f.source = optarg; break;
		case OPT_SINCE:
			if (cli_parse_date("--since", optarg, 0, r.since, sizeof(r.since)) < 0)
				return 2;
			r.f.since = r.since;
			break;
		case OPT_UNTIL:
			if (cli_parse_date("--until", optarg, 1, r.until, sizeof(r.until)) < 0)
				return 2;
			r.f.until = r.until;
			break;
		}
	}
	if (opt < 0 || cli_positionals(&a, 0, "") < 0 || cli_need_db(ctx, a.cmd) < 0)
		return 2;
	r.fmt = a.fmt;
	{
		struct pgstore_scope sc = { .all = true, .no_config = true };	/* a list needs no snapshot */

		return cli_query(ctx, &sc, do_runs, &r);
	}
}

/* ---- one run: show, impacts, peaks ---------------------------------------- */

struct run_args {
	int64_t run;
	enum report_fmt fmt;
};

static int do_show(struct store *st, const void *arg)
{
	const struct run_args *r = arg;

	return report_show(st, r->run, r->fmt, stdout);
}

static int do_impacts(struct store *st, const void *arg)
{
	const struct run_args *r = arg;

	return report_impacts(st, r->run, r->fmt, stdout);
}

static int do_peaks(struct store *st, const void *arg)
{
	const struct run_args *r = arg;

	return report_peaks(st, r->run, r->fmt, stdout);
}

/* A command on one run whose only options are formats: csv says whether it takes --csv. */
static int one_run_cmd(const struct cli_ctx *ctx, int argc, char **argv, const struct cli_cmd *cmd,
		       bool csv, cli_query_fn fn)
{
	static const struct option with_csv[] = { CLI_OPT_JSON, CLI_OPT_CSV, { 0 } };
	static const struct option json_only[] = { CLI_OPT_JSON, { 0 } };
	struct run_args r;
	struct cli_args a;

	cli_args_init(&a, cmd, argc, argv);
	if (cli_getopt(&a, "", csv ? with_csv : json_only) != 0 || one_run(&a, &r.run) < 0 ||
	    cli_need_db(ctx, cmd) < 0)
		return 2;
	r.fmt = a.fmt;
	{
		struct pgstore_scope sc = { .runs = &r.run, .nruns = 1, .details = true, .heavy = true };

		return cli_query(ctx, &sc, fn, &r);
	}
}

static int cmd_show(const struct cli_ctx *ctx, int argc, char **argv)
{
	return one_run_cmd(ctx, argc, argv, &cli_query_cmds[1], false, do_show);
}

static int cmd_impacts(const struct cli_ctx *ctx, int argc, char **argv)
{
	return one_run_cmd(ctx, argc, argv, &cli_query_cmds[2], true, do_impacts);
}

static int cmd_peaks(const struct cli_ctx *ctx, int argc, char **argv)
{
	return one_run_cmd(ctx, argc, argv, &cli_query_cmds[3], true, do_peaks);
}

static int do_modes(struct store *st, const void *arg)
{
	const struct run_args *r = arg;

	return report_modes(st, r->run, r->fmt, stdout);
}

static int cmd_modes(const struct cli_ctx *ctx, int argc, char **argv)
{
	return one_run_cmd(ctx, argc, argv, &cli_query_cmds[4], true, do_modes);
}

/* ---- spectrum --------------------------------------------------------------- */

struct spectrum_args {
	int64_t run;
	const char *channel, *quantity;
	double lo, hi;
	enum report_fmt fmt;
};

static int do_spectrum(struct store *st, const void *arg)
{
	const struct spectrum_args *s = arg;

	return report_spectrum(st, s->run, s->channel, s->quantity, s->lo, s->hi, s->fmt, stdout);
}

static int cmd_spectrum(const struct cli_ctx *ctx, int argc, char **argv)
{
	static const struct option opts[] = {
		O_CHANNEL, O_QUANTITY, { "band", required_argument, NULL, OPT_BAND }, CLI_OPT_JSON,
		CLI_OPT_CSV, { 0 }
	};
	struct spectrum_args s = { .lo = 0, .hi = INFINITY };
	struct cli_args a;
	int opt;

	cli_args_init(&a, &cli_query_cmds[5], argc, argv);
	while ((opt = cli_getopt(&a, "", opts)) > 0) {
		switch (opt) {
		case OPT_CHANNEL: s.channel = optarg; break;
		case OPT_QUANTITY:
			if (cli_parse_quantity(optarg) < 0)
				return 2;
			s.quantity = optarg;
			break;
		case OPT_BAND:
			if (cli_parse_band(optarg, &s.lo, &s.hi) < 0)
				return 2;
			break;
		}
	}
	if (opt < 0 || one_run(&a, &s.run) < 0 || cli_need_db(ctx, a.cmd) < 0)
		return 2;
	if (s.channel == NULL) {
		log_err("spectrum: --channel NAME is required");
		return 2;
	}
	s.fmt = a.fmt == REPORT_TABLE ? REPORT_CSV : a.fmt;	/* a spectrum is a column of numbers */
	{
		struct pgstore_scope sc = { .runs = &s.run, .nruns = 1, .details = true, .heavy = true };

		return cli_query(ctx, &sc, do_spectrum, &s);
	}
}

/* ---- diff and trend ----------------------------------------------------------- */

struct history_args {
	int64_t a, b;
	const char *wheel, *channel;
	double near, tol;
	enum report_fmt fmt;
	struct check_limits lim;	/* diff: NaN = not checked */
	const char *junit;		/* diff: the JUnit report's path, or NULL */
};

/* diff, and with limits (or a JUnit report) the check of b against a: 1 when a mode moved too much. */
static int do_diff(struct store *st, const void *arg)
{
	static struct check_result res;
	const struct history_args *h = arg;
	char name[64];
	int rc = history_diff(st, h->a, h->b, h->tol / 100, h->fmt, stdout);

	if (rc < 0 || (isnan(h->lim.max_shift) && isnan(h->lim.max_damping) && h->junit == NULL))
		return rc;
	if ((rc = check_against_run(st, h->a, h->b, &h->lim, &res)) < 0)
		return rc;
	check_log_failures(&res);
	snprintf(name, sizeof(name), "impactctl diff %lld %lld", (long long)h->a, (long long)h->b);
	if (h->junit && (rc = check_write_junit(h->junit, name, &res)) < 0)
		return rc;
	return res.failed ? 1 : 0;
}

static int do_trend(struct store *st, const void *arg)
{
	const struct history_args *h = arg;

	return history_trend(st, h->wheel, h->channel, h->near, h->tol / 100, h->fmt, stdout);
}

static int cmd_diff(const struct cli_ctx *ctx, int argc, char **argv)
{
	static const struct option opts[] = {
		O_TOLERANCE, { "max-shift", required_argument, NULL, OPT_MAX_SHIFT },
		{ "max-damping-change", required_argument, NULL, OPT_MAX_DAMPING },
		{ "junit", required_argument, NULL, OPT_JUNIT }, CLI_OPT_JSON, CLI_OPT_CSV, { 0 }
	};
	struct history_args h = { .tol = 5, .lim = { .max_shift = NAN, .max_damping = NAN } };
	struct cli_args a;
	int opt;

	cli_args_init(&a, &cli_query_cmds[6], argc, argv);
	while ((opt = cli_getopt(&a, "", opts)) > 0) {
		if ((opt == OPT_TOLERANCE && cli_parse_tolerance(optarg, &h.tol) < 0) ||
		    (opt == OPT_MAX_SHIFT && cli_parse_limit("--max-shift", optarg, &h.lim.max_shift) < 0) ||
		    (opt == OPT_MAX_DAMPING && cli_parse_limit("--max-damping-change", optarg,
							       &h.lim.max_damping) < 0))
			return 2;
		if (opt == OPT_JUNIT)
			h.junit = optarg;
	}
	h.lim.tol = h.tol / 100;
	if (opt < 0 || cli_positionals(&a, 2, "two run ids") < 0 ||
	    cli_parse_run(argv[a.next], &h.a) < 0 || cli_parse_run(argv[a.next + 1], &h.b) < 0 ||
	    cli_need_db(ctx, a.cmd) < 0)
		return 2;
	h.fmt = a.fmt;
	{
		int64_t two[2] = { h.a, h.b };
		struct pgstore_scope sc = { .runs = two, .nruns = 2, .details = true };

		return cli_query(ctx, &sc, do_diff, &h);
	}
}

static int cmd_trend(const struct cli_ctx *ctx, int argc, char **argv)
{
	static const struct option opts[] = {
		O_WHEEL, O_CHANNEL, { "near", required_argument, NULL, OPT_NEAR }, O_TOLERANCE,
		CLI_OPT_JSON, CLI_OPT_CSV, { 0 }
	};
	struct history_args h = { .channel = "radial", .tol = 5 };
	struct cli_args a;
	int opt;

	cli_args_init(&a, &cli_query_cmds[7], argc, argv);
	while ((opt = cli_getopt(&a, "", opts)) > 0) {
		switch (opt) {
		case OPT_WHEEL: h.wheel = optarg; break;
		case OPT_CHANNEL: h.channel = optarg; break;
		case OPT_TOLERANCE:
			if (cli_parse_tolerance(optarg, &h.tol) < 0)
				return 2;
			break;
		case OPT_NEAR:
			if (cli_parse_num("--near", optarg, &h.near) < 0 || !(h.near > 0)) {
				log_err("--near %s: must be a frequency > 0 Hz", optarg);
				return 2;
			}
			break;
		}
	}
	if (opt < 0 || cli_positionals(&a, 0, "") < 0)
		return 2;
	if (h.wheel == NULL) {
		log_err("trend: --wheel ID is required");
		return 2;
	}
	if (cli_need_db(ctx, a.cmd) < 0)
		return 2;
	h.fmt = a.fmt;
	{
		static const char *const peaks[] = { "peaks", NULL };	/* what a trend reads */
		struct pgstore_scope sc = { .wheel = h.wheel, .tables = peaks, .channel = h.channel,
					    .no_config = true };

		return cli_query(ctx, &sc, do_trend, &h);
	}
}

/* ---- export and plot --------------------------------------------------------- */

struct file_args {
	int64_t run;
	enum export_fmt format;
	const char *channel, *quantity, *output;
	int logx, stability, labels, phase;
	int64_t runs[PLOT_MAX_RUNS];	/* plot: the runs on one figure */
	size_t nruns;
};

static int do_export(struct store *st, const void *arg)
{
	const struct file_args *f = arg;

	return export_run(st, f->run, f->format, f->output);
}

static int do_plot(struct store *st, const void *arg)
{
	const struct file_args *f = arg;

	return plot_runs(st, f->runs, f->nruns, f->channel, f->quantity,
			 (f->logx ? PLOT_LOGX : 0) | (f->stability ? PLOT_STABILITY : 0) |
			 (f->labels ? PLOT_LABELS : 0) | (f->phase ? PLOT_PHASE : 0), f->output);
}

static int cmd_export(const struct cli_ctx *ctx, int argc, char **argv)
{
	static const struct option opts[] = {
		{ "format", required_argument, NULL, OPT_FORMAT }, O_OUTPUT, { 0 }
	};
	struct file_args f = { 0 };
	const char *format = NULL;
	struct cli_args a;
	int opt;

	cli_args_init(&a, &cli_query_cmds[8], argc, argv);
	while ((opt = cli_getopt(&a, "o:", opts)) > 0) {
		if (opt == OPT_FORMAT)
			format = optarg;
		else
			f.output = optarg;
	}
	if (opt < 0 || one_run(&a, &f.run) < 0)
		return 2;
	if (format == NULL || export_parse_format(format, &f.format) < 0) {
		log_err("export: --format uff58, uff55, csv or json is required");
		return 2;
	}
	if (f.output == NULL) {
		log_err("export: -o FILE is required");
		return 2;
	}
	if (cli_need_db(ctx, a.cmd) < 0)
		return 2;
	{
		struct pgstore_scope sc = { .runs = &f.run, .nruns = 1, .details = true, .heavy = true };

		return cli_query(ctx, &sc, do_export, &f);
	}
}

static int cmd_plot(const struct cli_ctx *ctx, int argc, char **argv)
{
	static const struct option opts[] = {
		O_CHANNEL, O_QUANTITY, { "log", no_argument, NULL, OPT_LOG },
		{ "stability", no_argument, NULL, OPT_STABILITY },
		{ "labels", no_argument, NULL, OPT_LABELS }, { "phase", no_argument, NULL, OPT_PHASE },
		O_OUTPUT, { 0 }
	};
	struct file_args f = { 0 };
	struct cli_args a;
	int opt;

	cli_args_init(&a, &cli_query_cmds[9], argc, argv);
	while ((opt = cli_getopt(&a, "o:", opts)) > 0) {
		switch (opt) {
		case OPT_CHANNEL: f.channel = optarg; break;
		case OPT_LOG: f.logx = 1; break;
		case OPT_STABILITY: f.stability = 1; break;
		case OPT_LABELS: f.labels = 1; break;
		case OPT_PHASE: f.phase = 1; break;
		case 'o': f.output = optarg; break;
		case OPT_QUANTITY:
			if (cli_parse_quantity(optarg) < 0)
				return 2;
			f.quantity = optarg;
			break;
		}
	}
	if (opt < 0)
		return 2;
	if (a.next >= argc || argc - a.next > PLOT_MAX_RUNS) {
		log_err("plot: one run id, or up to %d to lay over each other", PLOT_MAX_RUNS);
		return 2;
	}
	for (int i = a.next; i < argc; i++)
		if (cli_parse_run(argv[i], &f.runs[f.nruns++]) < 0)
			return 2;
	if (f.output == NULL) {
		log_err("plot: -o FILE.png, FILE.svg or FILE.pdf is required");
		return 2;
	}
	if (cli_need_db(ctx, a.cmd) < 0)
		return 2;
	{
		struct pgstore_scope sc = { .runs = f.runs, .nruns = (size_t)f.nruns, .details = true,
					    .heavy = true };

		return cli_query(ctx, &sc, do_plot, &f);
	}
}

/* ---- reprocess (cli_reprocess.c) ------------------------------------------- */

static int cmd_reprocess(const struct cli_ctx *ctx, int argc, char **argv)
{
	return cli_reprocess(ctx, argc, argv, &cli_query_cmds[10]);
}

/* ---- import --------------------------------------------------------------- */

/* Copy the runs of each FILE (a daemon's spill file) into the store. */
static int cmd_import(const struct cli_ctx *ctx, int argc, char **argv)
{
	static const struct option opts[] = { { 0 } };
	struct store_import_result res;
	struct store *st;
	struct cli_args a;
	int rc = 0;

	cli_args_init(&a, &cli_query_cmds[11], argc, argv);
	if (cli_getopt(&a, "", opts) != 0 || cli_need_db(ctx, a.cmd) < 0)
		return 2;
	if (a.next >= a.argc) {
		log_err("import: needs at least one FILE (a spill file: impactd keeps one in "
			"[daemon] record_dir when the store will not take a session)");
		return 2;
	}
	if (store_open(&st, ctx->db, STORE_RW) < 0)
		return 1;
	for (int i = a.next; i < a.argc; i++) {
		if (store_import(st, a.argv[i], &res) < 0) {
			rc = 1;
			continue;
		}
		printf("%s: %d run%s imported", a.argv[i], res.imported, res.imported == 1 ? "" : "s");
		if (res.imported)
			printf(" as run%s %lld%s", res.imported > 1 ? "s" : "", (long long)res.first_id,
			       res.imported > 1 ? "..." : "");
		if (res.imported > 1)
			printf("%lld", (long long)res.last_id);
		if (res.skipped)
			printf(", %d already in the store", res.skipped);
		putchar('\n');
	}
	store_close(st);
	return rc;
}

const struct cli_cmd cli_query_cmds[] = {
	{ "runs", "[--wheel ID] [--since DATE] [--until DATE] [--source TEXT] [--json|--csv]",
	  "the stored runs, oldest first; DATE: YYYY-MM-DD or YYYY-MM-DDTHH:MM:SSZ (UTC)", cmd_runs },
	{ "show", "RUN [--json]", "a run's provenance: source, program, sampling, channels, "
	  "verdicts, configuration", cmd_show },
	{ "impacts", "RUN [--json|--csv]", "every hit of a run with its verdict", cmd_impacts },
	{ "peaks", "RUN [--json|--csv]", "a run's peaks and antiresonances with their damping",
	  cmd_peaks },
	{ "modes", "RUN [--json|--csv]", "a run's fitted modes: frequency, damping and shape on each "
	  "channel", cmd_modes },
	{ "spectrum", "RUN --channel NAME [--quantity Q] [--band LO:HI] [--csv|--json]",
	  "one stored spectrum, line by line (CSV unless --json)", cmd_spectrum },
	{ "diff", "RUN_A RUN_B [--tolerance PCT] [--max-shift PCT] [--max-damping-change PCT] "
	  "[--junit FILE] [--json|--csv]", "each peak's shift between two runs, Hz and %; with a "
	  "limit, exit 1 naming each mode that moved more", cmd_diff },
	{ "trend", "--wheel ID [--channel NAME] [--near HZ] [--tolerance PCT] [--json|--csv]",
	  "one wheel's modes over its runs", cmd_trend },
	{ "export", "RUN --format uff58|uff55|csv|json -o FILE", "a run's spectra (uff55: its modes) for other tools",
	  cmd_export },
	{ "plot", "RUN [RUN...] [--channel NAME] [--quantity Q] [--log] [--stability] [--labels] [--phase] -o FILE.png|.svg|.pdf",
	  "a run's spectrum with its peaks and the model's frequencies, or with the modal fit's "
	  "stabilisation chart", cmd_plot },
	{ "reprocess", "RUN | --wheel ID --all [--since DATE] [--set SECTION.KEY=VALUE]... "
	  "[--quiet] [--json]", "analyse a run's stored records again, as a new run; --all: every "
	  "original run of the wheel", cmd_reprocess },
	{ "import", "FILE...", "copy the runs of a daemon's spill file into the store (again: "
	  "nothing twice)", cmd_import },
	{ NULL, NULL, NULL, NULL }
};
