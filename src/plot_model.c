/*
 * plot_model.c - the wheel model's figures (see plot.h): a receptance
 * curve, a parameter sweep, drawn with PLplot through plot_int.h.
 */
#include "plot.h"
#include "plot_int.h"
#include "wheel.h"
#include "log.h"
#include "outfile.h"

#include <complex.h>
#include <errno.h>
#include <math.h>
#include <plplot.h>
#include <stdio.h>
#include <string.h>

/* ---- the wheel model: Figs. 5, 6, 8 and 11 of the paper ------------------ */

int plot_model_receptance(const struct wheel_params *p, int axial, double theta, double flo,
			  double fhi, const char *path)
{
	enum { N = 2000 };
	static PLFLT f[N], a[N], t[N];
	PLFLT ymin = INFINITY, ymax = -INFINITY;
	struct outfile of;
	int rc;

	if (!(flo > 0) || !(fhi > flo))
		return -EINVAL;
	for (int k = 0; k < N; k++) {
		double fk = flo * pow(fhi / flo, (double)k / (N - 1));

		f[k] = log10(fk);
		a[k] = 20 * log10(cabs(axial ? wheel_axial_receptance(p, theta, fk)
					     : wheel_radial_receptance(p, theta, fk, 1)));
		t[k] = axial ? a[k] : 20 * log10(cabs(wheel_radial_receptance(p, theta, fk, 0)));
		ymin = fmin(ymin, fmin(a[k], t[k]));
		ymax = fmax(ymax, fmax(a[k], t[k]));
	}
	if ((rc = plot_int_begin(path, &of)) < 0)
		return rc;
	plvpor(0.10, 0.97, 0.12, 0.91);
	plwind(f[0], f[N - 1], floor(ymin / 10) * 10, ceil(ymax / 10) * 10);
	plcol0(1);
	plbox("bcnstlg", 0, 0, "bcnstvg", 0, 0);
	pllab("frequency [Hz]", "receptance [dB re 1 m/N]",
	      axial ? "axial receptance of the tread (paper Fig. 11)"
		    : "radial receptance of the wheel (paper Fig. 8)");
	if (!axial) {
		plcol0(3);
		pllsty(3);
		plline(N, f, t);
		pllsty(1);
	}
	plcol0(2);
	plwidth(1.5);
	plline(N, f, a);
	plwidth(1);
	plcol0(1);
	plschr(0, 0.8);
	plmtex("t", 0.5, 1.0, 1.0, axial ? "mass line + ring modes, complex modulus"
					: "solid: tread with hub (eq. 17), dashed: tread only");
	return plot_int_finish(&of);
}

int plot_model_sweep(const struct wheel_params *p, const char *key, double lo, double hi,
		     double step, const char *path)
{
	enum { MAXV = 2000, MAXN = 8 };
	static PLFLT v[MAXV], fr[MAXN][MAXV];
	struct wheel_params q = *p;
	int nv = 0, nmodes = p->modes < 4 ? p->modes : 4, rc;
	PLFLT fmin_ = INFINITY, fmax_ = -INFINITY;
	struct outfile of;
	char title[160], xlabel[80];

	if (wheel_set(&q, key, lo) < 0) {
		log_err("--sweep %s: not a [wheel] parameter", key);
		return -ENOENT;
	}
	if (!(step > 0) || !(hi > lo))
		return -EINVAL;
	for (double x = lo; x <= hi + 1e-9 * step && nv < MAXV; x = lo + step * ++nv) {
		wheel_set(&q, key, x);
		v[nv] = x;
		for (int n = 1; n <= nmodes; n++) {
			fr[n - 1][nv] = wheel_radial_frequency(&q, n);
			fmin_ = fmin(fmin_, fr[n - 1][nv]);
			fmax_ = fmax(fmax_, fr[n - 1][nv]);
		}
	}
	if (nv < 2)
		return -EINVAL;
	if ((rc = plot_int_begin(path, &of)) < 0)
		return rc;
	snprintf(title, sizeof(title), "radial natural frequencies, n = 1..%d, against %s%s", nmodes,
		 key, strcmp(key, "radius") == 0 ? " (paper Fig. 5)"
		      : strcmp(key, "tread_thickness") == 0 ? " (paper Fig. 6)" : "");
	snprintf(xlabel, sizeof(xlabel), "%s", key);
	plvpor(0.10, 0.97, 0.12, 0.91);
	plwind(v[0], v[nv - 1], floor(fmin_ / 500) * 500, ceil(fmax_ / 500) * 500);
	plcol0(1);
	plbox("bcnstg", 0, 0, "bcnstvg", 0, 0);
	pllab(xlabel, "frequency [Hz]", title);
	for (int n = 0; n < nmodes; n++) {
		plcol0(2 + n % 5);
		plwidth(1.5);
		plline(nv, v, fr[n]);
	}
	plwidth(1);
	return plot_int_finish(&of);
}
