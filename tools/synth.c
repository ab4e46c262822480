/*
 * synth.c - impact signals from known modal parameters (see synth.h).
 */
#include "synth.h"

#include <math.h>

void synth_seed(struct synth_rng *r, uint64_t seed)
{
	r->s = seed * 0x9E3779B97F4A7C15ULL + 1;
}

double synth_uniform(struct synth_rng *r)
{
	r->s ^= r->s >> 12;
	r->s ^= r->s << 25;
	r->s ^= r->s >> 27;
	return (double)((r->s * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
}

double synth_gauss(struct synth_rng *r)
{
	double u1 = synth_uniform(r), u2 = synth_uniform(r);

	if (u1 < 1e-300)
		u1 = 1e-300;
	return sqrt(-2.0 * log(u1)) * cos(2.0 * M_PI * u2);
}

void synth_pulse(double *f, size_t n, double rate, double t0, double width, double amp)
{
	size_t k0 = t0 > 0 ? (size_t)ceil(t0 * rate) : 0;

	for (size_t k = k0; k < n; k++) {
		double t = (double)k / rate - t0;

		if (t > width)
			break;
		f[k] += amp * sin(M_PI * t / width);
	}
}

void synth_mode(double *acc, const double *f, size_t n, double rate, double fn, double zeta,
		double R)
{
	double w0 = 2 * M_PI * fn, sg = zeta * w0, wd = w0 * sqrt(1 - zeta * zeta), dt = 1.0 / rate;
	double e = exp(-sg * dt), c = cos(wd * dt), s = sin(wd * dt);
	double p00 = e * (c + sg / wd * s), p01 = e * s / wd;
	double p10 = -e * w0 * w0 / wd * s, p11 = e * (c - sg / wd * s);
	double g0 = (1 - p11 - 2 * sg * p01) / (w0 * w0), g1 = p01;
	double x = 0, v = 0;

	if (R == 0)
		return;
	for (size_t k = 0; k < n; k++) {
		double u = R * f[k], xn, vn;

		acc[k] += u - 2 * sg * v - w0 * w0 * x;
		xn = p00 * x + p01 * v + g0 * u;
		vn = p10 * x + p11 * v + g1 * u;
		x = xn;
		v = vn;
	}
}

void synth_decimate(const double *in, size_t n, int factor, double *out)
{
	static double h[SYNTH_FIR_TAPS];
	static int made;
	const int half = SYNTH_FIR_TAPS / 2;
	size_t nin = n * (size_t)factor;

	if (made != factor) {	/* the taps, for this factor */
		double fc = 0.45 / factor, sum = 0;

		for (int i = 0; i < SYNTH_FIR_TAPS; i++) {
			double t = i - half, w = 0.42 - 0.5 * cos(2 * M_PI * i / (SYNTH_FIR_TAPS - 1)) +
				   0.08 * cos(4 * M_PI * i / (SYNTH_FIR_TAPS - 1));

			h[i] = (t == 0 ? 2 * fc : sin(2 * M_PI * fc * t) / (M_PI * t)) * w;
			sum += h[i];
		}
		for (int i = 0; i < SYNTH_FIR_TAPS; i++)
			h[i] /= sum;	/* unity gain at DC */
		made = factor;
	}
	for (size_t k = 0; k < n; k++) {
		size_t c = k * (size_t)factor;
		double acc = 0;

		for (int i = 0; i < SYNTH_FIR_TAPS; i++) {
			long j = (long)c + half - i;

			if (j >= 0 && (size_t)j < nin)
				acc += h[i] * in[j];
		}
		out[k] = acc;
	}
}
