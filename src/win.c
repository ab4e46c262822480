/*
 * win.c - analysis windows for impact records (see win.h).
 */
#include "win.h"

#include <math.h>

double win_exp_rate(size_t n, size_t start, double end_value, double fs)
{
	if (end_value >= 1.0 || start + 1 >= n)
		return 0.0;
	return -log(end_value) * fs / (double)(n - 1 - start);
}

void win_exp(double *w, size_t n, size_t start, double rate, double fs)
{
	for (size_t k = 0; k < n; k++)
		w[k] = k <= start ? 1.0 : exp(-rate * (double)(k - start) / fs);
}

void win_force(double *w, size_t n, size_t end, size_t taper)
{
	for (size_t k = 0; k < n; k++) {
		if (k < end)
			w[k] = 1.0;
		else if (k < end + taper)
			w[k] = 0.5 * (1.0 + cos(M_PI * (double)(k - end + 1) / (double)(taper + 1)));
		else
			w[k] = 0.0;
	}
}

void win_rect(double *w, size_t n)
{
	for (size_t k = 0; k < n; k++)
		w[k] = 1.0;
}
