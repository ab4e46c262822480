/*
 * plot.c - a stored spectrum drawn with PLplot (see plot.h).
 */
#include "plot.h"
#include "plot_int.h"
#include "vec.h"
#include "cfg.h"
#include "wheel.h"
#include "log.h"
#include "modal.h"
#include "outfile.h"
#include "quantity.h"
#include "report.h"
#include "store.h"

#include <complex.h>
#include <errno.h>
#include <math.h>
#include <plplot.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

struct lines {
	size_t n, cap;
	PLFLT *f, *db, *coh, *ph;	/* ph: phase [deg], NaN for a real spectrum */
	int has_coh;
	double flo, fhi;
};

static int take_line(void *arg, double f, double mag, double ph, double coh)
{
	struct lines *l = arg;
	double **const cols[] = { &l->f, &l->db, &l->coh, &l->ph };	/* PLFLT is double */

	if (f < l->flo || f > l->fhi || !(mag > 0))
		return 0;
	if (vec_grow_columns(cols, 4, &l->cap, l->n, 8192) < 0)
		return -ENOMEM;
	l->ph[l->n] = ph;
	l->f[l->n] = f;
	l->db[l->n] = 20 * log10(mag);
	l->coh[l->n++] = coh;
	if (isfinite(coh))
		l->has_coh = 1;
	return 0;
}

struct marks {
	const char *channel;
	int n;
	PLFLT f[512], db[512];
	int anti[512];
};

static int take_peak(void *arg, const struct store_peak *p)
{
	struct marks *m = arg;

	if (m->n < 512) {
		m->f[m->n] = p->frequency_hz;
		m->db[m->n] = p->level_db;
		m->anti[m->n++] = p->antiresonance;
	}
	return 0;
}

struct preds {
	int axial;
	int n;
	double f[512];
};

static int take_pred(void *arg, const struct store_prediction *p)
{
	struct preds *q = arg;

	if (p->axial == q->axial && q->n < 512)
		q->f[q->n++] = p->frequency_hz;
	return 0;
}

static int ends_with(const char *s, const char *suffix)
{
	size_t a = strlen(s), b = strlen(suffix);

	return a >= b && strcmp(s + a - b, suffix) == 0;
}

int plot_int_begin(const char *path, struct outfile *o)
{
	static const struct { const char *ext, *dev; } kinds[] = {
		{ ".png", "pngcairo" }, { ".svg", "svgcairo" }, { ".pdf", "pdfcairo" },
	};
	const char *dev = NULL, *ext = NULL;
	int rc;

	for (size_t i = 0; i < sizeof(kinds) / sizeof(kinds[0]); i++)
		if (ends_with(path, kinds[i].ext))
			dev = kinds[i].dev, ext = kinds[i].ext;
	if (dev == NULL) {
		log_err("%s: the plot's file name must end in .png, .svg or .pdf", path);
		return -EINVAL;
	}
	if ((rc = outfile_open(o, path, ext)) < 0)
		return rc;
	outfile_release(o);	/* PLplot opens it by name */
	plsdev(dev);
	plsfnam(o->tmp);
	plsetopt("geometry", "1200x800");
	plscolbg(255, 255, 255);
	plscol0(1, 0, 0, 0);		/* axes and text: black */
	plscol0(2, 31, 119, 180);	/* the spectrum, the first curve */
	plscol0(3, 214, 39, 40);	/* peaks, the second curve */
	plscol0(4, 44, 160, 44);	/* antiresonances, the third */
	plscol0(5, 150, 150, 150);	/* model predictions */
	plscol0(6, 255, 127, 14);	/* coherence, the fourth */
	plinit();
	pladv(0);
	plsxax(6, 0);			/* plain digits, no x10^4 */
	plsyax(4, 0);
	return 0;
}

int plot_int_finish(struct outfile *o)
{
	plend();
	return outfile_close(o, true);
}

static PLFLT xval(double f, int logx)
{
	return logx ? log10(f) : f;
}

/* The channel to plot: the one named, else radial, else the first response. -1 if none. */
static int pick_channel(const struct store_channel *ch, int nch, const char *channel)
{
	int found = -1;

	for (int i = 0; i < nch; i++)
		if (channel ? strcmp(ch[i].name, channel) == 0 : (!ch[i].force && found < 0))
			found = i;
	if (!channel)
		for (int i = 0; i < nch; i++)
			if (strcmp(ch[i].name, "radial") == 0)
				found = i;
	return found;
}

/* The stabilisation chart: every order's poles, and the modes kept. */
struct chart {
	size_t n, cap;
	PLFLT *f, *order, *status;	/* status: 0 new, 1 frequency, 2 damping, 3 stable */
	int nm, max_order;
	PLFLT mode[512];
};

static int take_pole(void *arg, const struct store_pole *p)
{
	struct chart *c = arg;
	double **const cols[] = { &c->f, &c->order, &c->status };	/* PLFLT is double */

	if (vec_grow_columns(cols, 3, &c->cap, c->n, 1024) < 0)
		return -ENOMEM;
	c->f[c->n] = p->frequency_hz;
	c->order[c->n] = p->order;
	c->status[c->n] = 0;
	for (int i = MODAL_NEW; i <= MODAL_ALL; i++)
		if (strcmp(p->status, modal_status_name(i)) == 0)
			c->status[c->n] = i;
	c->max_order = p->order > c->max_order ? p->order : c->max_order;
	c->n++;
	return 0;
}

static int take_mode(void *arg, const struct store_fit_mode *m)
{
	struct chart *c = arg;

	if (c->nm < 512)
		c->mode[c->nm++] = m->frequency_hz;
	return 0;
}

/* A run's spectrum with its marks, ready to draw. */
struct figure {
	struct lines l;
	struct marks mk;
	struct preds pr;
	bool has_pred;
	struct chart ch;
	bool has_chart;
	bool labels;			/* PLOT_LABELS */
	bool phase;			/* PLOT_PHASE: a phase panel between spectrum and coherence */
	PLFLT ymin, ymax, x0, x1;
};

/* The lines in the run's own search band (its stored configuration), peaks and predictions. */
static int load(struct store *st, int64_t run, const char *channel, const char *quantity,
		int logx, struct figure *fg)
{
	static char text[16384];
	static struct cfg c;
	struct lines *l = &fg->l;
	int rc;

	l->flo = logx ? 10 : 0;
	l->fhi = INFINITY;
	if (store_get_config(st, run, text, sizeof(text)) == 0 &&
	    cfg_load_text(&c, text, "the run's configuration") == 0) {
		l->flo = logx ? fmax(c.an.fmin, 10) : 0;
		l->fhi = c.an.fmax;
	}
	if ((rc = store_foreach_line(st, run, channel, quantity, 0, INFINITY, take_line, l)) < 0)
		return rc;
	if (l->n < 2) {
		log_err("run %lld: the %s of '%s' has too few lines to plot", (long long)run, quantity,
			channel);
		return -ENOENT;
	}
	fg->mk.n = 0;
	fg->mk.channel = channel;
	if ((rc = store_foreach_peak(st, run, channel, take_peak, &fg->mk)) < 0)
		return rc;
	fg->pr.n = 0;
	fg->pr.axial = strcmp(channel, "axial") == 0;
	fg->has_pred = strcmp(channel, "radial") == 0 || strcmp(channel, "axial") == 0;
	if (fg->has_pred && (rc = store_foreach_prediction(st, run, take_pred, &fg->pr)) < 0)
		return rc;
	if (fg->has_chart) {
		if ((rc = store_foreach_pole(st, run, take_pole, &fg->ch)) < 0 ||
		    (rc = store_foreach_mode(st, run, take_mode, &fg->ch)) < 0)
			return rc;
		if (fg->ch.n == 0) {
			log_err("run %lld has no stabilisation chart (a run stored before modes were "
				"fitted: impactctl reprocess fits it)", (long long)run);
			return -ENOENT;
		}
		for (size_t i = 0; i < fg->ch.n; i++)
			fg->ch.f[i] = xval(fg->ch.f[i], logx);
		l->has_coh = 0;		/* the chart takes the coherence's place */
	}
	fg->ymin = INFINITY;
	fg->ymax = -INFINITY;
	for (size_t k = 0; k < l->n; k++) {
		fg->ymin = fmin(fg->ymin, l->db[k]);
		fg->ymax = fmax(fg->ymax, l->db[k]);
		l->f[k] = xval(l->f[k], logx);
	}
	fg->ymin = floor(fg->ymin / 10) * 10;
	fg->ymax = ceil(fg->ymax / 10) * 10 + 10;
	fg->x0 = l->f[0];
	fg->x1 = l->f[l->n - 1];
	return 0;
}

/* The stabilisation chart over the spectrum: model order on the right axis. */
static void draw_chart(const struct figure *fg)
{
	static const char *const glyph[] = { "o", "f", "d", "s" };
	static const int colour[] = { 5, 6, 4, 3 };
	const struct chart *c = &fg->ch;

	plwind(fg->x0, fg->x1, 0, c->max_order + 2);
	plcol0(1);
	plbox("", 0, 0, "cmstv", 0, 0);
	plmtex("r", 3.0, 0.5, 0.5, "model order");
	for (int i = 0; i < c->nm; i++) {		/* the modes kept */
		PLFLT xs[2] = { c->mode[i], c->mode[i] }, ys[2] = { 0, c->max_order + 2 };

		plcol0(3);
		plline(2, xs, ys);
	}
	plschr(0, 0.6);
	for (size_t i = 0; i < c->n; i++) {
		if (c->f[i] < fg->x0 || c->f[i] > fg->x1)
			continue;
		int k = (int)c->status[i];

		plcol0(colour[k]);
		plstring(1, &c->f[i], &c->order[i], glyph[k]);
	}
	plschr(0, 1.0);
}

/* The spectrum panel (and the coherence panel below it, for an FRF). */
static void draw(const struct figure *fg, int logx, const char *title, const char *ylabel)
{
	const struct lines *l = &fg->l;

	plvpor(0.10, fg->has_chart ? 0.90 : 0.97, fg->phase ? 0.58 : l->has_coh ? 0.40 : 0.12,
	       fg->has_chart ? 0.87 : 0.91);
	plwind(fg->x0, fg->x1, fg->ymin, fg->ymax);
	plcol0(1);
	/* a panel below has the frequency axis's numbers and label */
	plbox(l->has_coh || fg->phase ? (logx ? "bcstlg" : "bcstg") : (logx ? "bcnstlg" : "bcnstg"), 0, 0,
	      "bcnstv", 0, 0);
	if (fg->phase) {	/* a shorter panel: its label smaller, to fit */
		pllab("", "", title);
		plschr(0, 0.8);
		plmtex("l", 5.0, 0.5, 0.5, ylabel);
		plschr(0, 1.0);
	} else {
		pllab(l->has_coh ? "" : "frequency [Hz]", ylabel, title);
	}
	for (int i = 0; i < fg->pr.n; i++) {		/* the model's frequencies */
		PLFLT xs[2] = { xval(fg->pr.f[i], logx), xval(fg->pr.f[i], logx) };
		PLFLT ys[2] = { fg->ymin, fg->ymax };

		if (xs[0] < fg->x0 || xs[0] > fg->x1)
			continue;
		plcol0(5);
		pllsty(2);
		plline(2, xs, ys);
		pllsty(1);
	}
	plcol0(2);
	plwidth(1.5);
	plline((PLINT)l->n, l->f, l->db);
	plwidth(1);
	for (int i = 0; i < fg->mk.n; i++) {
		PLFLT x = xval(fg->mk.f[i], logx), y = fg->mk.db[i];

		if (x < fg->x0 || x > fg->x1)
			continue;
		plcol0(fg->mk.anti[i] ? 4 : 3);
		plpoin(1, &x, &y, fg->mk.anti[i] ? 7 : 5);	/* triangle: antiresonance, cross: peak */
		if (fg->labels && !fg->mk.anti[i]) {	/* its frequency, above it, to 0.1 Hz */
			char t[24];

			snprintf(t, sizeof(t), "%.1f", fg->mk.f[i]);
			plschr(0, 0.6);
			plptex(x, y + 0.03 * (fg->ymax - fg->ymin), 1, 0, 0.5, t);
			plschr(0, 1.0);
		}
	}
	for (int i = 0; fg->labels && i < fg->pr.n; i++) {	/* the model's, along its line */
		PLFLT x = xval(fg->pr.f[i], logx);
		char t[24];

		if (x < fg->x0 || x > fg->x1)
			continue;
		snprintf(t, sizeof(t), "%.0f", fg->pr.f[i]);
		plcol0(5);
		plschr(0, 0.55);
		plptex(x, fg->ymax - 0.02 * (fg->ymax - fg->ymin), 0, -1, 0, t);	/* reads downwards */
		plschr(0, 1.0);
	}
	plcol0(1);
	plschr(0, 0.8);
	if (fg->has_chart) {
		plmtex("t", 1.2, 1.0, 1.0, "o new, f frequency, d damping, s stable; red: modes");
	} else {	/* the key names only the marks drawn, above the frame, clear of it */
		char key[96] = "";
		int peaks = 0, antis = 0;

		for (int i = 0; i < fg->mk.n; i++)
			*(fg->mk.anti[i] ? &antis : &peaks) += 1;
		snprintf(key, sizeof(key), "%s%s%s%s%s", peaks ? "x peak" : "",
			 peaks && antis ? ", " : "", antis ? "triangle antiresonance" : "",
			 (peaks || antis) && fg->has_pred ? ", " : "", fg->has_pred ? "dashed: model" : "");
		if (key[0])
			plmtex("t", 1.2, 1.0, 1.0, key);
	}
	plschr(0, 1.0);
	if (fg->has_chart)
		draw_chart(fg);
	if (fg->phase) {	/* the FRF's phase, -180 to 180 degrees */
		plvpor(0.10, 0.97, 0.38, 0.54);
		plwind(fg->x0, fg->x1, -180, 180);
		plcol0(1);
		plbox(l->has_coh ? (logx ? "bcstlg" : "bcstg") : (logx ? "bcnstlg" : "bcnstg"), 0, 0,
		      "bcnstv", 180, 2);
		plschr(0, 0.8);
		plmtex("l", 5.0, 0.5, 0.5, "phase [deg]");
		plschr(0, 1.0);
		plcol0(2);
		plline((PLINT)l->n, l->f, l->ph);
	}
	if (l->has_coh) {
		plvpor(0.10, 0.97, 0.12, fg->phase ? 0.34 : 0.31);
		plwind(fg->x0, fg->x1, 0, 1.05);
		plcol0(1);
		plbox(logx ? "bcnstlg" : "bcnstg", 0, 0, "bcnstv", 0.5, 5);
		pllab("frequency [Hz]", "coherence", "");
		plcol0(6);
		plline((PLINT)l->n, l->f, l->coh);
	}
}

int plot_run(struct store *st, int64_t run, const char *channel, const char *quantity,
	     unsigned flags, const char *path)
{
	int logx = (flags & PLOT_LOGX) != 0;
	static struct figure fg;
	struct store_channel ch[CFG_MAX_CHANNELS];
	struct store_run r;
	struct outfile of;
	char title[256], ylabel[128];
	int rc, nch, found;

	if (!ends_with(path, ".png") && !ends_with(path, ".svg") && !ends_with(path, ".pdf")) {
		log_err("%s: the plot's file name must end in .png, .svg or .pdf", path);
		return -EINVAL;
	}
	if ((rc = store_get_run(st, run, &r)) < 0)
		return rc;
	if ((nch = store_get_channels(st, run, ch, CFG_MAX_CHANNELS)) < 0)
		return nch;
	if ((found = pick_channel(ch, nch, channel)) < 0) {
		log_err("run %lld has no channel '%s'", (long long)run, channel ? channel : "(response)");
		return -ENOENT;
	}
	channel = ch[found].name;
	if (quantity == NULL)
		quantity = report_default_quantity(st, run, &ch[found]);
	if (store_has_spectrum(st, run, channel, quantity) != 1) {
		log_err("run %lld has no %s spectrum for channel '%s'", (long long)run, quantity, channel);
		return -ENOENT;
	}
	memset(&fg, 0, sizeof(fg));
	fg.has_chart = (flags & PLOT_STABILITY) != 0;
	fg.labels = (flags & PLOT_LABELS) != 0;
	fg.phase = (flags & PLOT_PHASE) != 0;
	if (fg.phase && !(quantity_find(quantity) && quantity_find(quantity)->is_complex)) {
		log_err("--phase: %s has no phase (an FRF has: accelerance_h1, accelerance_h2, "
			"receptance_h1)", quantity);
		return -EINVAL;
	}
	if ((rc = load(st, run, channel, quantity, logx, &fg)) == 0 &&
	    (rc = plot_int_begin(path, &of)) == 0) {
		snprintf(title, sizeof(title), "run %lld  %s  %s  %s", (long long)run,
			 r.wheel[0] ? r.wheel : "-", channel, quantity);
		snprintf(ylabel, sizeof(ylabel), "level [dB re 1 %s]",	/* the title names the quantity */
			 quantity_find(quantity) ? quantity_find(quantity)->unit : "unit");
		draw(&fg, logx, title, ylabel);
		rc = plot_int_finish(&of);
	}
	free(fg.l.f);
	free(fg.l.db);
	free(fg.l.coh);
	free(fg.l.ph);
	free(fg.ch.f);
	free(fg.ch.order);
	free(fg.ch.status);
	return rc;
}

/* ---- several runs on one figure ------------------------------------------ */

/* Okabe and Ito's palette: told apart with every common colour-vision deficiency */
static const unsigned char okabe_ito[PLOT_MAX_RUNS][3] = {
	{ 230, 159, 0 }, { 86, 180, 233 }, { 0, 158, 115 }, { 0, 114, 178 },
	{ 213, 94, 0 }, { 204, 121, 167 }, { 240, 228, 66 }, { 0, 0, 0 },
};

/*
 * Each run's lines of one channel's quantity into fg[i]: the channel want
 * (NULL: the first run's default) named into name [32], the quantity the
 * first run's default when NULL; every run must have both.
 */
static int load_runs(struct store *st, const int64_t *runs, size_t n, const char *want, char *name,
		     const char **quantity, int logx, struct figure *fg, struct store_run *r)
{
	struct store_channel ch[CFG_MAX_CHANNELS];
	int rc, nch, found;

	for (size_t i = 0; i < n; i++) {
		if ((rc = store_get_run(st, runs[i], &r[i])) < 0)
			return rc;
		if ((nch = store_get_channels(st, runs[i], ch, CFG_MAX_CHANNELS)) < 0)
			return nch;
		if ((found = pick_channel(ch, nch, i ? name : want)) < 0) {
			log_err("run %lld has no channel '%s'", (long long)runs[i],
				i ? name : want ? want : "(response)");
			return -ENOENT;
		}
		if (i == 0)
			snprintf(name, 32, "%s", ch[found].name);
		if (*quantity == NULL)
			*quantity = report_default_quantity(st, runs[i], &ch[found]);
		if (store_has_spectrum(st, runs[i], name, *quantity) != 1) {
			log_err("run %lld has no %s spectrum for channel '%s'", (long long)runs[i],
				*quantity, name);
			return -ENOENT;
		}
		if ((rc = load(st, runs[i], name, *quantity, logx, &fg[i])) < 0)
			return rc;
	}
	return 0;
}

int plot_runs(struct store *st, const int64_t *runs, size_t n, const char *channel,
	      const char *quantity, unsigned flags, const char *path)
{
	static struct figure fg[PLOT_MAX_RUNS];
	static struct store_run r[PLOT_MAX_RUNS];
	int logx = (flags & PLOT_LOGX) != 0, rc;
	PLFLT x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
	char title[256] = "runs", ylabel[128], chan[32];
	struct outfile of;

	if (n == 1)
		return plot_run(st, runs[0], channel, quantity, flags, path);
	if (n > PLOT_MAX_RUNS || (flags & (PLOT_STABILITY | PLOT_LABELS | PLOT_PHASE))) {
		log_err(n > PLOT_MAX_RUNS ? "plot: at most %d runs on one figure"
			: "plot: --stability, --labels and --phase draw one run (of %d)", PLOT_MAX_RUNS);
		return -EINVAL;
	}
	memset(fg, 0, sizeof(fg));
	if ((rc = load_runs(st, runs, n, channel, chan, &quantity, logx, fg, r)) == 0 &&
	    (rc = plot_int_begin(path, &of)) == 0) {
		for (size_t i = 0; i < n; i++) {	/* one frame holds them all */
			x0 = fmin(x0, fg[i].x0), x1 = fmax(x1, fg[i].x1);
			y0 = fmin(y0, fg[i].ymin), y1 = fmax(y1, fg[i].ymax);
			snprintf(title + strlen(title), sizeof(title) - strlen(title), "%s %lld",
				 i ? "," : "", (long long)runs[i]);
		}
		snprintf(title + strlen(title), sizeof(title) - strlen(title), "  %s  %s", chan, quantity);
		snprintf(ylabel, sizeof(ylabel), "level [dB re 1 %s]",
			 quantity_find(quantity) ? quantity_find(quantity)->unit : "unit");
		plvpor(0.10, 0.97, 0.12, 0.88 - 0.025 * (double)n);	/* the key above the frame */
		plwind(x0, x1, y0, y1);
		plcol0(1);
		plbox(logx ? "bcnstlg" : "bcnstg", 0, 0, "bcnstv", 0, 0);
		pllab("frequency [Hz]", ylabel, "");
		plmtex("t", 1.5 + 1.2 * (double)n, 0.5, 0.5, title);
		plschr(0, 0.8);
		for (size_t i = 0; i < n; i++) {
			char key[160];

			plscol0((PLINT)(7 + i), okabe_ito[i][0], okabe_ito[i][1], okabe_ito[i][2]);
			plcol0((PLINT)(7 + i));
			plwidth(1.5);
			plline((PLINT)fg[i].l.n, fg[i].l.f, fg[i].l.db);
			plwidth(1);
			snprintf(key, sizeof(key), "run %lld  %s  started %s", (long long)runs[i],
				 r[i].wheel[0] ? r[i].wheel : "-", r[i].started_at);
			plmtex("t", 0.6 + 1.2 * (double)(n - 1 - i), 1.0, 1.0, key);
		}
		plschr(0, 1.0);
		rc = plot_int_finish(&of);
	}
	for (size_t i = 0; i < n; i++) {
		free(fg[i].l.f), free(fg[i].l.db), free(fg[i].l.coh), free(fg[i].l.ph);
		free(fg[i].ch.f), free(fg[i].ch.order), free(fg[i].ch.status);
	}
	return rc;
}
