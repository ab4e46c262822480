/*
 * report_impacts.c - a run's hits as rows (see report.h): each hit with
 * its verdict and, for each channel, its peak in percent of the
 * channel's full scale (the run's range_v through the channel's
 * sensitivity), so an overload shows on the channel that clipped.
 */
#include "report.h"
#include "cfg.h"
#include "store.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define NFIXED 8		/* the columns before the channels' peaks */

static const struct report_col hit_cols[] = {
	{ "index", REPORT_INT, "%5lld", NULL, "hit", 0 },
	{ "sample_index", REPORT_INT, "%10lld", NULL, "frame", 0 },
	{ "time_s", REPORT_NUM, "%10.4f", "%.6f", "time [s]", 0 },
	{ "status", REPORT_STR, "%-8s", NULL, NULL, 0 },
	{ "reason", REPORT_STR, "%-10s", NULL, NULL, 0 },
	{ "double_hit_ratio", REPORT_NUM, "%-.3f", "%.4f", "2nd-hit ratio", 0 },
	{ "second_hit_ms", REPORT_NUM, "%7.1f", "%.2f", "2nd at [ms]", 0 },
	{ "double_hit_score", REPORT_NUM, "%6.2f", "%.3f", "score", 0 },
	{ "overrode", REPORT_STR, "  (the operator's; automatic: %s)", NULL, NULL, REPORT_NOTE },
};

/* The rows' shape for this run: the fixed columns, a peak per channel, the note. */
struct impacts {
	struct report_rows r;
	struct report_col cols[REPORT_N(hit_cols) + STORE_MAX_HIT_CHANNELS];
	char key[STORE_MAX_HIT_CHANNELS][48], head[STORE_MAX_HIT_CHANNELS][48];
	double full[STORE_MAX_HIT_CHANNELS];	/* each channel's full scale, physical units */
	size_t nch;
};

static int hit_row(void *arg, const struct store_hit *h)
{
	struct impacts *im = arg;
	struct report_val v[REPORT_N(hit_cols) + STORE_MAX_HIT_CHANNELS] = {
		REPORT_INTV(h->index), REPORT_INTV(h->sample_index), REPORT_NUMV(h->time_s),
		REPORT_STRV(h->accepted ? "accepted" : "rejected"), REPORT_STRV(h->reason),
		REPORT_NUMV(h->double_hit_ratio), REPORT_NUMV(h->second_hit_ms),
		REPORT_NUMV(h->double_hit_score),
	};

	for (size_t c = 0; c < im->nch; c++)	/* a truncated hit has none */
		v[NFIXED + c] = REPORT_NUMV(h->peak && c < h->nch ? 100 * h->peak[c] / im->full[c] : NAN);
	v[NFIXED + im->nch] = REPORT_STRV(h->overrode);
	report_row(&im->r, v);
	return 0;
}

/* The run's channels into im's columns, with their full scale from its configuration. */
static int channel_columns(struct store *st, int64_t run, struct impacts *im)
{
	static char text[16384];
	static struct cfg c;
	int rc;

	if ((rc = store_get_config(st, run, text, sizeof(text))) < 0 ||
	    (rc = cfg_load_text(&c, text, "the run's configuration")) < 0)
		return rc;
	memcpy(im->cols, hit_cols, sizeof(struct report_col) * NFIXED);
	im->nch = c.nch < STORE_MAX_HIT_CHANNELS ? c.nch : STORE_MAX_HIT_CHANNELS;
	for (size_t i = 0; i < im->nch; i++) {
		snprintf(im->key[i], sizeof(im->key[i]), "peak_percent_fs_%s", c.ch[i].name);
		snprintf(im->head[i], sizeof(im->head[i]), "%s [%% FS]", c.ch[i].name);
		im->cols[NFIXED + i] = (struct report_col){ im->key[i], REPORT_NUM, "%12.1f",
							    "%.3f", im->head[i], 0 };
		im->full[i] = c.acq.range_v * cfg_channel_units_per_volt(&c.ch[i]);
	}
	im->cols[NFIXED + im->nch] = hit_cols[NFIXED];
	return 0;
}

int report_impacts(struct store *st, int64_t run, enum report_fmt fmt, FILE *out)
{
	static struct impacts im;
	struct store_run sr;
	int rc;

	if ((rc = store_get_run(st, run, &sr)) < 0 || (rc = channel_columns(st, run, &im)) < 0)
		return rc;
	report_rows_begin(&im.r, out, fmt, im.cols, NFIXED + im.nch + 1);
	rc = store_foreach_hit(st, run, hit_row, &im);
	report_rows_end(&im.r, "no hits");
	return rc;
}
