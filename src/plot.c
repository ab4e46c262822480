/*
 * plot.c - a stored spectrum drawn with PLplot (see plot.h).
 */
#include "plot.h"
#include "cfg.h"
#include "log.h"
#include "store.h"

#include <errno.h>
#include <math.h>
#include <plplot.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

struct lines {
	size_t n, cap;
	PLFLT *f, *db, *coh;
	int has_coh;
	double flo, fhi;
};

static int take_line(void *arg, double f, double mag, double ph, double coh)
{
	struct lines *l = arg;

	(void)ph;
	if (f < l->flo || f > l->fhi || !(mag > 0))
		return 0;
	if (l->n == l->cap) {
		size_t cap = l->cap ? 2 * l->cap : 8192;
		PLFLT *a = realloc(l->f, cap * sizeof(PLFLT)), *b, *c;

		if (a == NULL)
			return -ENOMEM;
		l->f = a;
		if ((b = realloc(l->db, cap * sizeof(PLFLT))) == NULL)
			return -ENOMEM;
		l->db = b;
		if ((c = realloc(l->coh, cap * sizeof(PLFLT))) == NULL)
			return -ENOMEM;
		l->coh = c;
		l->cap = cap;
	}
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

static PLFLT xval(double f, int logx)
{
	return logx ? log10(f) : f;
}

int plot_run(struct store *st, int64_t run, const char *channel, const char *quantity, int logx,
	     const char *path)
{
	static struct lines l;
	static struct marks mk;
	static struct preds pr;
	struct store_channel ch[32];
	struct store_run r;
	const char *dev;
	char tmp[1100], title[256], ylabel[128];
	int rc, nch, found = -1, has_pred;
	PLFLT ymin = INFINITY, ymax = -INFINITY, x0, x1;
	FILE *probe;

	if (ends_with(path, ".png"))
		dev = "pngcairo";
	else if (ends_with(path, ".svg"))
		dev = "svgcairo";
	else {
		log_err("%s: the plot's file name must end in .png or .svg", path);
		return -EINVAL;
	}
	if ((rc = store_get_run(st, run, &r)) < 0) {
		if (rc == -ENOENT)
			log_err("no run %lld in the database", (long long)run);
		return rc;
	}
	if ((nch = store_get_channels(st, run, ch, 32)) < 0)
		return nch;
	for (int i = 0; i < nch; i++)
		if (channel ? strcmp(ch[i].name, channel) == 0 : (!ch[i].force && found < 0))
			found = i;
	if (!channel)
		for (int i = 0; i < nch; i++)
			if (strcmp(ch[i].name, "radial") == 0)
				found = i;
	if (found < 0) {
		log_err("run %lld has no channel '%s'", (long long)run, channel ? channel : "(response)");
		return -ENOENT;
	}
	channel = ch[found].name;
	if (quantity == NULL)
		quantity = ch[found].force ? "force_spectrum"
			   : store_has_spectrum(st, run, channel, "accelerance_h1") == 1 ? "accelerance_h1"
			   : "acceleration_spectrum";
	if (store_has_spectrum(st, run, channel, quantity) != 1) {
		log_err("run %lld has no %s spectrum for channel '%s'", (long long)run, quantity, channel);
		return -ENOENT;
	}

	/* the data: the run's own search band (its stored configuration), else all */
	memset(&l, 0, sizeof(l));
	l.flo = logx ? 10 : 0;
	l.fhi = INFINITY;
	{
		static char text[16384];
		static struct cfg c;

		if (store_get_config(st, run, text, sizeof(text)) == 0 &&
		    cfg_load_text(&c, text, "the run's configuration") == 0) {
			l.flo = logx ? fmax(c.an.fmin, 10) : 0;
			l.fhi = c.an.fmax;
		}
	}
	if ((rc = store_foreach_line(st, run, channel, quantity, 0, INFINITY, take_line, &l)) < 0)
		goto out;
	if (l.n < 2) {
		log_err("run %lld: the %s of '%s' has too few lines to plot", (long long)run, quantity,
			channel);
		rc = -ENOENT;
		goto out;
	}
	mk.n = 0;
	mk.channel = channel;
	if ((rc = store_foreach_peak(st, run, channel, take_peak, &mk)) < 0)
		goto out;
	pr.n = 0;
	pr.axial = strcmp(channel, "axial") == 0;
	has_pred = strcmp(channel, "radial") == 0 || strcmp(channel, "axial") == 0;
	if (has_pred && (rc = store_foreach_prediction(st, run, take_pred, &pr)) < 0)
		goto out;
	for (size_t k = 0; k < l.n; k++) {
		if (l.db[k] < ymin)
			ymin = l.db[k];
		if (l.db[k] > ymax)
			ymax = l.db[k];
		l.f[k] = xval(l.f[k], logx);
	}
	ymin = floor(ymin / 10) * 10;
	ymax = ceil(ymax / 10) * 10 + 10;
	x0 = l.f[0];
	x1 = l.f[l.n - 1];

	/* PLplot exits on a file it cannot open: make sure it can, first */
	if (snprintf(tmp, sizeof(tmp), "%s.tmp-%d%s", path, (int)getpid(),
		     strcmp(dev, "pngcairo") == 0 ? ".png" : ".svg") >= (int)sizeof(tmp)) {
		rc = -ENAMETOOLONG;
		goto out;
	}
	probe = fopen(tmp, "w");
	if (probe == NULL) {
		rc = -errno;
		log_err("%s: cannot write: %s", path, strerror(errno));
		goto out;
	}
	fclose(probe);

	plsdev(dev);
	plsfnam(tmp);
	plsetopt("geometry", "1200x800");
	plscolbg(255, 255, 255);
	plscol0(1, 0, 0, 0);		/* axes and text: black */
	plscol0(2, 31, 119, 180);	/* the spectrum */
	plscol0(3, 214, 39, 40);	/* peaks */
	plscol0(4, 44, 160, 44);	/* antiresonances */
	plscol0(5, 150, 150, 150);	/* model predictions */
	plscol0(6, 255, 127, 14);	/* coherence */
	plinit();
	pladv(0);
	plsxax(6, 0);			/* frequencies in plain digits, no x10^4 */
	plsyax(4, 0);
	snprintf(title, sizeof(title), "run %lld  %s  %s  %s", (long long)run,
		 r.wheel[0] ? r.wheel : "-", channel, quantity);
	snprintf(ylabel, sizeof(ylabel), "%s [dB]", quantity);
	plvpor(0.10, 0.97, l.has_coh ? 0.40 : 0.12, 0.91);
	plwind(x0, x1, ymin, ymax);
	plcol0(1);
	plbox(logx ? "bcnstlg" : "bcnstg", 0, 0, "bcnstv", 0, 0);
	pllab(l.has_coh ? "" : "frequency [Hz]", ylabel, title);
	for (int i = 0; i < pr.n; i++) {		/* the model's frequencies */
		PLFLT xs[2] = { xval(pr.f[i], logx), xval(pr.f[i], logx) }, ys[2] = { ymin, ymax };

		if (xs[0] < x0 || xs[0] > x1)
			continue;
		plcol0(5);
		pllsty(2);
		plline(2, xs, ys);
		pllsty(1);
	}
	plcol0(2);
	plwidth(1.5);
	plline((PLINT)l.n, l.f, l.db);
	plwidth(1);
	for (int i = 0; i < mk.n; i++) {
		PLFLT x = xval(mk.f[i], logx), y = mk.db[i];

		if (x < x0 || x > x1)
			continue;
		plcol0(mk.anti[i] ? 4 : 3);
		plpoin(1, &x, &y, mk.anti[i] ? 7 : 5);	/* triangle: antiresonance, cross: peak */
	}
	plcol0(1);
	plschr(0, 0.8);
	plmtex("t", 0.5, 1.0, 1.0, has_pred ? "x peak, triangle antiresonance, dashed: model"
					    : "x peak, triangle antiresonance");
	plschr(0, 1.0);
	if (l.has_coh) {
		plvpor(0.10, 0.97, 0.12, 0.31);
		plwind(x0, x1, 0, 1.05);
		plcol0(1);
		plbox(logx ? "bcnstlg" : "bcnstg", 0, 0, "bcnstv", 0.5, 5);
		pllab("frequency [Hz]", "coherence", "");
		plcol0(6);
		plline((PLINT)l.n, l.f, l.coh);
	}
	plend();
	if (rename(tmp, path) != 0) {
		rc = -errno;
		log_err("%s: cannot write: %s", path, strerror(errno));
		unlink(tmp);
	}
out:
	free(l.f);
	free(l.db);
	free(l.coh);
	memset(&l, 0, sizeof(l));
	return rc;
}
