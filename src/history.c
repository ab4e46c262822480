/*
 * history.c - runs against runs (see history.h).
 */
#include "history.h"
#include "vec.h"
#include "json.h"
#include "log.h"
#include "match.h"
#include "cfg.h"
#include "store.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define HIST_PEAKS MATCH_MAX

struct peakset {
	const char *channel;	/* only this channel */
	int n;
	double f[HIST_PEAKS];
	double zeta[HIST_PEAKS];
};

static int take_peak(void *arg, const struct store_peak *p)
{
	struct peakset *s = arg;

	if (p->antiresonance)
		return 0;
	if (s->n == HIST_PEAKS) {	/* a run stores fewer per channel: never silently cut */
		log_err("channel '%s': more than %d peaks to compare", p->channel, HIST_PEAKS);
		return -E2BIG;
	}
	s->f[s->n] = p->frequency_hz;
	s->zeta[s->n++] = p->damping_ratio;
	return 0;
}

static int load_peaks(struct store *st, int64_t run, const char *channel, struct peakset *s)
{
	s->channel = channel;
	s->n = 0;
	return store_foreach_peak(st, run, channel, take_peak, s);
}

/* ---- diff --------------------------------------------------------------- */

static const struct report_col pair_cols[] = {
	{ "channel", REPORT_STR, "%-10s", NULL, NULL, 0 },
	{ "frequency_a_hz", REPORT_NUM, "%13.2f", "%.4f", "run a [Hz]", 0 },
	{ "frequency_b_hz", REPORT_NUM, "%13.2f", "%.4f", "run b [Hz]", 0 },
	{ "shift_hz", REPORT_NUM, "%+10.2f", "%.4f", "shift [Hz]", 0 },
	{ "shift_percent", REPORT_NUM, "%+9.3f", "%.4f", "shift [%]", 0 },
	{ "only_in_run", REPORT_NUM, "  only in run %.0f", NULL, NULL, REPORT_NOTE },
};

/* One pair of peaks (a NaN frequency: the peak is in the other run only, run `only`). */
static void pair_row(struct report_rows *r, const char *channel, double fa, double fb, double only)
{
	struct report_val v[] = {
		REPORT_STRV(channel), REPORT_NUMV(fa), REPORT_NUMV(fb), REPORT_NUMV(fb - fa),
		REPORT_NUMV(100 * (fb - fa) / fa), REPORT_NUMV(only),
	};

	report_row(r, v);
}

/* The pairs of one channel's peaks in runs a and b. */
static int diff_channel(struct store *st, int64_t a, int64_t b, const char *channel, double tol,
			struct report_rows *r)
{
	static struct peakset pa, pb;
	static int ma[HIST_PEAKS], mb[HIST_PEAKS];
	int rc;

	if ((rc = load_peaks(st, a, channel, &pa)) < 0 || (rc = load_peaks(st, b, channel, &pb)) < 0)
		return rc;
	if ((rc = match_nearest(pa.f, (size_t)pa.n, pb.f, (size_t)pb.n, tol, ma, mb)) < 0)
		return rc;
	for (int k = 0; k < pa.n; k++)
		pair_row(r, channel, pa.f[k], ma[k] >= 0 ? pb.f[ma[k]] : NAN, ma[k] >= 0 ? NAN : (double)a);
	for (int k = 0; k < pb.n; k++)
		if (mb[k] < 0)
			pair_row(r, channel, NAN, pb.f[k], (double)b);
	return 0;
}

int history_diff(struct store *st, int64_t a, int64_t b, double tol, enum report_fmt fmt,
		 FILE *out)
{
	struct store_channel ca[CFG_MAX_CHANNELS], cb[CFG_MAX_CHANNELS];
	struct store_run ra, rb;
	struct report_rows r;
	int rc, na, nb;

	if ((rc = store_get_run(st, a, &ra)) < 0 || (rc = store_get_run(st, b, &rb)) < 0)
		return rc;
	if ((na = store_get_channels(st, a, ca, CFG_MAX_CHANNELS)) < 0 ||
	    (nb = store_get_channels(st, b, cb, CFG_MAX_CHANNELS)) < 0)
		return na < 0 ? na : nb;
	if (fmt == REPORT_JSON)
		fprintf(out, "{\"run_a\": %lld, \"run_b\": %lld, \"tolerance_percent\": %.10g, \"pairs\": ",
			(long long)a, (long long)b, 100 * tol);
	else if (fmt == REPORT_TABLE)
		fprintf(out, "run %lld (%s) -> run %lld (%s)\n\n", (long long)a, ra.started_at,
			(long long)b, rb.started_at);
	report_rows_begin(&r, out, fmt, pair_cols, REPORT_N(pair_cols));
	for (int i = 0; i < na; i++) {
		int in_b = 0;

		for (int j = 0; j < nb; j++)
			in_b |= strcmp(ca[i].name, cb[j].name) == 0;
		if (in_b && !ca[i].force && (rc = diff_channel(st, a, b, ca[i].name, tol, &r)) < 0)
			return rc;
	}
	if (fmt == REPORT_JSON)
		fputs(r.n ? "\n]}\n" : "]}\n", out);
	else
		report_rows_end(&r, "no peaks to compare");
	return 0;
}

/* ---- trend -------------------------------------------------------------- */

/* A wheel's runs, oldest first. */
struct runlist {
	size_t n, cap;
	struct { int64_t id; char started[32]; } *r;
};

static int take_run(void *arg, const struct store_run *r)
{
	struct runlist *l = arg;

	if (vec_grow(&l->r, &l->cap, l->n, sizeof(*l->r), 256) < 0)
		return -ENOMEM;
	l->r[l->n].id = r->id;
	snprintf(l->r[l->n++].started, sizeof(l->r[0].started), "%s", r->started_at);
	return 0;
}

/* Index of the peak of s nearest f within tol, or -1. */
static int nearest(const struct peakset *s, double f, double tol)
{
	int best = -1;

	for (int i = 0; i < s->n; i++)
		if (fabs(s->f[i] - f) <= tol * f && (best < 0 || fabs(s->f[i] - f) < fabs(s->f[best] - f)))
			best = i;
	return best;
}

/* The modes to follow: the one nearest `near` (> 0), else every peak of the first run. */
static int references(struct store *st, const struct runlist *runs, const char *wheel,
		      const char *channel, double near, double tol, double *refs)
{
	static struct peakset first;
	int rc, k = -1;

	if (near <= 0) {
		if ((rc = load_peaks(st, runs->r[0].id, channel, &first)) < 0)
			return rc;
		if (first.n == 0) {
			log_err("wheel '%s': the first run has no peak on channel '%s'", wheel, channel);
			return -ENOENT;
		}
		memcpy(refs, first.f, sizeof(double) * (size_t)first.n);
		return first.n;
	}
	/* the mode nearest `near` in the first run that has one within tol */
	for (size_t r = 0; r < runs->n && k < 0; r++) {
		if ((rc = load_peaks(st, runs->r[r].id, channel, &first)) < 0)
			return rc;
		k = nearest(&first, near, tol);
	}
	if (k < 0) {
		log_err("wheel '%s': no peak on channel '%s' within %.3g %% of %g Hz", wheel, channel,
			100 * tol, near);
		return -ENOENT;
	}
	refs[0] = first.f[k];
	return 1;
}

static const struct report_col point_cols[] = {
	{ "reference_hz", REPORT_NUM, "%.1f", "%.4f", NULL, REPORT_NO_TABLE },
	{ "run_id", REPORT_INT, "%4lld", NULL, "run", 0 },
	{ "started_at", REPORT_STR, "%-20s", NULL, "started (UTC)", 0 },
	{ "frequency_hz", REPORT_NUM, "%14.2f", "%.4f", "frequency [Hz]", 0 },
	{ "shift_hz", REPORT_NUM, "%+10.2f", "%.4f", "shift [Hz]", 0 },
	{ "shift_percent", REPORT_NUM, "%+9.3f", "%.4f", "shift [%]", 0 },
	{ "damping_ratio", REPORT_NUM, "%9.5f", "%.7g", "damping", 0 },
};

/* One mode followed over the runs (their peaks: sets [runs->n]), as it moves; r: its rows. */
static int series(const struct runlist *runs, const struct peakset *sets, double ref, double tol,
		  struct report_rows *r)
{
	double track = ref, f0 = NAN, last = NAN;

	for (size_t i = 0; i < runs->n; i++) {
		const struct peakset *cur = &sets[i];
		int k;

		if ((k = nearest(cur, track, tol)) >= 0) {
			track = last = cur->f[k];	/* follow the mode as it moves */
			if (isnan(f0))
				f0 = track;
		}
		{
			double f = k >= 0 ? cur->f[k] : NAN;
			struct report_val v[] = {
				REPORT_NUMV(ref), REPORT_INTV(runs->r[i].id), REPORT_STRV(runs->r[i].started),
				REPORT_NUMV(f), REPORT_NUMV(f - f0), REPORT_NUMV(100 * (f - f0) / f0),
				REPORT_NUMV(k >= 0 ? cur->zeta[k] : NAN),
			};

			report_row(r, v);
		}
	}
	if (r->fmt == REPORT_TABLE && isfinite(f0) && last != f0)
		fprintf(r->out, "  %s %.2f Hz (%+.3f %%) since the first run%s\n",
			last > f0 ? "rose" : "fell", fabs(last - f0), 100 * (last - f0) / f0,
			last > f0 ? ": as a thinner (worn) tread does" : "");
	return 0;
}

static int trend(struct store *st, const struct runlist *runs, const char *wheel,
		 const char *channel, const double *refs, int nref, double tol, enum report_fmt fmt,
		 FILE *out)
{
	struct peakset *sets = malloc(sizeof(*sets) * runs->n);	/* every run's, read once */
	struct report_rows r;
	int rc;

	if (sets == NULL)
		return -ENOMEM;
	for (size_t i = 0; i < runs->n; i++)
		if ((rc = load_peaks(st, runs->r[i].id, channel, &sets[i])) < 0) {
			free(sets);
			return rc;
		}
	rc = 0;

	if (fmt == REPORT_JSON) {
		fputs("{\"wheel\": ", out);
		json_str(out, wheel);
		fputs(", \"channel\": ", out);
		json_str(out, channel);
		fputs(", \"series\": [", out);
	} else if (fmt == REPORT_TABLE) {
		report_text(out, "wheel %s", wheel);
		report_text(out, ", channel %s", channel);
		fprintf(out, ", %zu run%s\n", runs->n, runs->n == 1 ? "" : "s");
	} else {	/* CSV: one list for every mode */
		report_rows_begin(&r, out, fmt, point_cols, REPORT_N(point_cols));
	}
	for (int m = 0; m < nref; m++) {
		if (fmt == REPORT_JSON)
			fprintf(out, "%s{\"reference_hz\": %.10g, \"points\": ", m ? ",\n " : "\n ", refs[m]);
		else if (fmt == REPORT_TABLE)
			fprintf(out, "\nmode near %.1f Hz (a mode not within %.3g %% of the last one "
				     "found: -)\n", refs[m], 100 * tol);
		if (fmt != REPORT_CSV) {
			report_rows_begin(&r, out, fmt, point_cols, REPORT_N(point_cols));
			r.indent = "  ";
		}
		if ((rc = series(runs, sets, refs[m], tol, &r)) < 0)
			break;
		if (fmt == REPORT_JSON)
			fputs("]}", out);
	}
	free(sets);
	if (rc < 0)
		return rc;
	if (fmt == REPORT_JSON)
		fputs("\n]}\n", out);
	return 0;
}

int history_trend(struct store *st, const char *wheel, const char *channel, double near,
		  double tol, enum report_fmt fmt, FILE *out)
{
	static double refs[HIST_PEAKS];
	struct store_filter f = { .wheel = wheel };
	struct runlist runs = { 0 };
	int rc, nref;

	if ((rc = store_foreach_run(st, &f, take_run, &runs)) < 0)
		goto out;
	if (runs.n == 0) {
		log_err("no run of wheel '%s' in the database", wheel);
		rc = -ENOENT;
		goto out;
	}
	if ((rc = nref = references(st, &runs, wheel, channel, near, tol, refs)) < 0)
		goto out;
	rc = trend(st, &runs, wheel, channel, refs, nref, tol, fmt, out);
out:
	free(runs.r);
	return rc;
}
