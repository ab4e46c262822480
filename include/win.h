/*
 * win.h - analysis windows for impact records.
 *
 * Pure functions over caller-owned arrays: the exponential window used on
 * responses (and on the force, as ISO 7626-5 asks) and the force window for
 * the hammer channel. They do not apply the windows or transform anything.
 *
 * Invariant: every window is exactly 1.0 before `start` (the pretrigger and
 * the trigger sample), so the impact itself is never attenuated.
 */
#ifndef IMPACTD_WIN_H
#define IMPACTD_WIN_H

#include <stddef.h>

/*
 * Decay rate [1/s] of the exponential window that is 1 at frame `start` and
 * `end_value` at frame n-1, at sample rate fs [Hz]. end_value in (0, 1];
 * 1 gives 0 (no decay). Requires start < n-1.
 */
double win_exp_rate(size_t n, size_t start, double end_value, double fs);

/*
 * Exponential window: w[k] = 1 for k <= start, exp(-rate (k-start)/fs) after.
 * w: output [size: n]; rate [1/s] from win_exp_rate; fs [Hz].
 */
void win_exp(double *w, size_t n, size_t start, double rate, double fs);

/*
 * Force window: 1 for k < end, a half-cosine taper over `taper` frames,
 * then 0. w: output [size: n]. end + taper may exceed n (then no zero part).
 */
void win_force(double *w, size_t n, size_t end, size_t taper);

/* Rectangular: w[k] = 1. w: output [size: n]. */
void win_rect(double *w, size_t n);

#endif
