/*
 * history.c - runs against runs (see history.h).
 */
#include "history.h"
#include "json.h"
#include "log.h"
#include "match.h"
#include "store.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define HIST_PEAKS MATCH_MAX
#define HIST_RUNS 4096

struct peakset {
	const char *channel;	/* only this channel */
	int n;
	double f[HIST_PEAKS];
	double zeta[HIST_PEAKS];
};

static int take_peak(void *arg, const struct store_peak *p)
{
	struct peakset *s = arg;

	if (!p->antiresonance && s->n < HIST_PEAKS) {
		s->f[s->n] = p->frequency_hz;
		s->zeta[s->n++] = p->damping_ratio;
	}
	return 0;
}

static int load_peaks(struct store *st, int64_t run, const char *channel, struct peakset *s)
{
	s->channel = channel;
	s->n = 0;
	return store_foreach_peak(st, run, channel, take_peak, s);
}

static int need_run(struct store *st, int64_t id, struct store_run *r)
{
	int rc = store_get_run(st, id, r);

	if (rc == -ENOENT)
		log_err("no run %lld in the database", (long long)id);
	return rc;
}

/* ---- diff --------------------------------------------------------------- */

int history_diff(struct store *st, int64_t a, int64_t b, double tol, enum report_fmt fmt,
		 FILE *out)
{
	static struct peakset pa, pb;
	static int ma[HIST_PEAKS], mb[HIST_PEAKS];
	struct store_channel ca[32], cb[32];
	struct store_run ra, rb;
	int rc, na, nb, rows = 0;

	if ((rc = need_run(st, a, &ra)) < 0 || (rc = need_run(st, b, &rb)) < 0)
		return rc;
	if ((na = store_get_channels(st, a, ca, 32)) < 0 || (nb = store_get_channels(st, b, cb, 32)) < 0)
		return na < 0 ? na : nb;
	if (fmt == REPORT_JSON)
		fprintf(out, "{\"run_a\": %lld, \"run_b\": %lld, \"tolerance_percent\": %.10g, \"pairs\": [",
			(long long)a, (long long)b, 100 * tol);
	else if (fmt == REPORT_CSV)
		fputs("channel,frequency_a_hz,frequency_b_hz,shift_hz,shift_percent\n", out);
	else
		fprintf(out, "run %lld (%s) -> run %lld (%s)\n\n%-10s  %13s  %13s  %10s  %9s\n",
			(long long)a, ra.started_at, (long long)b, rb.started_at, "channel", "run a [Hz]",
			"run b [Hz]", "shift [Hz]", "shift [%]");
	for (int i = 0; i < na; i++) {
		int in_b = 0;

		for (int j = 0; j < nb; j++)
			in_b |= strcmp(ca[i].name, cb[j].name) == 0;
		if (!in_b || ca[i].force)
			continue;
		if ((rc = load_peaks(st, a, ca[i].name, &pa)) < 0 ||
		    (rc = load_peaks(st, b, ca[i].name, &pb)) < 0)
			return rc;
		if ((rc = match_nearest(pa.f, (size_t)pa.n, pb.f, (size_t)pb.n, tol, ma, mb)) < 0)
			return rc;
		for (int k = 0; k < pa.n; k++) {
			double fa = pa.f[k], fb = ma[k] >= 0 ? pb.f[ma[k]] : NAN;

			if (fmt == REPORT_JSON) {
				fprintf(out, "%s{\"channel\": ", rows++ ? ",\n " : "\n ");
				json_str(out, ca[i].name);
				fprintf(out, ", \"frequency_a_hz\": %.10g, \"frequency_b_hz\": ", fa);
				json_num(out, fb);
				fputs(", \"shift_hz\": ", out);
				json_num(out, fb - fa);
				fputs(", \"shift_percent\": ", out);
				json_num(out, 100 * (fb - fa) / fa);
				fputc('}', out);
			} else if (fmt == REPORT_CSV) {
				fprintf(out, "%s,%.4f,", ca[i].name, fa);
				if (isfinite(fb))
					fprintf(out, "%.4f,%.4f,%.4f\n", fb, fb - fa, 100 * (fb - fa) / fa);
				else
					fputs(",,\n", out);
			} else if (isfinite(fb)) {
				fprintf(out, "%-10s  %13.2f  %13.2f  %+10.2f  %+9.3f\n", ca[i].name, fa, fb,
					fb - fa, 100 * (fb - fa) / fa);
			} else {
				fprintf(out, "%-10s  %13.2f  %13s  only in run %lld\n", ca[i].name, fa, "-",
					(long long)a);
			}
		}
		for (int k = 0; k < pb.n; k++) {
			if (mb[k] >= 0)
				continue;
			if (fmt == REPORT_JSON) {
				fprintf(out, "%s{\"channel\": ", rows++ ? ",\n " : "\n ");
				json_str(out, ca[i].name);
				fprintf(out, ", \"frequency_a_hz\": null, \"frequency_b_hz\": %.10g, "
					     "\"shift_hz\": null, \"shift_percent\": null}", pb.f[k]);
			} else if (fmt == REPORT_CSV) {
				fprintf(out, "%s,,%.4f,,\n", ca[i].name, pb.f[k]);
			} else {
				fprintf(out, "%-10s  %13s  %13.2f  only in run %lld\n", ca[i].name, "-",
					pb.f[k], (long long)b);
			}
		}
	}
	if (fmt == REPORT_JSON)
		fputs("\n]}\n", out);
	return 0;
}

/* ---- trend -------------------------------------------------------------- */

struct runlist {
	int n;
	int64_t id[HIST_RUNS];
	char started[HIST_RUNS][32];
};

static int take_run(void *arg, const struct store_run *r)
{
	struct runlist *l = arg;

	if (l->n < HIST_RUNS) {
		l->id[l->n] = r->id;
		snprintf(l->started[l->n++], sizeof(l->started[0]), "%s", r->started_at);
	}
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

int history_trend(struct store *st, const char *wheel, const char *channel, double near,
		  double tol, enum report_fmt fmt, FILE *out)
{
	static struct runlist runs;
	static struct peakset first, cur;
	static double refs[HIST_PEAKS];
	struct store_filter f = { .wheel = wheel };
	int rc, nref = 0;

	runs.n = 0;
	if ((rc = store_foreach_run(st, &f, take_run, &runs)) < 0)
		return rc;
	if (runs.n == 0) {
		log_err("no run of wheel '%s' in the database", wheel);
		return -ENOENT;
	}
	if ((rc = load_peaks(st, runs.id[0], channel, &first)) < 0)
		return rc;
	if (near > 0) {
		int k = -1;

		/* the mode nearest `near` in the first run that has one within tol */
		for (int r = 0; r < runs.n && k < 0; r++) {
			if ((rc = load_peaks(st, runs.id[r], channel, &first)) < 0)
				return rc;
			k = nearest(&first, near, tol);
		}
		if (k < 0) {
			log_err("wheel '%s': no peak on channel '%s' within %.3g %% of %g Hz", wheel,
				channel, 100 * tol, near);
			return -ENOENT;
		}
		refs[nref++] = first.f[k];
	} else {
		for (int i = 0; i < first.n; i++)
			refs[nref++] = first.f[i];
		if (nref == 0) {
			log_err("wheel '%s': the first run has no peak on channel '%s'", wheel, channel);
			return -ENOENT;
		}
	}
	if (fmt == REPORT_JSON) {
		fputs("{\"wheel\": ", out);
		json_str(out, wheel);
		fputs(", \"channel\": ", out);
		json_str(out, channel);
		fputs(", \"series\": [", out);
	} else if (fmt == REPORT_CSV) {
		fputs("reference_hz,run_id,started_at,frequency_hz,shift_hz,shift_percent,damping_ratio\n",
		      out);
	} else {
		fprintf(out, "wheel %s, channel %s, %d run%s\n", wheel, channel, runs.n,
			runs.n == 1 ? "" : "s");
	}
	for (int m = 0; m < nref; m++) {
		double track = refs[m], f0 = NAN, last = NAN;
		int points = 0;

		if (fmt == REPORT_JSON)
			fprintf(out, "%s{\"reference_hz\": %.10g, \"points\": [", m ? ",\n " : "\n ", refs[m]);
		else if (fmt == REPORT_TABLE)
			fprintf(out, "\nmode near %.1f Hz\n  %4s  %-20s  %14s  %10s  %9s  %9s\n", refs[m],
				"run", "started (UTC)", "frequency [Hz]", "shift [Hz]", "shift [%]", "damping");
		for (int r = 0; r < runs.n; r++) {
			int k;

			if ((rc = load_peaks(st, runs.id[r], channel, &cur)) < 0)
				return rc;
			k = nearest(&cur, track, tol);
			if (k >= 0) {
				track = cur.f[k];	/* follow the mode as it moves */
				if (isnan(f0))
					f0 = track;
				last = track;
			}
			if (fmt == REPORT_JSON) {
				fprintf(out, "%s{\"run_id\": %lld, \"started_at\": \"%s\", \"frequency_hz\": ",
					points++ ? ", " : "", (long long)runs.id[r], runs.started[r]);
				json_num(out, k >= 0 ? cur.f[k] : NAN);
				fputs(", \"shift_hz\": ", out);
				json_num(out, k >= 0 ? cur.f[k] - f0 : NAN);
				fputs(", \"shift_percent\": ", out);
				json_num(out, k >= 0 ? 100 * (cur.f[k] - f0) / f0 : NAN);
				fputs(", \"damping_ratio\": ", out);
				json_num(out, k >= 0 ? cur.zeta[k] : NAN);
				fputc('}', out);
			} else if (fmt == REPORT_CSV) {
				fprintf(out, "%.4f,%lld,%s,", refs[m], (long long)runs.id[r], runs.started[r]);
				if (k >= 0)
					fprintf(out, "%.4f,%.4f,%.4f,", cur.f[k], cur.f[k] - f0,
						100 * (cur.f[k] - f0) / f0);
				else
					fputs(",,,", out);
				if (k >= 0 && isfinite(cur.zeta[k]))
					fprintf(out, "%.6f", cur.zeta[k]);
				fputc('\n', out);
			} else if (k >= 0) {
				fprintf(out, "  %4lld  %-20s  %14.2f  %+10.2f  %+9.3f  ", (long long)runs.id[r],
					runs.started[r], cur.f[k], cur.f[k] - f0, 100 * (cur.f[k] - f0) / f0);
				if (isfinite(cur.zeta[k]))
					fprintf(out, "%9.5f\n", cur.zeta[k]);
				else
					fprintf(out, "%9s\n", "-");
			} else {
				fprintf(out, "  %4lld  %-20s  %14s  (no peak within %.3g %%)\n",
					(long long)runs.id[r], runs.started[r], "-", 100 * tol);
			}
		}
		if (fmt == REPORT_JSON)
			fputs("]}", out);
		else if (fmt == REPORT_TABLE && isfinite(f0) && last != f0)
			fprintf(out, "  %s %.2f Hz (%+.3f %%) since the first run%s\n",
				last > f0 ? "rose" : "fell", fabs(last - f0), 100 * (last - f0) / f0,
				last > f0 ? ": as a thinner (worn) tread does" : "");
	}
	if (fmt == REPORT_JSON)
		fputs("\n]}\n", out);
	return 0;
}
