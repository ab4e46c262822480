/*
 * report_modes.c - a run's fitted modes as text (see report.h): the mode
 * and its shape are each described once, and the one renderer writes them
 * as rows (table, CSV) or as nested JSON objects.
 */
#include "report.h"
#include "json.h"
#include "store.h"

#include <stdio.h>
#include <string.h>

static const struct report_col mode_cols[] = {
	{ "n", REPORT_INT, "%3lld", NULL, NULL, 0 },
	{ "frequency_hz", REPORT_NUM, "%14.3f", "%.4f", "frequency [Hz]", 0 },
	{ "damping_ratio", REPORT_NUM, "%9.5f", "%.7g", "damping", 0 },
	{ "quality", REPORT_NUM, "%7.3f", "%.5f", "mpc", 0 },
	{ "stable_orders", REPORT_INT, "%6lld", NULL, "stable", 0 },
	{ "source", REPORT_STR, "%-7s", NULL, NULL, 0 },
};

static const struct report_col shape_cols[] = {
	{ "magnitude", REPORT_NUM, "%9.4f", "%.6f", NULL, 0 },
	{ "phase_deg", REPORT_NUM, "%11.2f", "%.5f", "phase [deg]", 0 },
};

static const struct report_col channel_col = { "channel", REPORT_STR, "%-10s", NULL, NULL, 0 };

#define NMODE REPORT_N(mode_cols)
#define NSHAPE REPORT_N(shape_cols)
#define NROW (NMODE + 1 + NSHAPE)	/* a table's or a CSV's row: a mode, a channel, its shape */

struct modes_out {
	struct report_rows rows;
	FILE *out;
	enum report_fmt fmt;
	int n;
};

static void mode_vals(const struct store_fit_mode *m, struct report_val *v)
{
	v[0] = REPORT_INTV(m->n);
	v[1] = REPORT_NUMV(m->frequency_hz);
	v[2] = REPORT_NUMV(m->damping_ratio);
	v[3] = REPORT_NUMV(m->mpc);
	v[4] = REPORT_INTV(m->stable_orders);
	v[5] = REPORT_STRV(m->source);
}

static int mode_out(void *arg, const struct store_fit_mode *m)
{
	struct modes_out *o = arg;
	struct report_val v[NROW];

	mode_vals(m, v);
	if (o->fmt != REPORT_JSON) {
		for (size_t i = 0; i < m->nshape; i++) {
			v[NMODE] = REPORT_STRV(m->shape[i].channel);
			v[NMODE + 1] = REPORT_NUMV(m->shape[i].magnitude);
			v[NMODE + 2] = REPORT_NUMV(m->shape[i].phase_deg);
			report_row(&o->rows, v);
		}
		return 0;
	}
	fputs(o->n++ ? ",\n {" : "\n {", o->out);
	report_members(o->out, mode_cols, NMODE, v);
	fputs(", \"shape\": {", o->out);
	for (size_t i = 0; i < m->nshape; i++) {
		struct report_val s[] = { REPORT_NUMV(m->shape[i].magnitude),
					  REPORT_NUMV(m->shape[i].phase_deg) };

		fputs(i ? ", " : "", o->out);
		json_str(o->out, m->shape[i].channel);
		fputs(": ", o->out);
		report_object(o->out, shape_cols, NSHAPE, s);
	}
	fputs("}}", o->out);
	return 0;
}

static int fit_out(void *arg, const char *channel, double fit)
{
	FILE *out = arg;

	report_text(out, "  %s", channel);
	fprintf(out, " %.5f", fit);
	return 0;
}

int report_modes(struct store *st, int64_t run, enum report_fmt fmt, FILE *out)
{
	struct modes_out o = { .out = out, .fmt = fmt };
	struct report_col row[NROW];
	struct store_run sr;
	int rc;

	memcpy(row, mode_cols, sizeof(mode_cols));
	row[NMODE] = channel_col;
	memcpy(row + NMODE + 1, shape_cols, sizeof(shape_cols));
	if ((rc = store_get_run(st, run, &sr)) < 0)
		return rc;
	if (fmt == REPORT_JSON) {
		fputc('[', out);
		rc = store_foreach_mode(st, run, mode_out, &o);
		fputs(o.n ? "\n]\n" : "]\n", out);
		return rc;
	}
	report_rows_begin(&o.rows, out, fmt, row, NROW);
	rc = store_foreach_mode(st, run, mode_out, &o);
	report_rows_end(&o.rows, "no fitted modes (impactctl reprocess fits a run stored before)");
	if (rc == 0 && fmt == REPORT_TABLE && o.rows.n > 0) {
		fputs("\nfit (1 - |data - model|^2 / |data|^2):", out);
		rc = store_foreach_mode_fit(st, run, fit_out, out);
		fputc('\n', out);
	}
	return rc;
}
