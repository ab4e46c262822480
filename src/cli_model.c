/*
 * cli_model.c - the wheel model's commands (see cli_model.h).
 */
#include "cli_model.h"
#include "pgstore.h"
#include "cfg.h"
#include "log.h"
#include "model.h"
#include "plot.h"
#include "store.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

enum { OPT_CONFIG = 256, OPT_RECEPTANCE, OPT_THETA, OPT_BAND, OPT_STEP, OPT_SWEEP, OPT_TOLERANCE };

/* KEY=LO:HI:STEP */
static int parse_sweep(const char *s, char *key, size_t len, double *lo, double *hi, double *step)
{
	const char *eq = strchr(s, '=');
	char *end;

	if (eq == NULL || (size_t)(eq - s) >= len || eq == s)
		goto bad;
	memcpy(key, s, (size_t)(eq - s));
	key[eq - s] = '\0';
	*lo = strtod(eq + 1, &end);
	if (end == eq + 1 || *end != ':')
		goto bad;
	*hi = strtod(end + 1, &end);
	if (*end != ':')
		goto bad;
	*step = strtod(end + 1, &end);
	if (*end || !(*step > 0) || !(*hi >= *lo) || (*hi - *lo) / *step > 100000)
		goto bad;
	return 0;
bad:
	log_err("--sweep %s: expected KEY=LO:HI:STEP with LO <= HI and STEP > 0 "
		"(at most 100000 steps)", s);
	return -1;
}

struct model_args {
	const char *config, *receptance, *sweep, *output;
	double theta, lo, hi, step;
	bool band;
	enum report_fmt fmt;
};

/* --sweep KEY=LO:HI:STEP: the frequencies against one parameter (paper Figs. 5, 6). */
static int sweep(const struct model_args *m, const struct cfg *c)
{
	char key[64];
	double lo, hi, step;

	if (parse_sweep(m->sweep, key, sizeof(key), &lo, &hi, &step) < 0)
		return 2;
	if (m->output)
		return plot_model_sweep(&c->wheel, key, lo, hi, step, m->output) < 0 ? 1 : 0;
	return model_print_sweep(&c->wheel, key, lo, hi, step, m->fmt, stdout) < 0 ? 2 : 0;
}

/* --receptance radial|axial: the model's receptance (paper Figs. 8, 11). */
static int receptance(const struct model_args *m, const struct cfg *c)
{
	int axial = strcmp(m->receptance, "axial") == 0;
	double lo = m->band ? m->lo : 100, hi = m->band ? m->hi : 5000;	/* Fig. 8's range */

	if (!axial && strcmp(m->receptance, "radial") != 0) {
		log_err("--receptance %s: radial or axial", m->receptance);
		return 2;
	}
	if (!(lo > 0) || (hi - lo) / m->step > 1e7) {
		log_err("--band: the receptance needs 0 < LO, and at most 1e7 steps");
		return 2;
	}
	if (m->output)
		return plot_model_receptance(&c->wheel, axial, m->theta * M_PI / 180, lo, hi,
					     m->output) < 0 ? 1 : 0;
	return model_print_receptance(&c->wheel, axial, m->theta * M_PI / 180, lo, hi, m->step,
				      m->fmt == REPORT_TABLE ? REPORT_CSV : m->fmt, stdout) < 0 ? 2 : 0;
}

static int cmd_model(const struct cli_ctx *ctx, int argc, char **argv)
{
	static const struct option opts[] = {
		{ "config", required_argument, NULL, OPT_CONFIG },
		{ "receptance", required_argument, NULL, OPT_RECEPTANCE },
		{ "theta", required_argument, NULL, OPT_THETA },
		{ "band", required_argument, NULL, OPT_BAND },
		{ "step", required_argument, NULL, OPT_STEP },
		{ "sweep", required_argument, NULL, OPT_SWEEP },
		{ "plot", required_argument, NULL, 'o' }, { "output", required_argument, NULL, 'o' },
		CLI_OPT_JSON, CLI_OPT_CSV, { 0 }
	};
	static struct cfg c;
	struct model_args m = { .step = 1 };
	struct cli_args a;
	int opt;

	(void)ctx;
	cli_args_init(&a, &cli_model_cmds[0], argc, argv);
	while ((opt = cli_getopt(&a, "o:", opts)) > 0) {
		switch (opt) {
		case OPT_CONFIG: m.config = optarg; break;
		case OPT_RECEPTANCE: m.receptance = optarg; break;
		case OPT_SWEEP: m.sweep = optarg; break;
		case 'o': m.output = optarg; break;
		case OPT_THETA:
			if (cli_parse_num("--theta", optarg, &m.theta) < 0)
				return 2;
			break;
		case OPT_BAND:
			if (cli_parse_band(optarg, &m.lo, &m.hi) < 0)
				return 2;
			m.band = true;
			break;
		case OPT_STEP:
			if (cli_parse_num("--step", optarg, &m.step) < 0 || !(m.step > 0)) {
				log_err("--step %s: must be a frequency step > 0 Hz", optarg);
				return 2;
			}
			break;
		}
	}
	if (opt < 0 || cli_positionals(&a, 0, "") < 0)
		return 2;
	m.fmt = a.fmt;
	if ((m.config ? cfg_load(&c, m.config) : cfg_defaults(&c)) < 0)
		return 2;
	if (m.sweep)
		return sweep(&m, &c);
	if (m.receptance)
		return receptance(&m, &c);
	return model_print_modes(&c.wheel, m.fmt, stdout) < 0 ? 1 : 0;
}

struct compare_args {
	int64_t run;
	double tol;
	enum report_fmt fmt;
};

static int do_compare(struct store *st, const void *arg)
{
	const struct compare_args *c = arg;

	return model_compare(st, c->run, c->tol / 100, c->fmt, stdout);
}

static int cmd_compare(const struct cli_ctx *ctx, int argc, char **argv)
{
	static const struct option opts[] = {
		{ "tolerance", required_argument, NULL, OPT_TOLERANCE }, CLI_OPT_JSON, CLI_OPT_CSV,
		{ 0 }
	};
	struct compare_args c = { .tol = 5 };
	struct cli_args a;
	int opt;

	cli_args_init(&a, &cli_model_cmds[1], argc, argv);
	while ((opt = cli_getopt(&a, "", opts)) > 0)
		if (cli_parse_tolerance(optarg, &c.tol) < 0)
			return 2;
	if (opt < 0 || cli_positionals(&a, 1, "a run id") < 0 ||
	    cli_parse_run(argv[a.next], &c.run) < 0 || cli_need_db(ctx, a.cmd) < 0)
		return 2;
	c.fmt = a.fmt;
	{
		struct pgstore_scope sc = { .runs = &c.run, .nruns = 1, .details = true };

		return cli_query(ctx, &sc, do_compare, &c);
	}
}

const struct cli_cmd cli_model_cmds[] = {
	{ "model", "[--config F] [--receptance radial|axial [--theta DEG] [--band LO:HI] "
	  "[--step HZ]] [--sweep KEY=LO:HI:STEP] [--plot FILE.png|.svg|.pdf] [--json|--csv]",
	  "the wheel model's natural frequencies, receptance (paper Figs. 8, 11) or a sweep "
	  "(Figs. 5, 6)", cmd_model },
	{ "compare", "RUN [--tolerance PCT] [--json|--csv]",
	  "a run's peaks against its wheel model's predictions", cmd_compare },
	{ NULL, NULL, NULL, NULL }
};
