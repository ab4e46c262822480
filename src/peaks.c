/*
 * peaks.c - resonance peaks and antiresonances (see peaks.h).
 */
#include "peaks.h"

#include <errno.h>
#include <math.h>

static double db(const double *mag, size_t k)
{
	return mag[k] > 0 ? 20.0 * log10(mag[k]) : -400.0;
}

/*
 * Prominence of the maximum at k within [lo, hi]: walk out on each side
 * until higher ground (or the band edge), keeping the lowest point.
 */
static double prominence(const double *mag, size_t k, size_t lo, size_t hi, double *base_db)
{
	double h = db(mag, k), lmin = h, rmin = h;

	for (size_t i = k; i-- > lo;) {
		double v = db(mag, i);

		if (v > h)
			break;
		if (v < lmin)
			lmin = v;
	}
	for (size_t i = k + 1; i <= hi; i++) {
		double v = db(mag, i);

		if (v > h)
			break;
		if (v < rmin)
			rmin = v;
	}
	*base_db = lmin > rmin ? lmin : rmin;
	return h - *base_db;
}

/* Parabola through bins k-1, k, k+1 in dB: offset in bins, and level. */
static double refine(const double *mag, size_t k, double *level)
{
	double a = db(mag, k - 1), b = db(mag, k), c = db(mag, k + 1);
	double den = a - 2 * b + c, d;

	if (den == 0) {
		*level = b;
		return 0;
	}
	d = 0.5 * (a - c) / den;
	if (d > 0.5)
		d = 0.5;
	if (d < -0.5)
		d = -0.5;
	*level = b - 0.25 * (a - c) * d;
	return d;
}

/*
 * Half-power point on one side of the peak at k: frequency [bins] where the
 * dB spectrum crosses `hp`, interpolated linearly; -1 when it leaves
 * [lo, hi] or rises above the peak level first.
 */
static double half_power(const double *mag, size_t k, size_t lo, size_t hi, double hp, double top,
			 int dir)
{
	double prev = db(mag, k);
	size_t i = k;

	for (;;) {
		double v;

		if ((dir < 0 && i <= lo) || (dir > 0 && i >= hi))
			return -1;
		i = dir < 0 ? i - 1 : i + 1;
		v = db(mag, i);
		if (v > top)
			return -1;
		if (v <= hp) {
			double t = (prev - hp) / (prev - v);	/* fraction from the previous bin */

			return dir < 0 ? (double)i + 1 - t : (double)i - 1 + t;
		}
		prev = v;
	}
}

/* The damping of the peak at k (half-power bandwidth, less the window's decay), or NaN; -1: not a resonance. */
static int peak_damping(const double *mag, size_t k, size_t lo, size_t hi, const struct peaks_params *p,
			struct peaks_item *it)
{
	double hp = it->level_db - 10.0 * log10(2.0);
	double b1 = half_power(mag, k, lo, hi, hp, it->level_db + 0.01, -1);
	double b2 = half_power(mag, k, lo, hi, hp, it->level_db + 0.01, +1);

	it->damping = NAN;
	if (b1 >= 0 && b2 >= 0 && b2 - b1 >= PEAKS_MIN_BW_BINS) {
		double z = (b2 - b1) * p->df / (2.0 * it->frequency);

		if (z > PEAKS_MAX_DAMPING)
			return -1;	/* a broad bump, not a resonance */
		z -= p->decay_rate / (2.0 * M_PI * it->frequency);
		if (z > 0)
			it->damping = z;
	}
	return 0;
}

/* The peaks in bins [lo, hi] into out [max], their bins into idx; their count. */
static size_t find_peaks(const double *mag, const double *floor_, size_t lo, size_t hi,
			 const struct peaks_params *p, struct peaks_item *out, size_t max, size_t *idx)
{
	size_t n = 0;

	for (size_t k = lo; k <= hi && n < max; k++) {
		double h = db(mag, k), prom, off, level, base;
		struct peaks_item *it;

		if (!(h > db(mag, k - 1) && h >= db(mag, k + 1)))
			continue;
		if (floor_ != NULL && h < db(floor_, k) + PEAKS_NOISE_MARGIN_DB)
			continue;
		prom = prominence(mag, k, lo, hi, &base);
		if (prom < p->prominence_db)
			continue;
		/* the power it adds over its base must dwarf the noise's */
		if (floor_ != NULL &&
		    mag[k] * mag[k] - pow(10, base / 10) < PEAKS_NOISE_EXCESS * floor_[k] * floor_[k])
			continue;
		off = refine(mag, k, &level);
		it = &out[n];
		it->kind = PEAKS_PEAK;
		it->bin = k;
		it->frequency = ((double)k + off) * p->df;
		it->level_db = level;
		it->prominence_db = prom;
		if (peak_damping(mag, k, lo, hi, p, it) < 0)
			continue;
		idx[n++] = k;
	}
	return n;
}

/* Antiresonances: the deepest point between two neighbouring peaks idx [npk]; appended at out[n]. */
static size_t find_antis(const double *mag, const double *floor_, const size_t *idx, size_t npk,
			 const struct peaks_params *p, struct peaks_item *out, size_t n, size_t max)
{
	for (size_t i = 0; i + 1 < npk && n < max; i++) {
		size_t a = idx[i], b = idx[i + 1], m = a + 1;
		double lower, depth, off, level;
		struct peaks_item *it;

		for (size_t k = a + 1; k < b; k++)
			if (mag[k] < mag[m])
				m = k;
		if (m <= a || m >= b)
			continue;
		lower = fmin(db(mag, a), db(mag, b));
		depth = lower - db(mag, m);
		if (depth < p->prominence_db)
			continue;
		if (floor_ != NULL && db(mag, m) < db(floor_, m) + PEAKS_ANTI_MARGIN_DB)
			continue;
		off = refine(mag, m, &level);
		it = &out[n++];
		it->kind = PEAKS_ANTI;
		it->bin = m;
		it->frequency = ((double)m + off) * p->df;
		it->level_db = level;
		it->prominence_db = depth;
		it->damping = NAN;
	}
	return n;
}

int peaks_find(const double *mag, const double *floor_, size_t nbins,
	       const struct peaks_params *p, struct peaks_item *out, size_t max)
{
	size_t lo, hi, n, npk;
	size_t idx[2048];

	if (nbins < 3 || !(p->df > 0) || !(p->prominence_db > 0) || p->fmax <= p->fmin)
		return -EINVAL;
	lo = (size_t)ceil(p->fmin / p->df);
	hi = (size_t)floor(p->fmax / p->df);
	if (lo < 1)
		lo = 1;
	if (hi > nbins - 2)
		hi = nbins - 2;
	if (lo >= hi)
		return 0;
	npk = find_peaks(mag, floor_, lo, hi, p, out,
			 max < sizeof(idx) / sizeof(idx[0]) ? max : sizeof(idx) / sizeof(idx[0]), idx);
	n = find_antis(mag, floor_, idx, npk, p, out, npk, max);

	/* merge antiresonances into frequency order (insertion sort; n is small) */
	for (size_t i = 1; i < n; i++) {
		struct peaks_item t = out[i];
		size_t j = i;

		while (j > 0 && out[j - 1].frequency > t.frequency) {
			out[j] = out[j - 1];
			j--;
		}
		out[j] = t;
	}
	return (int)n;
}
